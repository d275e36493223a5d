"""What the frequency-domain estimators share: the band, the finite Fourier transform of a
record by the chirp-z transform, and the covariance of estimates from transformed residuals.

Transform: ``X(f) = integral_0^T x(t) exp(-j 2 pi f t) dt`` by the trapezoid rule on the
record's samples with its Euler-Maclaurin end correction (``t`` measured from the first
sample, ``T`` the last sample's time), at the frequencies of a :class:`FrequencyBand`,
computed with :func:`scipy.signal.czt`. The transform of a derivative is then (to O(dt^4)
for a smooth signal; the plain trapezoid rule is O(dt^2), 2 % at 1.5 Hz with 0.05-s samples)

    F[x'](f) = j w X(f) + x(T) exp(-j w T) - x(0),    w = 2 pi f,

so the estimators carry the end terms instead of assuming the record starts and ends at rest.

Covariance: on a band sampled finer than the record's resolution ``1/T`` (SIDPAC's 0.02 Hz on
a 20-s record) neighbouring frequencies are correlated, and the conventional least-squares
covariance, which treats them as independent, is optimistic. :func:`frequency_covariance`
returns both: the conventional one and the sandwich for residuals that are white in time
(their transforms' covariance ``Omega = W W^T``, ``W`` the transform's real and imaginary
rows), which equals the conventional one on the grid ``k/T``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.signal import czt

from hp115id.errors import ParameterError

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class FrequencyBand:
    """Frequencies ``low_hz, low_hz + step_hz, ..., <= high_hz`` (SIDPAC's example 7.1:
    0.1-1.5 Hz in 0.02-Hz steps)."""

    low_hz: float = 0.1
    high_hz: float = 1.5
    step_hz: float = 0.02

    def __post_init__(self) -> None:
        if not (0 < self.low_hz < self.high_hz and self.step_hz > 0):
            raise ParameterError(f"band_hz: need 0 < low < high and step_hz > 0, got "
                                 f"{self.low_hz:g}:{self.high_hz:g} step {self.step_hz:g}")

    @property
    def frequencies_hz(self) -> FloatArray:
        count = int(np.floor((self.high_hz - self.low_hz) / self.step_hz + 1e-9)) + 1
        return np.asarray(self.low_hz + self.step_hz * np.arange(count), dtype=float)

    def check(self, dt_s: float, duration_s: float, parameters: int) -> None:
        """Below Nyquist, and more real equations than parameters."""
        if self.high_hz >= 0.5 / dt_s:
            raise ParameterError(f"band_hz: {self.high_hz:g} Hz is not below the record's "
                                 f"Nyquist frequency {0.5 / dt_s:g} Hz")
        if duration_s <= 0:
            raise ParameterError("the record has fewer than two samples")
        if 2 * len(self.frequencies_hz) <= parameters:
            raise ParameterError(f"band_hz: {len(self.frequencies_hz)} frequencies are too "
                                 f"few for {parameters} parameters; widen the band or use a "
                                 "smaller step_hz")


def uniform_step(t: FloatArray, where: str) -> float:
    """The sample interval of a uniformly sampled record, else a clear error."""
    dt = np.diff(np.asarray(t, dtype=float))
    if len(dt) < 2 or np.ptp(dt) > 1e-6 * float(dt[0]) or dt[0] <= 0:
        raise ParameterError(f"{where}: the frequency-domain methods need uniformly sampled "
                             "records (resample first)")
    return float(dt[0])


def fourier_transform(x: FloatArray, dt_s: float, frequencies_hz: FloatArray) -> ComplexArray:
    """Finite Fourier transform of the rows of ``x`` (..., N) with time from the first
    sample, shape (..., M): the trapezoid rule with its Euler-Maclaurin end correction
    (:func:`end_correction`). Equally spaced frequencies by the chirp-z transform, others by
    the direct sum."""
    x = np.asarray(x, dtype=float)
    f = np.asarray(frequencies_hz, dtype=float)
    step = f[1] - f[0] if len(f) > 1 else 1.0
    if len(f) > 2 and np.ptp(np.diff(f)) > 1e-9 * abs(step):  # not a chirp-z grid
        phase = np.exp(-2j * np.pi * np.outer(dt_s * np.arange(x.shape[-1]), f))
        X = x @ phase
    else:
        a = np.exp(2j * np.pi * f[0] * dt_s)
        X = np.asarray(czt(x, m=len(f), w=np.exp(-2j * np.pi * step * dt_s), a=a, axis=-1))
    T = dt_s * (x.shape[-1] - 1)
    ends = 0.5 * (x[..., :1] + x[..., -1:] * np.exp(-2j * np.pi * f * T))
    return np.asarray(dt_s * (X - ends) + end_correction(x, dt_s, f))


def end_correction(x: FloatArray, dt_s: float, frequencies_hz: FloatArray) -> ComplexArray:
    """The Euler-Maclaurin term that makes the trapezoid rule fourth-order for a smooth
    signal: ``-(dt^2 / 12) [g'(T) - g'(0)]``, ``g = x exp(-j w t)``, with the end slopes of
    ``x`` by second-order one-sided differences (the trapezoid rule's own error sits only at
    the ends of the record; inside it is spectrally accurate)."""
    f = np.asarray(frequencies_hz, dtype=float)
    jw = 2j * np.pi * f
    T = dt_s * (x.shape[-1] - 1)
    slope0 = (-3 * x[..., :1] + 4 * x[..., 1:2] - x[..., 2:3]) / (2 * dt_s)
    slopeT = (3 * x[..., -1:] - 4 * x[..., -2:-1] + x[..., -3:-2]) / (2 * dt_s)
    g0 = slope0 - jw * x[..., :1]
    gT = (slopeT - jw * x[..., -1:]) * np.exp(-jw * T)
    return np.asarray(-(dt_s**2 / 12) * (gT - g0))


def held_transform(u: FloatArray, dt_s: float, frequencies_hz: FloatArray) -> ComplexArray:
    """Exact finite Fourier transform of the rows of ``u`` (..., N) held constant from each
    sample to the next (zero-order hold: steps at the samples, as the simulator flies a
    doublet), over the record ``[0, T]``."""
    u = np.asarray(u, dtype=float)
    f = np.asarray(frequencies_hz, dtype=float)
    jw = 2j * np.pi * f
    held = fourier_transform(u[..., :-1], dt_s, f) + 0.5 * dt_s * (
        u[..., :1] + u[..., -2:-1] * np.exp(-jw * dt_s * (u.shape[-1] - 2)))
    return np.asarray(held * (1 - np.exp(-jw * dt_s)) / (jw * dt_s))


def transform_rows(count: int, dt_s: float, frequencies_hz: FloatArray) -> FloatArray:
    """The real matrix ``W`` (2M, N) with ``[Re X; Im X] = W x`` (trapezoid weights)."""
    t = dt_s * np.arange(count)
    phase = 2 * np.pi * np.outer(frequencies_hz, t)
    weights = np.full(count, dt_s)
    weights[[0, -1]] *= 0.5
    return np.vstack([np.cos(phase) * weights, -np.sin(phase) * weights])


def end_terms(x: FloatArray, dt_s: float, frequencies_hz: FloatArray) -> ComplexArray:
    """``x(T) exp(-j w T) - x(0)`` of the rows of ``x`` (..., N): the transform of a
    derivative minus ``j w X``."""
    T = dt_s * (x.shape[-1] - 1)
    phase = np.exp(-2j * np.pi * np.asarray(frequencies_hz) * T)
    return np.asarray(x[..., -1:] * phase - x[..., :1])


def zero_end_points(frame: pd.DataFrame, columns: Sequence[str]) -> pd.DataFrame:
    """SIDPAC's ``zep``: from each of ``columns`` the straight line through its first and last
    samples subtracted, so that every signal starts and ends at zero (the finite transform
    then has no end-point leakage). A copy; other columns as they were."""
    out = frame.copy()
    t = frame["time"].to_numpy(dtype=float)
    for name in columns:
        out[name] = end_point_line_removed(frame[name].to_numpy(dtype=float), t)
    return out


def end_point_line_removed(x: FloatArray, t: FloatArray) -> FloatArray:
    """SIDPAC's ``zep`` on the rows of ``x`` (..., N) sampled at ``t`` (N,): the straight line
    through each row's first and last samples subtracted."""
    frac = (t - t[0]) / (t[-1] - t[0])
    return np.asarray(x - (x[..., :1] + (x[..., -1:] - x[..., :1]) * frac))


