"""Limit cycles of the lateral equations (1a)-(1e): averaging on the quartic and exact orbits.

The exact orbits use the reduced state ``(beta, p, r, chi)`` with ``chi = g1 phi - g2 psi``:
phi and psi enter Eq. (1a) only through chi, so the five-state system has a neutral direction
(the heading root) and its periodic orbits come in a family; the reduced one has isolated
orbits. phi and psi themselves follow from ``phi' = p``, ``psi' = r`` (their first harmonics are
``p / (i omega)`` and ``r / (i omega)``).

Phases are of the first harmonic of each channel relative to beta's, in degrees in (-180, 180]:
``x(t) ~ |X| cos(omega t + arg X)`` with beta's phase taken as zero (the paper's Table 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from hp115id.dynamics import LateralDynamics
from hp115id.kernel_cache import check_kernel
from hp115id.limitcycle.averaging import AveragingResult, average
from hp115id.limitcycle.exact import PeriodicOrbit, ShootingError, settle_onto_section, shoot
from hp115id.limitcycle.operator import OddOperator, harmonic_gain
from hp115id.results import Result, figure_of

CHANNELS = ("p", "r", "phi", "psi")
#: the unit of each channel's amplitude, as a key suffix
UNIT_SUFFIX = {"p": "rad_s", "r": "rad_s", "phi": "rad", "psi": "rad"}


def _odd_scalar(coefficients: tuple[float, ...], x: float) -> tuple[float, float]:
    """Odd polynomial and its slope at a float (pure Python: the integrators call this
    tens of thousands of times, where numpy's per-call overhead dominates)."""
    x2 = x * x
    value = slope = 0.0
    for k in range(len(coefficients) - 1, -1, -1):
        c = coefficients[k]
        value = value * x2 + c
        slope = slope * x2 + (2 * k + 1) * c
    return value * x, slope


def reduced_field(dyn: LateralDynamics) -> tuple[Any, Any]:
    """Vector field and Jacobian of ``(beta, p, r, chi)`` (no controls, no gust)."""
    fc = dyn.condition
    g1, g2, inv_V = fc.g1, fc.g2, 1.0 / fc.V
    Yb, Lb, Nb = (tuple(float(c) for c in col) for col in (dyn.Yb, dyn.Lb, dyn.Nb))
    Yp, Yr, Lp, Lr, Np, Nr = dyn.Yp, dyn.Yr, dyn.Lp, dyn.Lr, dyn.Np, dyn.Nr

    def f(z: np.ndarray) -> np.ndarray:
        beta, p, r, chi = (float(v) for v in z)
        y, _ = _odd_scalar(Yb, beta)
        lb, _ = _odd_scalar(Lb, beta)
        nb, _ = _odd_scalar(Nb, beta)
        return np.array([y + Yp * p + Yr * r + chi * inv_V, lb + Lp * p + Lr * r,
                         nb + Np * p + Nr * r, g1 * p - g2 * r])

    def jac(z: np.ndarray) -> np.ndarray:
        beta = float(z[0])
        _, dy = _odd_scalar(Yb, beta)
        _, dl = _odd_scalar(Lb, beta)
        _, dn = _odd_scalar(Nb, beta)
        return np.array([[dy, Yp, Yr, inv_V], [dl, Lp, Lr, 0.0], [dn, Np, Nr, 0.0],
                         [0.0, g1, -g2, 0.0]])

    return f, jac


def phasors(dyn: LateralDynamics, sigma: float, omega: float) -> dict[str, complex]:
    """First-harmonic phasors of p, r, phi, psi, chi per unit beta phasor, from the
    describing-function (equivalent linear) beta column at amplitude ``sigma``."""
    p, r, chi = (complex(v[0]) for v in _phasors_many(dyn, np.array([sigma]),
                                                       np.array([omega])))
    s = complex(0.0, omega)
    return {"p": p, "r": r, "phi": p / s, "psi": r / s, "chi": chi}


def _phasors_many(dyn: LateralDynamics, sigma: np.ndarray, omega: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The p, r and chi phasors of :func:`phasors` for one condition or a batch of N (every
    derivative an array over them), at amplitudes and frequencies of shape (N,)."""
    terms = len(dyn.Yb)
    gains = np.array([harmonic_gain(n) for n in range(terms)])
    weights = gains[:, None] * sigma[None, :] ** (2 * np.arange(terms))[:, None]
    Lb = np.sum(np.reshape(dyn.Lb, (terms, -1)) * weights, axis=0)
    Nb = np.sum(np.reshape(dyn.Nb, (terms, -1)) * weights, axis=0)
    s = 1j * omega
    M = np.empty((len(sigma), 2, 2), dtype=complex)
    M[:, 0, 0], M[:, 0, 1] = s - dyn.Lp, -dyn.Lr
    M[:, 1, 0], M[:, 1, 1] = -dyn.Np, s - dyn.Nr
    with np.errstate(invalid="ignore"):  # a NaN guess (no start) stays NaN
        p, r = np.moveaxis(np.linalg.solve(M, np.stack([Lb, Nb], axis=1)[..., None])[..., 0],
                           -1, 0)
        chi = (dyn.condition.g1 * p - dyn.condition.g2 * r) / s
    return p, r, chi


@dataclass(frozen=True)
class LateralCycle:
    """One Dutch-roll limit cycle (approximate or exact).

    Attributes
    ----------
    method : {"approx", "exact"}
        Averaging or an exact periodic orbit.
    sigma_s_rad : float
        First-harmonic sideslip amplitude (rad).
    omega_s : float
        Frequency (rad/s); also ``omega_s_rad_s``.
    stable : bool
        Whether neighbouring motions settle onto it.
    channel_phasors : dict
        First-harmonic phasor of ``p, r, phi, psi`` per unit beta phasor.
    beta_peak_rad, period_s, floquet_multipliers, orbit
        Exact orbits only: peak sideslip, period, Floquet multipliers, the sampled orbit.
    """

    method: str
    sigma_s_rad: float
    omega_s: float
    stable: bool
    channel_phasors: dict[str, complex]
    beta_peak_rad: float | None = None
    period_s: float | None = None
    floquet_multipliers: list[complex] | None = None
    orbit: PeriodicOrbit | None = field(default=None, repr=False)

    @property
    def omega_s_rad_s(self) -> float:
        """Frequency (rad/s)."""
        return self.omega_s

    @property
    def frequency_hz(self) -> float:
        """Frequency (Hz)."""
        return self.omega_s / (2 * math.pi)

    @property
    def amplitudes(self) -> dict[str, float]:
        """First-harmonic amplitude of each channel: beta, phi, psi in rad, p, r in rad/s."""
        return {"beta": self.sigma_s_rad,
                **{n: abs(self.channel_phasors[n]) * self.sigma_s_rad for n in CHANNELS}}

    @property
    def phases_deg(self) -> dict[str, float]:
        """Phase of each channel's first harmonic relative to beta's (deg, module docstring)."""
        return {n: _phase_deg(self.channel_phasors[n]) for n in CHANNELS}

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (keys are the CLI contract). Keys with units are aliases of the
        older ones: ``omega_s_rad_s`` is ``omega_s``, ``p_amp_rad_s`` is ``p_amp``, ..."""
        out: dict[str, Any] = {"sigma_s_rad": self.sigma_s_rad, "omega_s": self.omega_s,
                               "omega_s_rad_s": self.omega_s, "stable": self.stable}
        amps = self.amplitudes
        for name in CHANNELS:
            out[f"{name}_amp"] = amps[name]
        for name in CHANNELS:  # the same with their units in the key
            out[f"{name}_amp_{UNIT_SUFFIX[name]}"] = amps[name]
        for name, phase in self.phases_deg.items():
            out[f"{name}_phase_deg"] = phase
        if self.method == "exact":
            out["beta_peak_rad"] = self.beta_peak_rad
            out["period_s"] = self.period_s
            out["floquet_multipliers"] = [[m.real, m.imag] for m in self.floquet_multipliers or []]
        return out

    def __repr__(self) -> str:
        return (f"LateralCycle({self.method}, {'stable' if self.stable else 'unstable'}, "
                f"sideslip {math.degrees(self.sigma_s_rad):.3g} deg, "
                f"bank {math.degrees(self.amplitudes['phi']):.3g} deg, "
                f"{self.frequency_hz:.3g} Hz)")


def _phase_deg(z: complex) -> float:
    deg = math.degrees(math.atan2(z.imag, z.real))
    return 180.0 if deg <= -180.0 else deg


@dataclass(frozen=True, repr=False)
class LimitCycles(Result):
    """The Dutch-roll limit cycles at one flight condition.

    Attributes
    ----------
    method : {"approx", "exact"}
        Averaging (Eqs. 9-12) or exact periodic orbits started from it.
    averaging : AveragingResult
        What the averaging method found (R(0), the linear root, every cycle).
    cycles : list of LateralCycle
        Every cycle found, by increasing amplitude.
    alpha_deg, variant
        The flight condition, when known.
    """

    method: str
    averaging: AveragingResult
    cycles: list[LateralCycle]
    alpha_deg: float | None = None
    variant: str | None = None

    @property
    def exists(self) -> bool:
        """Whether at least one limit cycle was found."""
        return bool(self.cycles)

    @property
    def stable(self) -> LateralCycle | None:
        """The stable cycle (the one a record settles onto), or ``None``."""
        return next((c for c in self.cycles if c.stable), None)

    @property
    def reason(self) -> str | None:
        """Why there is no cycle (``None`` when there is one)."""
        if self.cycles:
            return None
        return self.averaging.reason or "no periodic orbit found near the averaging prediction"

    def to_dict(self) -> dict[str, Any]:
        """``{"exists", "reason", "R0", "lambda0", "cycles"}`` plus ``method, omega0`` and,
        when known, ``alpha_deg`` and ``variant`` (the CLI's contract)."""
        out: dict[str, Any] = {
            "method": self.method, "exists": self.exists, "reason": self.reason,
            "R0": self.averaging.R0, "lambda0": self.averaging.lambda0,
            "omega0": self.averaging.omega0, "cycles": [c.to_dict() for c in self.cycles]}
        if self.alpha_deg is not None:
            out["alpha_deg"] = self.alpha_deg
        if self.variant is not None:
            out["variant"] = self.variant
        return out

    def to_frame(self) -> pd.DataFrame:
        """One row per cycle (the keys of ``to_dict()["cycles"]``)."""
        rows = [{k: v for k, v in c.to_dict().items() if k != "floquet_multipliers"}
                for c in self.cycles]
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None) -> Any:
        """The averaged damping lambda(sigma) of Eq. (9) with the cycles marked; for exact
        cycles, the orbits in the (beta, p) plane beside it. Returns the Figure."""
        import matplotlib.pyplot as plt

        orbits = [c for c in self.cycles if c.orbit is not None]
        if ax is None:
            _, axes = plt.subplots(1, 2 if orbits else 1, figsize=(10 if orbits else 6, 4),
                                   squeeze=False)
            ax, side = axes[0, 0], (axes[0, 1] if orbits else None)
        else:
            side = None
        self.averaging.plot(ax)
        ax.set_xlabel("sideslip amplitude sigma [rad]")
        ax.set_title(self._title())
        if side is not None:
            for c in orbits:
                assert c.orbit is not None
                z = c.orbit.samples
                side.plot(np.degrees(z[:, 0]), np.degrees(z[:, 1]),
                          label=f"{'stable' if c.stable else 'unstable'} orbit")
            side.set_xlabel("sideslip beta [deg]")
            side.set_ylabel("roll rate p [deg/s]")
            side.set_title("exact periodic orbits")
            side.legend()
        return figure_of(ax)

    def _title(self) -> str:
        where = f"{self.variant}, alpha = {self.alpha_deg:g} deg" if self.alpha_deg is not None \
            else "limit cycles"
        return f"{where} ({self.method})"

    def __repr__(self) -> str:
        body = ", ".join(repr(c) for c in self.cycles) or f"none: {self.reason}"
        return f"LimitCycles({self._title()}: {body})"


#: the name earlier versions used
LateralLimitCycles = LimitCycles


def predict_approx(dyn: LateralDynamics) -> LimitCycles:
    """Averaging on Eq. (2): every cycle with its amplitudes and phases (Table 2)."""
    result = average(OddOperator.from_quartic(dyn.quartic()))
    cycles = [LateralCycle("approx", c.sigma_s, c.omega_s, c.stable,
                           phasors(dyn, c.sigma_s, c.omega_s)) for c in result.cycles]
    return LimitCycles("approx", result, cycles, *_condition_of(dyn))


def exact_orbit(dyn: LateralDynamics, sigma_guess: float, omega_guess: float,
                stable_guess: bool | None = None, samples: int = 256,
                kernel: str = "compiled") -> LateralCycle:
    """The periodic orbit of Eqs. (1a)-(1e) nearest an averaging prediction.

    The start is the averaging orbit (beta = sigma sin(omega t), the other channels from their
    phasors) at the section beta = 0, beta' > 0. If Newton from there fails, the start is first
    relaxed onto the orbit by integrating forward (stable) or backward (unstable) in time.
    ``kernel``: numba-compiled shooting (fixed-step 8th-order flow) or the reference (scipy's
    adaptive DOP853 through the Python field), see :data:`hp115id.kernel_cache.KERNELS`.
    """
    check_kernel(kernel, "exact_orbit")
    f, jac = reduced_field(dyn)
    starts, periods = _averaging_starts(dyn, np.array([sigma_guess]), np.array([omega_guess]))
    z0, T = starts[0], float(periods[0])
    if kernel == "compiled":
        from hp115id.limitcycle import kernels

        coef, rates = kernels.pack(dyn)

        def solve(start: np.ndarray, period: float) -> PeriodicOrbit:
            return kernels.shoot_lateral(coef, rates, start, period, samples)
    else:
        def solve(start: np.ndarray, period: float) -> PeriodicOrbit:
            return shoot(f, jac, start, period, phase_index=0, samples=samples)
    try:
        orbit = solve(z0, T)
    except ShootingError:
        if stable_guess is None:
            raise
        z0, T = settle_onto_section(f, z0, 0, T, direction=1.0, backward=not stable_guess)
        orbit = solve(z0, T)
    if _on_trim(orbit, sigma_guess):
        raise ShootingError("shooting fell onto the trim point, not a limit cycle")
    return cycle_from_orbit(orbit)


def _averaging_starts(dyn: LateralDynamics, sigma: np.ndarray, omega: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Shooting's starts (N, 4) and periods (N,) from averaging cycles (amplitudes and
    frequencies (N,); one condition or a batch of N): the averaging orbit ``Re(v e^{i
    theta})``, v the phasors of (beta, p, r, chi) per unit beta, at theta = -pi/2, the section
    beta = 0 with beta rising."""
    p, r, chi = _phasors_many(dyn, sigma, omega)
    starts = sigma[:, None] * np.stack([np.zeros_like(sigma), p.imag, r.imag, chi.imag], axis=1)
    return starts, 2 * math.pi / omega


def _on_trim(orbit: PeriodicOrbit, sigma_guess: float) -> bool:
    """Whether shooting from a cycle of amplitude ``sigma_guess`` fell onto the trim point."""
    return bool(orbit.peak(0) < 1e-3 * sigma_guess)


def first_orbits(dyn: LateralDynamics, sigma_guess: np.ndarray, omega_guess: np.ndarray,
                 samples: int = 256) -> list[PeriodicOrbit | None]:
    """:func:`exact_orbit`'s first attempt for a batch of conditions in one compiled call.

    Parameters
    ----------
    dyn : LateralDynamics
        A batch (from a batch condition, :meth:`hp115id.aircraft.Aircraft.at_many_scaled`):
        every derivative an array over N conditions.
    sigma_guess, omega_guess : ndarray, shape (N,)
        The averaging's cycle at each (NaN where there is none: that orbit is None).
    samples : int
        Points of each orbit over one period.

    Returns
    -------
    list
        Per condition the orbit Newton finds from the averaging orbit, ``None`` where
        :func:`exact_orbit` would go on (relaxing the start onto the orbit) or give up:
        shooting failed, or it fell onto the trim point.
    """
    from hp115id.limitcycle import kernels

    sigma = np.asarray(sigma_guess, dtype=float)
    omega = np.asarray(omega_guess, dtype=float)
    orbits = kernels.shoot_many(*_averaging_starts(dyn, sigma, omega), *kernels.pack_many(dyn),
                                samples)
    return [None if orbit is None or _on_trim(orbit, sigma[i]) else orbit
            for i, orbit in enumerate(orbits)]


def cycle_from_orbit(orbit: PeriodicOrbit) -> LateralCycle:
    """First harmonics, peak and Floquet multipliers of a reduced-state orbit."""
    b1 = orbit.harmonic(0)
    w = orbit.omega
    p1, r1 = orbit.harmonic(1) / b1, orbit.harmonic(2) / b1
    chans = {"p": p1, "r": r1, "phi": p1 / complex(0, w), "psi": r1 / complex(0, w)}
    multipliers = [*list(orbit.multipliers), complex(1.0, 0.0)]  # + the heading direction
    return LateralCycle("exact", abs(b1), w, orbit.stable, chans, beta_peak_rad=orbit.peak(0),
                        period_s=orbit.period_s, floquet_multipliers=multipliers, orbit=orbit)


def predict_exact(dyn: LateralDynamics, kernel: str = "compiled") -> LimitCycles:
    """Exact periodic orbits started from each averaging prediction (``kernel``: see
    :func:`exact_orbit`)."""
    approx = predict_approx(dyn)
    cycles = []
    for c in approx.cycles:
        try:
            cycles.append(exact_orbit(dyn, c.sigma_s_rad, c.omega_s, stable_guess=c.stable,
                                      kernel=kernel))
        except ShootingError:
            continue
    return LimitCycles("exact", approx.averaging, cycles, approx.alpha_deg, approx.variant)


def _condition_of(dyn: LateralDynamics) -> tuple[float | None, str | None]:
    fc = dyn.condition
    alpha = getattr(fc, "alpha_rad", None)
    if alpha is None or np.ndim(alpha):
        return None, None
    return math.degrees(float(alpha)), str(fc.variant)
