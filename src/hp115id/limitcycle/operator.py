"""Odd-polynomial linear-in-derivatives operators, the object the averaging method works on.

``D^N x + sum_{k=1..N} D^(N-k) P_k(x) = 0`` with ``P_k(x) = sum_n c[k-1, n] x^(2n+1)``.
Eq. (2) of the paper is the case N = 4 with rows (a, b, c, d); a second-order oscillator
``x'' + A(x) x' + B(x)`` with odd A, B written in this form is N = 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import NDArray

from hp115id.errors import ParameterError

FloatArray = NDArray[np.float64]


def harmonic_gain(n: int) -> float:
    """X(n) = (2n+1)! / (2^(2n) n! (n+1)!): first-harmonic gain of cos^(2n+1) (Eq. 8).

    ``cos^(2n+1)(phi)`` has first Fourier coefficient ``X(n)``: 1, 3/4, 5/8, 35/64, ...
    """
    return factorial(2 * n + 1) / (2 ** (2 * n) * factorial(n) * factorial(n + 1))


@dataclass(frozen=True)
class OddOperator:
    """Coefficients of an odd-polynomial operator of even order N.

    Attributes
    ----------
    coefficients : ndarray, shape (N, K)
        ``coefficients[k-1, n]`` multiplies ``D^(N-k) x^(2n+1)``. For Eq. (2), rows are
        a, b, c, d and column n the power 2n+1 (the transpose of ``LateralDynamics.quartic()``).
    """

    coefficients: FloatArray

    def __post_init__(self) -> None:
        c = np.atleast_2d(np.asarray(self.coefficients, dtype=float))
        if c.shape[0] < 2 or c.shape[0] % 2:
            raise ParameterError(f"operator order must be even and >= 2, got {c.shape[0]}")
        if not np.all(np.isfinite(c)):
            raise ParameterError("operator coefficients must be finite")
        object.__setattr__(self, "coefficients", c)

    @classmethod
    def from_quartic(cls, quartic_rows: FloatArray) -> OddOperator:
        """From rows ``[a, b, c, d]`` per odd power (``LateralDynamics.quartic()``)."""
        return cls(np.asarray(quartic_rows, dtype=float).T)

    @property
    def order(self) -> int:
        """N, the order of the operator."""
        return int(self.coefficients.shape[0])

    @property
    def n_powers(self) -> int:
        """K, the number of odd powers (1, 3, ..., 2K-1)."""
        return int(self.coefficients.shape[1])

    def gains(self) -> FloatArray:
        """X(n) for each power column."""
        return np.array([harmonic_gain(n) for n in range(self.n_powers)])

    def equivalent(self, sigma: float | FloatArray) -> FloatArray:
        """Describing-function coefficients ``C_k(sigma) = sum_n c[k, n] X(n) sigma^(2n)``.

        Returns shape (N,) for scalar sigma, (N, len(sigma)) for an array.
        """
        s2 = np.asarray(sigma, dtype=float) ** 2
        powers = np.multiply.outer(np.arange(self.n_powers), np.ones_like(s2))
        weights = self.gains().reshape((-1,) + (1,) * s2.ndim) * s2 ** powers
        return np.tensordot(self.coefficients, weights, axes=(1, 0))

    def equivalent_polynomials(self) -> list[Polynomial]:
        """``C_k`` as polynomials in ``u = sigma^2``."""
        return [Polynomial(row * self.gains()) for row in self.coefficients]

    def characteristic(self, sigma: float) -> FloatArray:
        """Monic polynomial ``s^N + C_1 s^(N-1) + ... + C_N`` at amplitude sigma (descending)."""
        return np.concatenate([[1.0], self.equivalent(sigma)])


def hurwitz_determinant(coeffs: list[Polynomial], size: int) -> Polynomial:
    """Leading Hurwitz minor of order ``size`` for ``s^N + c_1 s^(N-1) + ... + c_N``,
    with polynomial entries (in u = sigma^2).

    For N = 4 and size 3 this is ``R = A B C - A^2 D - C^2`` (the full discriminant of Eq. 10,
    with the ``- C^2`` the transcription lost).
    """
    N = len(coeffs)
    one = Polynomial([1.0])
    zero = Polynomial([0.0])

    def a(k: int) -> Polynomial:
        if k == 0:
            return one
        return coeffs[k - 1] if 1 <= k <= N else zero

    matrix = [[a(2 * (j + 1) - (i + 1)) for j in range(size)] for i in range(size)]
    return _polynomial_det(matrix)


def _polynomial_det(matrix: list[list[Polynomial]]) -> Polynomial:
    """Determinant of a small matrix of polynomials by Laplace expansion (exact)."""
    n = len(matrix)
    if n == 1:
        return matrix[0][0]
    total = Polynomial([0.0])
    for j in range(n):
        entry = matrix[0][j]
        if not np.any(entry.coef):
            continue
        minor = [row[:j] + row[j + 1:] for row in matrix[1:]]
        term = entry * _polynomial_det(minor)
        total = total + term if j % 2 == 0 else total - term
    return total
