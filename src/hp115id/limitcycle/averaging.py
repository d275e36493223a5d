"""The paper's averaging method (Eqs. 4-16), generalised to odd-polynomial operators of order N.

With ``x = sigma cos(phi)``, ``omega = phi'`` and ``lambda = sigma'/sigma``, averaging over one
cycle turns the operator into Eq. (9), generalised::

    (lambda + i omega)^N + sum_k sum_n sigma^(2n) X(n) c[k, n] ((2n+1) lambda + i omega)^(N-k) = 0

— two real equations for the damping ``lambda(sigma)`` and frequency ``omega(sigma)``. In the
limit cycle lambda = 0 and the monic polynomial with coefficients ``C_k(sigma)`` has a root
``i omega_s``: its (N-1)-th Hurwitz determinant ``R(sigma)`` vanishes. For N = 4,
``R = A B C - A^2 D - C^2`` (the full form; Eq. 10 as transcribed omits ``- C^2``) and
``omega_s^2 = C / A`` (Eq. 12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.polynomial import Polynomial
from scipy.integrate import quad

from hp115id.errors import ParameterError
from hp115id.limitcycle.operator import OddOperator, hurwitz_determinant


def discriminant(op: OddOperator) -> Polynomial:
    """R as a polynomial in ``u = sigma^2`` (the (N-1)-th Hurwitz determinant)."""
    return hurwitz_determinant(op.equivalent_polynomials(), op.order - 1)


def eq9_residual(op: OddOperator, sigma: float, lam: float, omega: float) -> complex:
    """Left side of the generalised Eq. (9) (complex; zero at a solution)."""
    N = op.order
    total = complex(lam, omega) ** N
    s2n = sigma ** (2 * np.arange(op.n_powers))
    gains = op.gains()
    for k in range(1, N + 1):
        for n in range(op.n_powers):
            c = op.coefficients[k - 1, n]
            if c:
                total += s2n[n] * gains[n] * c * complex((2 * n + 1) * lam, omega) ** (N - k)
    return total


def eq9_jacobian(op: OddOperator, sigma: float, lam: float, omega: float) -> np.ndarray:
    """Real 2x2 Jacobian of (Re, Im) of :func:`eq9_residual` with respect to (lambda, omega)."""
    N = op.order
    s = complex(lam, omega)
    d_lam = N * s ** (N - 1)
    d_om = 1j * N * s ** (N - 1)
    s2n = sigma ** (2 * np.arange(op.n_powers))
    gains = op.gains()
    for k in range(1, N + 1):
        power = N - k
        if power == 0:
            continue
        for n in range(op.n_powers):
            c = op.coefficients[k - 1, n]
            if c:
                m = 2 * n + 1
                base = s2n[n] * gains[n] * c * power * complex(m * lam, omega) ** (power - 1)
                d_lam += base * m
                d_om += base * 1j
    return np.array([[d_lam.real, d_om.real], [d_lam.imag, d_om.imag]])


def solve_eq9(op: OddOperator, sigma: float, guess: tuple[float, float],
              tol: float = 1e-12, max_iter: int = 50) -> tuple[float, float]:
    """Newton's method on Eq. (9): (lambda, omega) at amplitude ``sigma`` near ``guess``."""
    lam, omega = guess
    for _ in range(max_iter):
        r = eq9_residual(op, sigma, lam, omega)
        J = eq9_jacobian(op, sigma, lam, omega)
        step = np.linalg.solve(J, [-r.real, -r.imag])
        lam, omega = lam + step[0], omega + step[1]
        if abs(step[0]) + abs(step[1]) < tol * (1 + abs(omega)):
            return float(lam), float(abs(omega))
    raise ParameterError(f"Eq. (9) did not converge at sigma = {sigma:g} (start {guess})")


def linear_oscillatory_root(op: OddOperator) -> complex:
    """The small-amplitude oscillatory root (largest imaginary part) of the linear operator."""
    roots = np.roots(op.characteristic(0.0))
    oscillatory = [r for r in roots if r.imag > 1e-12]
    if not oscillatory:
        raise ParameterError("the linear operator has no oscillatory root: nothing to average")
    return complex(max(oscillatory, key=lambda r: r.imag))


@dataclass(frozen=True)
class AveragedCycle:
    """A limit cycle predicted by averaging.

    Attributes
    ----------
    sigma_s : float
        First-harmonic amplitude of x (for the HP 115, beta in rad).
    omega_s : float
        Frequency (rad/s), Eq. (12).
    stable : bool
        ``dlambda_dsigma < 0`` and every other root of the equivalent polynomial stable.
    dlambda_dsigma : float
        Slope of the damping through the cycle (1/s per unit amplitude).
    """

    sigma_s: float
    omega_s: float
    stable: bool
    dlambda_dsigma: float

    def to_dict(self) -> dict[str, Any]:
        return {"sigma_s": self.sigma_s, "omega_s": self.omega_s, "stable": self.stable,
                "dlambda_dsigma": self.dlambda_dsigma}


