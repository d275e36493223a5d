"""The Beecham-Titchener problem ``x'' + F(x, x') = 0`` with F a polynomial in x and x'.

``F = sum_j coef_j x^(i_j) v^(k_j)`` (v = x'). Van der Pol is
``F = x - mu v + mu x^2 v``; Rayleigh ``x - mu v + (mu/3) v^3``; single-degree-of-freedom wing
rock models are of the same form.

Averaging (first-harmonic balance): with ``x = sigma cos(phi)``, ``x' = sigma (lambda cos(phi)
- omega sin(phi))``, ``x'' ~ sigma ((lambda^2 - omega^2) cos(phi) - 2 lambda omega sin(phi))``,
projecting the equation onto cos and sin over one cycle (quadrature on phi) gives two equations
for lambda(sigma), omega(sigma); limit cycles are the zeros of lambda. The exact answer is a
periodic orbit by shooting (:mod:`hp115id.limitcycle.exact`), pinned at ``x'(0) = 0``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq

from hp115id.errors import InputFileError, ParameterError
from hp115id.limitcycle.exact import PeriodicOrbit, settle_onto_section, shoot


@dataclass(frozen=True)
class Term:
    """``coef * x^x_power * v^v_power``."""

    x_power: int
    v_power: int
    coef: float


@dataclass(frozen=True)
class PolynomialOscillator:
    """``x'' + F(x, x') = 0`` with F a sum of :class:`Term`."""

    terms: tuple[Term, ...]

    @classmethod
    def from_toml(cls, path: str | Path) -> PolynomialOscillator:
        """Read ``[[term]]`` tables ``{x = i, v = j, coef = c}`` (c x^i v^j)."""
        from hp115id.config_files import read_toml

        source = Path(path)
        raw = read_toml(source, "oscillator")
        items = raw.get("term")
        if not isinstance(items, list) or not items:
            raise InputFileError(f"{source}: needs [[term]] tables with x, v and coef")
        from hp115id.config_files import integer, number

        terms = []
        for i, item in enumerate(items, 1):
            if not isinstance(item, dict) or {"x", "v", "coef"} - set(item):
                raise InputFileError(f"{source}: term {i}: needs integer x, v and number coef")
            x_pow = integer(item["x"], f"{source}: term {i}: x")
            v_pow = integer(item["v"], f"{source}: term {i}: v")
            coef = number(item["coef"], f"{source}: term {i}: coef")
            if x_pow < 0 or v_pow < 0:
                raise InputFileError(f"{source}: term {i}: powers must be >= 0")
            if not (math.isfinite(coef) and x_pow <= 15 and v_pow <= 15):
                raise InputFileError(f"{source}: term {i}: coef must be finite and the "
                                     "powers at most 15")
            terms.append(Term(x_pow, v_pow, coef))
        osc = cls(tuple(terms))
        reason = osc.why_no_limit_cycle()
        if reason:
            raise InputFileError(f"{source}: {reason}")
        return osc

    def why_no_limit_cycle(self) -> str | None:
        """Why this F can have no isolated limit cycle (``None`` when it can): a linear F
        (no nonlinear term) or one without any term in x' (conservative: every amplitude is
        a periodic orbit, none attracts)."""
        active = [t for t in self.terms if t.coef != 0.0]
        if all(t.x_power + t.v_power <= 1 for t in active):
            return ("F has no nonlinear term: a linear oscillator has no limit cycle (its "
                    "orbits grow, decay or, undamped, form a continuum)")
        if not any(t.v_power for t in active):
            return ("F has no nonlinear damping (no term in x'): the oscillator is "
                    "conservative, every amplitude is a periodic orbit and none is a limit "
                    "cycle")
        return None

    @classmethod
    def van_der_pol(cls, mu: float) -> PolynomialOscillator:
        """``x'' - mu (1 - x^2) x' + x = 0``."""
        return cls((Term(1, 0, 1.0), Term(0, 1, -mu), Term(2, 1, mu)))

    def F(self, x: Any, v: Any) -> Any:
        """F(x, v), vectorised."""
        return sum(t.coef * x**t.x_power * v**t.v_power for t in self.terms)

    def dF(self, x: float, v: float) -> tuple[float, float]:
        """(dF/dx, dF/dv)."""
        fx = sum(t.coef * t.x_power * x ** (t.x_power - 1) * v**t.v_power
                 for t in self.terms if t.x_power)
        fv = sum(t.coef * t.v_power * x**t.x_power * v ** (t.v_power - 1)
                 for t in self.terms if t.v_power)
        return float(fx), float(fv)

    # ---------------------------------------------------------------- averaging
    def balance(self, sigma: float, lam: float, omega: float, points: int = 128) -> np.ndarray:
        """Residuals of the cos and sin projections (zero at lambda(sigma), omega(sigma))."""
        phi = 2 * np.pi * np.arange(points) / points
        x = sigma * np.cos(phi)
        v = sigma * (lam * np.cos(phi) - omega * np.sin(phi))
        F = self.F(x, v)
        fc = 2.0 / points * np.sum(F * np.cos(phi))  # (1/pi) int F cos
        fs = 2.0 / points * np.sum(F * np.sin(phi))
        return np.array([(lam**2 - omega**2) * sigma + fc, -2 * lam * omega * sigma + fs])

    def damping_frequency(self, sigma: float, guess: tuple[float, float]) -> tuple[float, float]:
        """(lambda, omega) at amplitude sigma by the first-harmonic balance."""
        y = np.array(guess, dtype=float)
        for _ in range(60):
            r = self.balance(sigma, y[0], y[1]) / sigma
            h = 1e-7 * (1.0 + np.abs(y))
            J = np.column_stack([
                (self.balance(sigma, y[0] + h[0], y[1]) / sigma - r) / h[0],
                (self.balance(sigma, y[0], y[1] + h[1]) / sigma - r) / h[1],
            ])
            step = np.linalg.solve(J, -r)
            y = y + step
            if np.max(np.abs(step)) < 1e-13 * (1.0 + np.max(np.abs(y))):
                return float(y[0]), float(abs(y[1]))
        raise ParameterError(f"harmonic balance did not converge at sigma = {sigma:g}")

    def _omega_at_zero_damping(self, sigma: float, omega: float) -> float | None:
        """omega solving the cos projection with lambda = 0 (Newton from ``omega``)."""
        w = omega
        for _ in range(60):
            r = self.balance(sigma, 0.0, w)[0] / sigma
            h = 1e-7 * (1.0 + abs(w))
            dr = (self.balance(sigma, 0.0, w + h)[0] / sigma - r) / h
            if dr == 0:
                return None
            step = -r / dr
            w += step
            if abs(step) < 1e-14 * (1.0 + abs(w)):
                return abs(w) if abs(w) > 0 else None
        return None

    def averaged_cycles(self, sigma_max: float = 10.0, points: int = 400
                        ) -> list[dict[str, float | bool]]:
        """Limit cycles by averaging on (0, sigma_max]: with lambda = 0 the cos projection gives
        omega(sigma), and the cycles are the zeros of the sin projection ``g(sigma)``; the
        stability is the sign of d lambda / d sigma from the full balance."""
        fx, _ = self.dF(0.0, 0.0)
        omega = math.sqrt(fx) if fx > 0 else 1.0
        sigmas = np.linspace(sigma_max / points, sigma_max, points)
        values: list[tuple[float, float, float]] = []
        for s in sigmas:
            w = self._omega_at_zero_damping(float(s), omega)
            if w is None:
                continue
            omega = w
            values.append((float(s), w, self.balance(float(s), 0.0, w)[1] / s))
        cycles: list[dict[str, float | bool]] = []
        for (s0, w0, g0), (s1, _, g1) in itertools.pairwise(values):
            if g0 == 0 or g0 * g1 < 0:

                def g(s: float, w_start: float = w0) -> float:
                    w = self._omega_at_zero_damping(s, w_start)
                    return float(self.balance(s, 0.0, w if w else w_start)[1] / s)

                s_star = float(brentq(g, s0, s1, xtol=1e-14))
                w_star = self._omega_at_zero_damping(s_star, w0) or w0
                h = 1e-5 * s_star
                lam_up = self.damping_frequency(s_star + h, (0.0, w_star))[0]
                lam_down = self.damping_frequency(s_star - h, (0.0, w_star))[0]
                cycles.append({"amplitude": s_star, "omega": float(w_star),
                               "stable": bool(lam_up < lam_down)})
        return cycles

    # ---------------------------------------------------------------- exact
    def exact_orbit(self, amplitude_guess: float, omega_guess: float,
                    stable_guess: bool | None = None) -> PeriodicOrbit:
        """Periodic orbit by shooting from ``x = amplitude, x' = 0``.

        With ``stable_guess`` given, the guess is first relaxed onto the orbit by integrating
        forward (stable) or backward (unstable) in time, which makes strongly nonlinear
        (relaxation) cycles converge.
        """

        def f(z: np.ndarray) -> np.ndarray:
            return np.array([z[1], -self.F(z[0], z[1])])

        def jac(z: np.ndarray) -> np.ndarray:
            fx, fv = self.dF(float(z[0]), float(z[1]))
            return np.array([[0.0, 1.0], [-fx, -fv]])

        z0 = np.array([amplitude_guess, 0.0])
        T = 2 * math.pi / omega_guess
        if stable_guess is not None:
            z0, T = settle_onto_section(f, z0, 1, T, direction=-1.0,
                                        backward=not stable_guess)
        orbit = shoot(f, jac, z0, T, phase_index=1, samples=2048)
        if orbit.peak(0) < 1e-6 * abs(amplitude_guess):
            raise ParameterError("shooting fell onto the equilibrium x = 0, not a cycle")
        return orbit

    def exact_cycles(self, sigma_max: float = 10.0) -> list[dict[str, float | bool]]:
        """Exact orbits started from each averaged cycle."""
        out: list[dict[str, float | bool]] = []
        for cycle in self.averaged_cycles(sigma_max):
            orbit = self.exact_orbit(float(cycle["amplitude"]), float(cycle["omega"]),
                                     stable_guess=bool(cycle["stable"]))
            out.append({"amplitude": abs(orbit.harmonic(0)), "peak": orbit.peak(0),
                        "omega": orbit.omega, "period": orbit.period_s,
                        "stable": orbit.stable})
        return out
