"""Standard errors corrected for coloured residuals (Morelli and Klein; SIDPAC ``r_colores``).

Least squares assumes white residuals; flight-test residuals are coloured (model error,
turbulence), and then ``s^2 (X^T X)^-1`` is optimistic. With the residual autocorrelation
``R(k) = (1/N) sum_i v_i v_(i+k)`` over all lags, the covariance of the estimates is the sandwich

    Cov = (X^T X)^-1 X^T R X (X^T X)^-1,    R_ij = R(|i - j|).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import toeplitz

FloatArray = NDArray[np.float64]


def residual_autocorrelation(residuals: FloatArray) -> FloatArray:
    """Biased autocorrelation estimate ``R(k) = (1/N) sum v_i v_(i+k)``, k = 0..N-1 (by FFT)."""
    v = np.asarray(residuals, dtype=float)
    n = len(v)
    size = 1 << (2 * n - 1).bit_length()
    spectrum = np.fft.rfft(v, size)
    return np.fft.irfft(spectrum * np.conj(spectrum), size)[:n] / n


def colored_covariance(X: FloatArray, residuals: FloatArray) -> FloatArray:
    """Parameter covariance corrected for coloured residuals."""
    X = np.asarray(X, dtype=float)
    R = toeplitz(residual_autocorrelation(residuals))
    inv = np.linalg.inv(X.T @ X)
    return np.asarray(inv @ (X.T @ R @ X) @ inv)