@dataclass(frozen=True)
class AveragingResult:
    """Everything the averaging method says about one operator.

    Attributes
    ----------
    exists : bool
        At least one limit cycle.
    reason : str or None
        Why there is none (``None`` when one exists).
    R0, dR_du0 : float
        R(0) and dR/d(sigma^2) at 0.
    lambda0, omega0 : float
        Linear damping and frequency of the oscillatory root (1/s, rad/s).
    cycles : list of AveragedCycle
        Every positive root of R with an imaginary pair, by increasing amplitude.
    first_approximation_sigma : float or None
        Eq. (11): ``sqrt(-R(0) / R'(0))`` when real.
    """

    op: OddOperator
    exists: bool
    reason: str | None
    R0: float
    dR_du0: float
    lambda0: float
    omega0: float
    cycles: list[AveragedCycle]
    first_approximation_sigma: float | None
    R: Polynomial = field(repr=False)

    @property
    def stable(self) -> AveragedCycle | None:
        """The first stable cycle (the one a growing record settles onto), or ``None``."""
        return next((c for c in self.cycles if c.stable), None)

    def damping_curve(self, sigmas: np.ndarray) -> pd.DataFrame:
        """lambda(sigma) and omega(sigma) from Eq. (9), continued from the linear root."""
        rows = []
        guess = (self.lambda0, self.omega0)
        for sigma in np.asarray(sigmas, dtype=float):
            guess = solve_eq9(self.op, float(sigma), guess)
            rows.append({"sigma": sigma, "lambda": guess[0], "omega": guess[1]})
        return pd.DataFrame(rows)

    def to_frame(self) -> pd.DataFrame:
        """One row per cycle."""
        return pd.DataFrame([c.to_dict() for c in self.cycles])

    def plot(self, ax: Any = None, sigma_max: float | None = None) -> Any:
        """lambda(sigma) (and the cycles as markers)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        top = sigma_max or 1.5 * max([c.sigma_s for c in self.cycles] or [1.0])
        curve = self.damping_curve(np.linspace(0, top, 200))
        ax.plot(curve["sigma"], curve["lambda"], label="lambda(sigma), Eq. (9)")
        for c in self.cycles:
            ax.plot(c.sigma_s, 0.0, "o" if c.stable else "s", mfc="none" if not c.stable else None,
                    label=f"{'stable' if c.stable else 'unstable'} cycle")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("amplitude sigma")
        ax.set_ylabel("lambda [1/s]")
        ax.legend()
        return ax.figure


def average(op: OddOperator) -> AveragingResult:
    """Apply the averaging method: limit cycles, their stability, and the reason if none."""
    R = discriminant(op)
    R0 = float(R(0.0))
    dR0 = float(R.deriv()(0.0))
    root0 = linear_oscillatory_root(op)
    first = None
    if dR0 != 0 and -R0 / dR0 > 0:
        first = math.sqrt(-R0 / dR0)
    cycles: list[AveragedCycle] = []
    for u in _positive_real_roots(R):
        cycle = _cycle_at(op, math.sqrt(u))
        if cycle is not None:
            cycles.append(cycle)
    reason = None
    if not cycles:
        if first is None:
            reason = (f"no limit cycle: R(0) = {R0:.4g} and dR/dsigma^2 = {dR0:.4g} have the same "
                      "sign" if R0 * dR0 > 0 else
                      f"no limit cycle: R(sigma) has no positive root (R(0) = {R0:.4g})")
        else:
            reason = "no limit cycle: R(sigma) has no positive root with an oscillatory pair"
    return AveragingResult(
        op=op, exists=bool(cycles), reason=reason, R0=R0, dR_du0=dR0,
        lambda0=root0.real, omega0=root0.imag, cycles=cycles,
        first_approximation_sigma=first, R=R,
    )


def _positive_real_roots(R: Polynomial) -> list[float]:
    coef = np.trim_zeros(R.coef, "b")
    if len(coef) < 2:
        return []
    roots = np.asarray(Polynomial(coef).roots(), dtype=complex)
    scale = max(1.0, float(np.max(np.abs(roots))))
    real = sorted(float(r.real) for r in roots if abs(r.imag) < 1e-9 * scale and r.real > 0)
    return real


def _cycle_at(op: OddOperator, sigma: float) -> AveragedCycle | None:
    """Check that R's root is an oscillatory pair on the imaginary axis; classify stability."""
    roots = np.roots(op.characteristic(sigma))
    axis = [r for r in roots if r.imag > 0 and abs(r.real) < 1e-6 * (1 + abs(r))]
    if not axis:
        return None
    omega = float(max(axis, key=lambda r: r.imag).imag)
    h = 1e-5 * sigma
    lam_plus, _ = solve_eq9(op, sigma + h, (0.0, omega))
    lam_minus, _ = solve_eq9(op, sigma - h, (0.0, omega))
    slope = (lam_plus - lam_minus) / (2 * h)
    others = [r for r in roots if not np.isclose(r, complex(0, omega), atol=1e-6 * (1 + omega))
              and not np.isclose(r, complex(0, -omega), atol=1e-6 * (1 + omega))]
    others_stable = all(r.real < 0 for r in others)
    return AveragedCycle(sigma_s=sigma, omega_s=omega, stable=bool(slope < 0 and others_stable),
                         dlambda_dsigma=float(slope))


