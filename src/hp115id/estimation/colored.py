"""Standard errors corrected for coloured residuals (Morelli and Klein; SIDPAC ``r_colores``).

Least squares assumes white residuals; flight-test residuals are coloured (model error,
turbulence), and then ``s^2 (X^T X)^-1`` is optimistic. With the residual autocorrelation
``R(k) = (1/N) sum_i v_i v_(i+k)`` over all lags, the covariance of the estimates is the sandwich

    Cov = (X^T X)^-1 X^T R X (X^T X)^-1,    R_ij = R(|i - j|).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.fft import irfft, next_fast_len, rfft
from scipy.linalg import toeplitz

FloatArray = NDArray[np.float64]


def residual_autocorrelation(residuals: FloatArray) -> FloatArray:
    """Biased autocorrelation estimate ``R(k) = (1/N) sum v_i v_(i+k)``, k = 0..N-1, of a
    series (N,) or of every row of an array (..., N) at once (by FFT, zero-padded to a fast
    length of at least ``2 N - 1``)."""
    v = np.asarray(residuals, dtype=float)
    n = v.shape[-1]
    size = next_fast_len(2 * n - 1, real=True)
    spectrum = rfft(v, size, axis=-1)
    return np.asarray(irfft(spectrum * np.conj(spectrum), size, axis=-1)[..., :n] / n)


def colored_covariance(X: FloatArray, residuals: FloatArray) -> FloatArray:
    """Parameter covariance corrected for coloured residuals."""
    X = np.asarray(X, dtype=float)
    R = toeplitz(residual_autocorrelation(residuals))
    inv = np.linalg.inv(X.T @ X)
    return np.asarray(inv @ (X.T @ R @ X) @ inv)
