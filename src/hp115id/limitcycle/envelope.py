"""Extrapolating a growing oscillation to its final amplitude (the paper's sqrt(3) rule).

From a record ``x(t)`` that grows into a limit cycle:

1. the envelope: |x| at each extremum (one per half cycle, refined by a parabola through the
   three samples around it), after a zero-phase low-pass filter when the record is noisy;
2. a smooth envelope sigma(t): Richards' growth curve fitted by least squares
   (:func:`richards`), because peak picking is noisiest exactly at the inflection. Its growth
   law ``lambda(sigma) = lambda0 (1 - (sigma/sigma_s)^nu)`` contains the paper's Eq. (14)
   (nu = 2) and lets the data bend away from it;
3. the paper's estimate: the inflection ``(t_i, sigma_i)`` of that envelope and
   ``sigma_s = sqrt(3) sigma_i`` (exact when lambda is linear in sigma^2, i.e. nu = 2);
4. a refined estimate: the fitted growth law's own terminal amplitude sigma_s.

Standard deviations of both come from a moving-block bootstrap of the envelope residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import least_squares

from hp115id.errors import ParameterError
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]
SQRT3 = math.sqrt(3.0)
#: Block length (envelope points) of the moving-block bootstrap.
BLOCK = 6
#: Envelope points in the running median that gives the fit its start (odd).
PILOT_WIDTH = 9


class ExtrapolationError(ParameterError):
    """The record cannot be extrapolated (does not grow, no inflection, too short)."""


@dataclass(frozen=True)
class EnvelopeSamples:
    """Envelope points: times (s) and amplitudes of the extrema."""

    time_s: FloatArray
    amplitude: FloatArray


def extrema_envelope(t: FloatArray, x: FloatArray, lowpass_hz: float | None = None
                     ) -> EnvelopeSamples:
    """Half the rise or fall between successive extrema of x, at their mid time.

    Each extremum is refined by a parabola through the three samples around it. Taking half
    the peak-to-peak swing makes the envelope immune to a constant bias (a sensor offset, a
    trim not exactly zero); its time is the mean of the two extrema's times.

    Parameters
    ----------
    t, x : ndarray
        Uniformly sampled record.
    lowpass_hz : float, optional
        Cut-off of a zero-phase 4th-order Butterworth filter applied first (use about three
        times the oscillation frequency on noisy records).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = float(t[1] - t[0])
    if lowpass_hz is not None:
        nyquist = 0.5 / dt
        if lowpass_hz < nyquist:
            from scipy.signal import butter, filtfilt  # (scipy.signal takes 0.7 s to import)

            b, a = butter(4, lowpass_hz / nyquist)
            x = filtfilt(b, a, x)
    i = np.arange(1, len(x) - 1)
    is_max = (x[i] > x[i - 1]) & (x[i] >= x[i + 1])
    is_min = (x[i] < x[i - 1]) & (x[i] <= x[i + 1])
    idx = i[is_max | is_min]
    times, values = [], []
    for k in idx:
        y0, y1, y2 = x[k - 1], x[k], x[k + 1]
        denom = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
        times.append(t[k] + shift * dt)
        values.append(y1 - 0.25 * (y0 - y2) * shift)
    tv, xv = np.asarray(times), np.asarray(values)
    alternate = np.sign(np.diff(xv)) != 0
    mid_t = 0.5 * (tv[1:] + tv[:-1])[alternate]
    half_swing = 0.5 * np.abs(np.diff(xv))[alternate]
    return EnvelopeSamples(mid_t, half_swing)