def stack(z: ComplexArray) -> FloatArray:
    """Complex (..., M) as real (..., 2M): real parts, then imaginary parts."""
    return np.concatenate([z.real, z.imag], axis=-1)


@dataclass(frozen=True)
class FrequencyCovariance:
    """Parameter covariance of a frequency-domain fit.

    Attributes
    ----------
    conventional : ndarray
        Frequencies treated as independent (SIDPAC's and Morelli's formula).
    sandwich : ndarray
        For residuals white in time, with the correlation of neighbouring frequencies.
    residual_cov : ndarray
        Time-domain residual covariance between the equations (E, E) that both use.
    """

    conventional: FloatArray
    sandwich: FloatArray
    residual_cov: FloatArray


def residual_covariance(residuals: FloatArray, omega: FloatArray, parameters: int
                        ) -> FloatArray:
    """Time-domain covariance (E, E) of white residuals from their stacked transforms
    ``residuals`` (E, 2M): ``E[r_e^T r_f] = S_ef trace(Omega)``, with a degrees-of-freedom
    correction for the ``parameters`` estimated."""
    E, rows = residuals.shape
    dof = max(E * rows - parameters, 1) / (E * rows)
    return np.asarray(residuals @ residuals.T / (np.trace(omega) * dof))


def frequency_covariance(J: FloatArray, residual_cov: FloatArray, omega: FloatArray
                         ) -> FrequencyCovariance:
    """Covariance of ``theta`` fitted by ``min sum r^T (S^-1 kron I) r`` with stacked
    sensitivities ``J`` (E, 2M, p), ``S = residual_cov`` (E, E), ``Omega`` (2M, 2M)."""
    S_inv = np.linalg.inv(residual_cov)
    flat = J.reshape(-1, J.shape[-1])                                     # (E 2M, p)
    M = flat.T @ np.tensordot(S_inv, J, axes=(1, 0)).reshape(flat.shape)  # J' (S^-1 kron I) J
    M_inv = np.linalg.inv(M)
    scale = np.trace(omega) / omega.shape[0]
    weighted = np.tensordot(S_inv, np.matmul(omega, J), axes=(1, 0))   # (S^-1 kron Omega) J
    middle = flat.T @ weighted.reshape(flat.shape)
    sandwich = M_inv @ middle @ M_inv
    return FrequencyCovariance(M_inv * scale, 0.5 * (sandwich + sandwich.T), residual_cov)
