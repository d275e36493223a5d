"""Put channels sampled at their own (non-uniform) times onto one uniform grid.

Monotone piecewise-cubic interpolation (PCHIP) does not overshoot between digitized points.
The interpolation error is estimated per channel by leaving every other point out and
interpolating it from its neighbours: an estimate of the right size (within a factor of about
three in the tests), not a bound.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from hp115id.errors import InputFileError, ParameterError

#: the longest record a resampling makes
MAX_SAMPLES = 20_000_000

FloatArray = NDArray[np.float64]


def common_grid(spans: dict[str, tuple[float, float]], dt_s: float, path: str) -> FloatArray:
    """Uniform times over the overlap of every channel's time span."""
    start = max(lo for lo, _ in spans.values())
    end = min(hi for _, hi in spans.values())
    if end <= start:
        names = sorted(spans)
        a = max(names, key=lambda n: spans[n][0])
        b = min(names, key=lambda n: spans[n][1])
        raise InputFileError(f"{path}: channels {a!r} ({spans[a][0]:g}-{spans[a][1]:g} s) and "
                             f"{b!r} ({spans[b][0]:g}-{spans[b][1]:g} s) do not overlap in time")
    if not (dt_s > 0):
        raise InputFileError(f"{path}: time step must be positive, got {dt_s}")
    n = int(np.floor((end - start) / dt_s + 1e-9)) + 1
    if n > MAX_SAMPLES:
        raise ParameterError(f"{path}: --dt {dt_s:g} s over {end - start:g} s is {n:.3g} "
                             f"samples per channel, more than {MAX_SAMPLES:g} (about "
                             f"{n * 8 * (len(spans) + 1) * 3 / 1e9:.3g} GB of memory would be "
                             "needed)")
    return start + dt_s * np.arange(n, dtype=float)


def interpolate(t: FloatArray, x: FloatArray, grid: FloatArray) -> FloatArray:
    """PCHIP through (t, x) evaluated on ``grid`` (inside the span of t)."""
    if len(t) < 2:
        raise InputFileError("a channel needs at least two points to interpolate")
    return np.asarray(PchipInterpolator(t, x)(grid))


def leave_out_error(t: FloatArray, x: FloatArray) -> float:
    """RMS error of interpolating the odd points from the even ones (NaN if too few)."""
    if len(t) < 5:
        return float("nan")
    even, odd = slice(0, None, 2), slice(1, -1, 2)
    guess = PchipInterpolator(t[even], x[even])(t[odd])
    return float(np.sqrt(np.mean((guess - x[odd]) ** 2)))