@dataclass(frozen=True, repr=False)
class Extrapolation(Result):
    """The result of :func:`extrapolate`.

    Attributes
    ----------
    sigma_i, t_i : float
        Envelope amplitude and time at the inflection.
    sigma_s_sqrt3 : float
        ``sqrt(3) sigma_i``, the paper's terminal amplitude.
    sigma_s_refined : float
        Root of the fitted growth law lambda(sigma).
    *_sd : float
        Bootstrap standard deviations.
    lambda0 : float
        Fitted small-amplitude growth rate (1/s).
    growth_law : list of float
        Richards parameters ``[sigma_s, k, nu, t0]`` (lambda0 = k / nu).
    meta : dict
        The record, channel, low-pass and (simulated records) the true terminal amplitude.
    theory : dict or None
        For a simulated record, the averaging theory's envelope of its model from the
        envelope at ``t_1_s``: ``sigma_rad`` and the times of Eqs. (13) and (14).
    """

    sigma_i: float
    t_i: float
    sigma_s_sqrt3: float
    sigma_s_refined: float
    sigma_i_sd: float
    t_i_sd: float
    sigma_s_sqrt3_sd: float
    sigma_s_refined_sd: float
    lambda0: float
    growth_law: list[float]
    samples: EnvelopeSamples = field(repr=False)
    smooth_time_s: FloatArray = field(repr=False)
    smooth_amplitude: FloatArray = field(repr=False)
    meta: dict[str, Any] = field(default_factory=dict)
    theory: dict[str, Any] | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the CLI contract keys first)."""
        return {
            "sigma_i": self.sigma_i, "t_i": self.t_i, "sigma_s_sqrt3": self.sigma_s_sqrt3,
            "sigma_s_refined": self.sigma_s_refined, "sigma_i_sd": self.sigma_i_sd,
            "t_i_sd": self.t_i_sd, "sigma_s_sqrt3_sd": self.sigma_s_sqrt3_sd,
            "sigma_s_refined_sd": self.sigma_s_refined_sd, "lambda0": self.lambda0,
            "growth_law": self.growth_law, "envelope_points": len(self.samples.time_s),
            **self.meta,
        }

    def __repr__(self) -> str:
        return (f"Extrapolation(inflection {self.sigma_i:.4g} at {self.t_i:.1f} s; terminal "
                f"sqrt(3) {self.sigma_s_sqrt3:.4g} +- {self.sigma_s_sqrt3_sd:.2g}, refined "
                f"{self.sigma_s_refined:.4g} +- {self.sigma_s_refined_sd:.2g})")

    def to_frame(self) -> pd.DataFrame:
        """The envelope samples: ``time_s``, ``amplitude``."""
        return pd.DataFrame({"time_s": self.samples.time_s, "amplitude": self.samples.amplitude})

    def plot(self, ax: Any = None, scale: float = 1.0, unit: str = "", truth: float | None = None
             ) -> Any:
        """Envelope samples, smooth envelope, inflection and both terminal estimates."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        ax.plot(self.samples.time_s, self.samples.amplitude * scale, ".", ms=3,
                label="envelope (extrema)")
        ax.plot(self.smooth_time_s, self.smooth_amplitude * scale, "-",
                label="smooth envelope (fitted growth law)")
        ax.plot([self.t_i], [self.sigma_i * scale], "ko", label="inflection")
        ax.axhline(self.sigma_s_sqrt3 * scale, color="C2", ls="--", label="sqrt(3) x inflection")
        ax.axhline(self.sigma_s_refined * scale, color="C3", ls=":", label="refined growth law")
        if truth is not None:
            ax.axhline(truth * scale, color="k", lw=0.8, label="true terminal amplitude")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"amplitude [{unit}]" if unit else "amplitude")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return figure_of(ax)


