"""Extrapolating a growing oscillation to its final amplitude (the paper's sqrt(3) rule).

From a record ``x(t)`` that grows into a limit cycle:

1. the envelope: |x| at each extremum (one per half cycle, refined by a parabola through the
   three samples around it), after a zero-phase low-pass filter when the record is noisy;
2. a smooth envelope sigma(t): a cubic smoothing spline (``scipy.interpolate.
   make_smoothing_spline``, smoothing chosen by generalised cross-validation), because peak
   picking is noisiest exactly at the inflection;
3. the paper's estimate: the inflection ``(t_i, sigma_i)`` where d sigma/dt is largest, and
   ``sigma_s = sqrt(3) sigma_i`` (exact when lambda is linear in sigma^2, Eq. 14);
4. a refined estimate: the growth law ``lambda(sigma) = d ln(sigma)/dt`` fitted by least
   squares as a polynomial in sigma^2 (degree 1 or 2, by BIC), and its root.

Standard deviations of both come from a residual bootstrap of the envelope samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.interpolate import make_smoothing_spline
from scipy.signal import butter, filtfilt

from hp115id.errors import ParameterError

FloatArray = NDArray[np.float64]
SQRT3 = math.sqrt(3.0)


class ExtrapolationError(ParameterError):
    """The record cannot be extrapolated (does not grow, no inflection, too short)."""


@dataclass(frozen=True)
class EnvelopeSamples:
    """Envelope points: times (s) and amplitudes of the extrema."""

    time_s: FloatArray
    amplitude: FloatArray


def extrema_envelope(t: FloatArray, x: FloatArray, lowpass_hz: float | None = None
                     ) -> EnvelopeSamples:
    """|x| at the extrema of x (parabolic refinement), after removing the median.

    Parameters
    ----------
    t, x : ndarray
        Uniformly sampled record.
    lowpass_hz : float, optional
        Cut-off of a zero-phase 4th-order Butterworth filter applied first (use about three
        times the oscillation frequency on noisy records).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float) - float(np.median(x))
    if lowpass_hz is not None:
        dt = float(t[1] - t[0])
        nyquist = 0.5 / dt
        if lowpass_hz < nyquist:
            b, a = butter(4, lowpass_hz / nyquist)
            x = filtfilt(b, a, x)
    i = np.arange(1, len(x) - 1)
    is_max = (x[i] > x[i - 1]) & (x[i] >= x[i + 1]) & (x[i] > 0)
    is_min = (x[i] < x[i - 1]) & (x[i] <= x[i + 1]) & (x[i] < 0)
    idx = i[is_max | is_min]
    times, amps = [], []
    dt = float(t[1] - t[0])
    for k in idx:
        y0, y1, y2 = x[k - 1], x[k], x[k + 1]
        denom = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
        times.append(t[k] + shift * dt)
        amps.append(abs(y1 - 0.25 * (y0 - y2) * shift))
    return EnvelopeSamples(np.asarray(times), np.asarray(amps))