def cubic_closed_form(quartic_rows: np.ndarray) -> tuple[float | None, float | None]:
    """Eqs. (15)-(16) for a cubic nonlinearity with a3 = 0: (sigma_s, omega_s) or Nones.

    ``sigma_s^2 = (4/3)(c1^2 - a1 b1 c1 + a1^2 d1) / (a1 b1 c3 + a1 b3 c1 - a1^2 d3 - 2 c1 c3)``
    and ``omega_s^2 = (c1 + (3/4) c3 sigma_s^2) / a1`` (3/4 = X(1); the printed 2/3 does not
    follow from Eq. 12). These are Eq. (11)'s first approximation, not the exact root of R.
    """
    q = np.asarray(quartic_rows, dtype=float)
    if q.shape[0] < 2:
        return None, None
    (a1, b1, c1, d1), (_, b3, c3, d3) = q[0], q[1]
    num = c1**2 - a1 * b1 * c1 + a1**2 * d1
    den = a1 * b1 * c3 + a1 * b3 * c1 - a1**2 * d3 - 2 * c1 * c3
    if den == 0 or num / den <= 0:
        return None, None
    s2 = 4 / 3 * num / den
    w2 = (c1 + 0.75 * c3 * s2) / a1
    return math.sqrt(s2), (math.sqrt(w2) if w2 > 0 else None)


@dataclass(frozen=True)
class Envelope:
    """Time to grow between two amplitudes (Eq. 13) and the approximation of Eq. (14)."""

    sigma: np.ndarray
    time_eq13_s: np.ndarray
    time_eq14_s: np.ndarray

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"sigma": self.sigma, "t_eq13_s": self.time_eq13_s,
                             "t_eq14_s": self.time_eq14_s})


def envelope(result: AveragingResult, sigma_1: float, sigma_2: float,
             points: int = 200) -> Envelope:
    """Amplitude against time from ``sigma_1`` (at t = 0) to ``sigma_2``.

    Eq. (13): ``t = int dsigma / (lambda(sigma) sigma)`` with lambda from Eq. (9); Eq. (14):
    ``lambda = lambda0 (1 - (sigma/sigma_s)^2)``, whose integral is closed-form. sigma_s is the
    first stable cycle above sigma_1 (if none, Eq. 14 is NaN).
    """
    if not (0 < sigma_1 < sigma_2):
        raise ParameterError(f"need 0 < sigma_1 < sigma_2, got {sigma_1}, {sigma_2}")
    sig = np.linspace(sigma_1, sigma_2, points)
    curve = result.damping_curve(np.concatenate([np.linspace(0, sigma_1, 20)[:-1], sig]))
    lam = curve["lambda"].to_numpy()[19:]
    if np.any(lam == 0) or np.any(np.sign(lam) != np.sign(lam[0])):
        raise ParameterError("lambda changes sign between sigma_1 and sigma_2: the envelope "
                             "never reaches sigma_2 (a limit cycle lies between)")
    lam_fn = _interp(sig, lam)
    times = np.array([quad(lambda s: 1.0 / (lam_fn(s) * s), sigma_1, s_end)[0]
                      for s_end in sig])
    stable = [c.sigma_s for c in result.cycles if c.stable and c.sigma_s > sigma_1]
    if stable:
        ss, l0 = stable[0], result.lambda0

        def closed(s: np.ndarray) -> np.ndarray:
            return (np.log(s) - 0.5 * np.log(np.abs(ss**2 - s**2))) / l0

        approx = closed(sig) - closed(np.array([sigma_1]))
    else:
        approx = np.full_like(sig, np.nan)
    return Envelope(sigma=sig, time_eq13_s=times, time_eq14_s=approx)


def _interp(x: np.ndarray, y: np.ndarray) -> Any:
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(x, y)
    return lambda s: float(spline(s))