def extrapolate(t: FloatArray, x: FloatArray, lowpass_hz: float | None = None,
                bootstrap: int = 200, seed: int = 0) -> Extrapolation:
    """Estimate the terminal amplitude of a growing oscillation (see the module docstring).

    Raises
    ------
    ExtrapolationError
        Fewer than 12 envelope points, an envelope that does not grow by at least a factor of
        two, or one whose steepest growth is at the end of the record (no inflection yet).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) < 20 or len(t) != len(x):
        raise ExtrapolationError(f"record too short: {len(t)} samples (need >= 20)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ExtrapolationError("record has NaN or infinite values")
    samples = extrema_envelope(t, x, lowpass_hz)
    if len(samples.time_s) < 12:
        raise ExtrapolationError(f"record too short: {len(samples.time_s)} envelope points "
                                 "(need >= 12, about six cycles)")
    point = _estimate(samples.time_s, samples.amplitude)
    smooth_t, smooth_a, fitted = point["curve"]
    rng = np.random.default_rng(seed)
    resid = samples.amplitude - fitted
    draws = _bootstrap(samples.time_s, fitted, resid, point["params"], bootstrap, rng)
    sd = np.std(draws, axis=0, ddof=1) if len(draws) > 2 else np.full(4, np.nan)
    return Extrapolation(
        sigma_i=point["sigma_i"], t_i=point["t_i"], sigma_s_sqrt3=point["sigma_s_sqrt3"],
        sigma_s_refined=point["sigma_s_refined"], sigma_i_sd=float(sd[0]), t_i_sd=float(sd[1]),
        sigma_s_sqrt3_sd=float(sd[2]), sigma_s_refined_sd=float(sd[3]),
        lambda0=point["lambda0"], growth_law=point["growth_law"], samples=samples,
        smooth_time_s=smooth_t, smooth_amplitude=smooth_a,
    )


def _bootstrap(times: FloatArray, fitted: FloatArray, resid: FloatArray, params: FloatArray,
               count: int, rng: np.random.Generator) -> FloatArray:
    """``(sigma_i, t_i, sqrt(3) sigma_i, sigma_s)`` of ``count`` moving-block bootstrap
    envelopes (rows; draws that do not grow or have no inflection inside the record are
    left out, as :func:`_estimate` refuses them), every draw's fit started at the record's
    own (``params``) and all fitted at once (:func:`_fit_richards_many`)."""
    amps = np.array([fitted + _block_resample(resid, BLOCK, rng) for _ in range(count)]
                    ).reshape(count, len(times))
    fits = _fit_richards_many(times, amps[_grows(amps)], params)
    sigma_i, t_i, inside = _inflection(times, fits)
    return np.column_stack([sigma_i, t_i, SQRT3 * sigma_i, fits[:, 0]])[inside]


def _grows(amps: FloatArray) -> Any:
    """Whether an envelope (or each row of a batch) ends at least twice as high as it
    starts (medians of three points)."""
    return np.median(amps[..., -3:], axis=-1) >= 2.0 * np.median(amps[..., :3], axis=-1)


def _inflection(times: FloatArray, params: FloatArray) -> tuple[Any, Any, Any]:
    """``(sigma_i, t_i, inside)`` of fitted growth laws ``params`` (4,) or (B, 4): the
    inflection, where ``sigma = sigma_i`` and ``sigma'' = 0``, and whether it lies inside
    the record (2 % of its length from either end)."""
    sigma_s, k, nu, t0 = np.moveaxis(np.asarray(params, dtype=float), -1, 0)
    t_i = t0 - np.log(nu) / k
    margin = 0.02 * (times[-1] - times[0])
    return (sigma_s * (1.0 + nu) ** (-1.0 / nu), t_i,
            (times[0] + margin < t_i) & (t_i < times[-1] - margin))


def _block_resample(resid: FloatArray, block: int, rng: np.random.Generator) -> FloatArray:
    """Moving-block bootstrap: residuals of neighbouring half cycles are correlated."""
    n = len(resid)
    starts = rng.integers(0, max(1, n - block + 1), size=n // block + 1)
    return np.concatenate([resid[s:s + block] for s in starts])[:n]


def richards(t: FloatArray, sigma_s: float, k: float, nu: float, t0: float) -> FloatArray:
    """Richards' growth curve ``sigma_s (1 + exp(-k (t - t0)))^(-1/nu)``.

    It solves ``sigma' = (k/nu) sigma (1 - (sigma/sigma_s)^nu)``: nu = 2 is the paper's
    Eq. (14), ``lambda = lambda0 (1 - (sigma/sigma_s)^2)``; other nu let the data say how far
    the growth law is from linear in sigma^2. Its inflection is at
    ``sigma_i = sigma_s (1 + nu)^(-1/nu)`` (``sigma_s / sqrt(3)`` for nu = 2).
    """
    return np.asarray(sigma_s * _richards_terms(t, k, nu, t0)[0])


def _richards_terms(t: FloatArray, k: Any, nu: Any, t0: Any
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(sigma / sigma_s, log(1 + e^z), d log(1 + e^z) / dz, t - t0)`` with
    ``z = -k (t - t0)`` clipped to [-700, 700] (where exp stays finite; the derivative is
    zero where it was clipped); parameters scalars or columns (B, 1), one curve a row."""
    dt = np.asarray(t, dtype=float) - t0
    raw = -k * dt
    z = np.clip(raw, -700, 700)
    e = np.exp(z)
    log_base = np.log1p(e)
    return np.exp(-log_base / nu), log_base, np.where(raw == z, e / (1.0 + e), 0.0), dt