@dataclass(frozen=True)
class Extrapolation:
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
        ``lambda(sigma) = sum c_k sigma^(2k)``.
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

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the CLI contract keys first)."""
        return {
            "sigma_i": self.sigma_i, "t_i": self.t_i, "sigma_s_sqrt3": self.sigma_s_sqrt3,
            "sigma_s_refined": self.sigma_s_refined, "sigma_i_sd": self.sigma_i_sd,
            "t_i_sd": self.t_i_sd, "sigma_s_sqrt3_sd": self.sigma_s_sqrt3_sd,
            "sigma_s_refined_sd": self.sigma_s_refined_sd, "lambda0": self.lambda0,
            "growth_law": self.growth_law, "envelope_points": len(self.samples.time_s),
        }

    def to_frame(self) -> pd.DataFrame:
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
                label="smoothing spline")
        ax.plot([self.t_i], [self.sigma_i * scale], "ko", label="inflection")
        ax.axhline(self.sigma_s_sqrt3 * scale, color="C2", ls="--", label="sqrt(3) x inflection")
        ax.axhline(self.sigma_s_refined * scale, color="C3", ls=":", label="refined growth law")
        if truth is not None:
            ax.axhline(truth * scale, color="k", lw=0.8, label="true terminal amplitude")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"amplitude [{unit}]" if unit else "amplitude")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax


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
    draws: list[tuple[float, float, float, float]] = []
    for _ in range(bootstrap):
        amps = fitted + rng.choice(resid, size=len(resid), replace=True)
        try:
            b = _estimate(samples.time_s, amps)
        except ExtrapolationError:
            continue
        draws.append((b["sigma_i"], b["t_i"], b["sigma_s_sqrt3"], b["sigma_s_refined"]))
    sd = np.std(np.asarray(draws), axis=0, ddof=1) if len(draws) > 2 else np.full(4, np.nan)
    return Extrapolation(
        sigma_i=point["sigma_i"], t_i=point["t_i"], sigma_s_sqrt3=point["sigma_s_sqrt3"],
        sigma_s_refined=point["sigma_s_refined"], sigma_i_sd=float(sd[0]), t_i_sd=float(sd[1]),
        sigma_s_sqrt3_sd=float(sd[2]), sigma_s_refined_sd=float(sd[3]),
        lambda0=point["lambda0"], growth_law=point["growth_law"], samples=samples,
        smooth_time_s=smooth_t, smooth_amplitude=smooth_a,
    )


def _estimate(times: FloatArray, amps: FloatArray) -> dict[str, Any]:
    spline = make_smoothing_spline(times, amps)
    grid = np.linspace(times[0], times[-1], 4000)
    smooth = spline(grid)
    head = max(1, len(grid) // 50)
    if np.median(amps[-3:]) < 2.0 * np.median(amps[:3]):
        raise ExtrapolationError("the envelope does not grow (less than a factor of two from "
                                 "start to end): no growth to extrapolate")
    slope = spline.derivative()(grid)
    k = int(np.argmax(slope))
    if k >= len(grid) - head or k <= head:
        raise ExtrapolationError("the envelope grows without an inflection inside the record "
                                 "(steepest growth at its edge): record too short to "
                                 "extrapolate")
    sigma_i, t_i = float(smooth[k]), float(grid[k])
    law, root = _growth_law(times, spline)
    return {"sigma_i": sigma_i, "t_i": t_i, "sigma_s_sqrt3": SQRT3 * sigma_i,
            "sigma_s_refined": root, "lambda0": float(law[0]), "growth_law": law,
            "curve": (grid, smooth, spline(times))}


def _growth_law(times: FloatArray, spline: Any) -> tuple[list[float], float]:
    """Fit lambda = sum c_k sigma^(2k), k <= 1 or 2 (BIC), to d ln sigma / dt; its root."""
    inner = times[2:-2]
    sigma = spline(inner)
    keep = sigma > 0
    sigma, inner = sigma[keep], inner[keep]
    lam = spline.derivative()(inner) / sigma
    u = sigma**2
    best: tuple[float, np.ndarray] | None = None
    for degree in (1, 2):
        if len(u) <= degree + 2:
            continue
        V = np.vander(u, degree + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(V, lam, rcond=None)
        rss = float(np.sum((V @ coef - lam) ** 2))
        bic = len(u) * math.log(max(rss, 1e-300) / len(u)) + (degree + 1) * math.log(len(u))
        if best is None or bic < best[0]:
            best = (bic, coef)
    if best is None:
        raise ExtrapolationError("too few envelope points to fit the growth law")
    coef = best[1]
    roots = np.asarray(np.polynomial.Polynomial(coef).roots(), dtype=complex)
    positive = sorted(float(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    if not positive or coef[0] <= 0:
        raise ExtrapolationError("the fitted growth law has no positive root: the record "
                                 "does not approach a limit cycle")
    return [float(c) for c in coef], math.sqrt(positive[0])
