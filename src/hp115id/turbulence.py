"""Dryden side-gust turbulence (MIL-HDBK-1797 form) sampled on a uniform time grid.

The lateral gust velocity has the spectrum of white noise through::

    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) L_v s / V) / (1 + L_v s / V)^2

whose output variance is ``sigma_v^2``. The filter is discretised exactly (zero-order hold of
the white-noise sample, matrix exponential), so the variance is right for any time step.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import linalg

from hp115id.errors import ParameterError


def dryden_side_gust(
    n_samples: int,
    dt_s: float,
    V_mps: float,
    sigma_mps: float,
    length_m: float,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Sample a Dryden lateral gust ``v_g(t_k)``, k = 0..n-1 (m/s).

    Parameters
    ----------
    n_samples : int
        Number of samples.
    dt_s : float
        Sample interval (s).
    V_mps : float
        True airspeed (m/s).
    sigma_mps : float
        Gust intensity, the standard deviation of v_g (m/s).
    length_m : float
        Scale length L_v (m).
    rng : numpy.random.Generator
        Source of randomness.
    """
    for name, value in (("dt", dt_s), ("V", V_mps), ("turbulence length", length_m)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be positive, got {value!r}")
    if not (math.isfinite(sigma_mps) and sigma_mps >= 0):
        raise ParameterError(f"turbulence sigma must be >= 0 m/s, got {sigma_mps!r}")
    if sigma_mps == 0:
        return np.zeros(n_samples)
    tau = length_m / V_mps
    # State-space of (1 + sqrt3 tau s) / (1 + tau s)^2 driven by unit-intensity white noise w:
    # x1' = x2, x2' = (-x1 - 2 tau x2 + w) / tau^2, y = x1 + sqrt3 tau x2.
    A = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    G = np.array([0.0, 1.0 / tau**2])
    C = np.array([1.0, math.sqrt(3.0) * tau])
    gain = sigma_mps * math.sqrt(length_m / (math.pi * V_mps))
    # Exact discretisation of the process noise covariance: Q = int_0^dt e^{As} G G^T e^{A^T s} ds
    # (Van Loan), for white noise of two-sided PSD 1 -> output PSD |H|^2, variance sigma^2.
    # Two-sided PSD 1 on the Dryden definition corresponds to intensity pi (one-sided in rad/s).
    intensity = math.pi
    n = 2
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = intensity * np.outer(G, G)
    M[n:, n:] = A.T
    E = linalg.expm(M * dt_s)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    Q = 0.5 * (Q + Q.T)
    chol = np.linalg.cholesky(Q + 1e-300 * np.eye(n))
    # Start in the stationary distribution: solve P = Phi P Phi^T + Q.
    P = linalg.solve_discrete_lyapunov(Phi, Q)
    x = np.linalg.cholesky(P + 1e-300 * np.eye(n)) @ rng.standard_normal(n)
    out = np.empty(n_samples)
    noise = rng.standard_normal((n_samples, n))
    for k in range(n_samples):
        out[k] = C @ x
        x = Phi @ x + chol @ noise[k]
    return gain * out