def richards_jacobian(t: FloatArray, sigma_s: float, k: float, nu: float, t0: float
                      ) -> FloatArray:
    """d :func:`richards` / d (sigma_s, k, nu, t0), shape (len(t), 4) (where the exponent
    is clipped, its derivatives are taken as zero)."""
    return _curve_and_jacobian(t, np.array([[sigma_s, k, nu, t0]], dtype=float))[1][0]


def _curve_and_jacobian(times: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`richards` and :func:`richards_jacobian` for parameter rows ``q`` (B, 4):
    (B, len(times)) and (B, len(times), 4), from one exponential and one logarithm a point."""
    sigma_s, k, nu, t0 = (q[:, i, None] for i in range(4))
    shape, log_base, slope, dt = _richards_terms(times, k, nu, t0)
    curve = sigma_s * shape
    dz = -curve / nu * slope                           # d sigma / dz
    return curve, np.stack([shape, -dz * dt, curve * log_base / nu**2, dz * k], axis=-1)


def pilot_envelope(amps: FloatArray, width: int = PILOT_WIDTH) -> FloatArray:
    """The envelope's running median over ``width`` points (the ends repeated): the start
    of the fit only. (A smoothing spline with its smoothing chosen by generalised
    cross-validation started the fit at the same optimum, to the fit's tolerance, in 50 to
    200 times the time: 0.1-1.2 s a record, in Python loops.)"""
    half = width // 2
    padded = np.concatenate([np.full(half, amps[0]), amps, np.full(half, amps[-1])])
    return np.asarray(np.median(np.lib.stride_tricks.sliding_window_view(padded, width),
                                axis=1))


def _initial_guess(times: FloatArray, smooth: FloatArray) -> np.ndarray:
    """The fit's start from a smoothed envelope: its top, its early growth rate, the time it
    passes top / sqrt(2)."""
    top = float(np.max(smooth))
    early = smooth < 0.3 * top
    if early.sum() >= 3:
        slope = np.polyfit(times[early], np.log(np.maximum(smooth[early], 1e-12)), 1)[0]
    else:
        slope = 2.0 / (times[-1] - times[0])
    lam0 = max(float(slope), 1e-6)
    t_half = float(times[int(np.argmax(smooth >= top / math.sqrt(2)))])
    return np.array([top, 2 * lam0, 2.0, t_half])


def _bounds(times: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Bounds of (sigma_s, k, nu, t0): positive amplitude and rate, nu in [0.1, 20], the
    centre within five record lengths of the record."""
    span = float(times[-1] - times[0])
    return (np.array([1e-12, 1e-8, 0.1, times[0] - 5 * span]),
            np.array([np.inf, np.inf, 20.0, times[-1] + 5 * span]))


def _fit_richards(times: FloatArray, amps: FloatArray, guess: np.ndarray) -> np.ndarray:
    lower, upper = _bounds(times)
    sol = least_squares(lambda q: richards(times, *q) - amps, np.clip(guess, lower, upper),
                        jac=lambda q: richards_jacobian(times, *q), bounds=(lower, upper),
                        x_scale="jac", max_nfev=2000)
    return np.asarray(sol.x)


def _fit_richards_many(times: FloatArray, amps: FloatArray, start: FloatArray,
                       iterations: int = 100) -> FloatArray:
    """:func:`_fit_richards` of every row of ``amps`` (B, len(times)), all from ``start``
    (the bootstrap's draws, started at the record's own fit), as one Levenberg-Marquardt
    iteration over the batch: the Gauss-Newton step damped by ``lam diag(J'J)`` (Marquardt's
    scaling, which makes it independent of the parameters' units, as ``x_scale="jac"`` does
    for scipy's), projected onto the bounds; a step that lowers a row's sum of squares is
    taken and its damping divided by 3, else the damping is multiplied by 4. A row has
    converged when a step lowers its sum of squares by less than 1e-10 of it while moving
    no parameter by more than 1e-8 of its size (scipy's tolerances are 1e-8 on both), or
    when no damping up to 1e10 finds a lower one. Rows that have not converged after
    ``iterations`` steps are finished by :func:`_fit_richards` (scipy's trust-region
    reflective method, one row at a time). scipy's solver, called once a draw, took 2 ms a
    draw (200 draws a record of 600 envelope points); both reach the same minimum to its
    tolerance (tests)."""
    lower, upper = _bounds(times)
    q = np.tile(np.clip(start, lower, upper), (len(amps), 1))
    curve, jac = _curve_and_jacobian(times, q)
    resid = curve - amps
    cost = np.sum(resid**2, axis=1)
    damping = np.full(len(amps), 1e-3)
    active = np.ones(len(amps), dtype=bool)
    for _ in range(iterations):
        rows = np.flatnonzero(active)
        if not len(rows):
            break
        jac_t = jac[rows].transpose(0, 2, 1)
        normal = jac_t @ jac[rows]
        scale = np.maximum(np.einsum("bii->bi", normal), 1e-300)
        lhs = normal + damping[rows, None, None] * (scale[:, :, None] * np.eye(4))
        step = np.linalg.solve(lhs, -(jac_t @ resid[rows][:, :, None]))[:, :, 0]
        trial = np.clip(q[rows] + step, lower, upper)
        trial_curve, trial_jac = _curve_and_jacobian(times, trial)
        trial_resid = trial_curve - amps[rows]
        trial_cost = np.sum(trial_resid**2, axis=1)
        better = trial_cost < cost[rows]   # False for NaN
        taken, refused = rows[better], rows[~better]
        small = ((cost[taken] - trial_cost[better] <= 1e-10 * cost[taken])
                 | (np.abs(trial[better] - q[taken]) <= 1e-8 * np.abs(q[taken])).all(axis=1))
        q[taken], jac[taken] = trial[better], trial_jac[better]
        resid[taken], cost[taken] = trial_resid[better], trial_cost[better]
        damping[taken] /= 3.0
        damping[refused] *= 4.0
        active[taken[small]] = False
        active[refused[damping[refused] > 1e10]] = False
    for row in np.flatnonzero(active):
        q[row] = _fit_richards(times, amps[row], q[row])
    return q


def _estimate(times: FloatArray, amps: FloatArray, guess: np.ndarray | None = None
              ) -> dict[str, Any]:
    if not _grows(amps):
        raise ExtrapolationError("the envelope does not grow (less than a factor of two from "
                                 "start to end): no growth to extrapolate")
    start = _initial_guess(times, pilot_envelope(amps)) if guess is None else guess
    params = _fit_richards(times, amps, start)
    sigma_s, k, nu, t0 = (float(v) for v in params)
    sigma_i, t_i, inside = (float(v) for v in _inflection(times, params))
    if not inside:
        raise ExtrapolationError("the envelope grows without an inflection inside the record "
                                 f"(fitted inflection at t = {t_i:.1f} s): record too short "
                                 "to extrapolate")
    grid = np.linspace(times[0], times[-1], 2000)
    return {"sigma_i": sigma_i, "t_i": t_i, "sigma_s_sqrt3": SQRT3 * sigma_i,
            "sigma_s_refined": sigma_s, "lambda0": k / nu, "growth_law": [sigma_s, k, nu, t0],
            "params": params, "curve": (grid, richards(grid, *params), richards(times, *params))}
