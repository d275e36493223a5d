"""The time-vector method (Doetsch, ARC R&M 2945), as the paper used it on the HP 115.

1. **Phasors.** On a free Dutch-roll oscillation every channel is
   ``x(t) = Re(X e^(lambda t)) + e_x e^(s t) + c_x``: one common complex root
   ``lambda = sigma + i omega``, a common real root ``s`` for the slow non-oscillatory mode
   (spiral), and an offset. For given (sigma, omega, s) the model is linear in the per-channel
   coefficients; the three roots are found by nonlinear least squares on all channels at once
   (variable projection). The covariance of the phasors comes from the Jacobian.
2. **Vector polygons.** Each of Eqs. (1a)-(1c) at ``d/dt = lambda`` is one complex equation,
   so it closes for two real unknowns: yawing ``n_v, n_r`` (with ``n_p`` assumed), rolling
   ``l_v, l_p`` (``l_r`` assumed), side force ``y_v`` (``y_p, y_r`` assumed; least squares on the
   two real parts).
3. **Uncertainty** by first-order propagation of the phasor and root covariance and of the
   assumed derivatives' standard deviations.

The kinematic check ``Phi = P / lambda`` (Eq. 1d) is reported. Applied window by window to a
growing record it gives amplitude-dependent (describing-function) derivatives:
``n_eq(A) = n1 + (3/4) n3 A^2 + (5/8) n5 A^4`` (:func:`describing_function_fit`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import least_squares

from hp115id.aircraft import FlightCondition
from hp115id.errors import ParameterError
from hp115id.estimation.result import EstimationResult

FloatArray = NDArray[np.float64]
CHANNELS = ("beta", "p", "r", "phi", "psi")


@dataclass(frozen=True)
class Phasors:
    """Common roots and per-channel phasors of a free oscillation (t measured from ``t0``)."""

    lam: complex
    spiral: float
    phasor: dict[str, complex]
    cov: FloatArray  # covariance of [sigma, omega, Re X_c, Im X_c for each channel]
    names: list[str]
    t0: float
    rms: dict[str, float]


def _basis(t: FloatArray, sigma: float, omega: float, s: float) -> FloatArray:
    e = np.exp(sigma * t)
    return np.column_stack([e * np.cos(omega * t), -e * np.sin(omega * t), np.exp(s * t),
                            np.ones_like(t)])


def fit_phasors(record: pd.DataFrame, channels: tuple[str, ...] = CHANNELS,
                guess: tuple[float, float] | None = None) -> Phasors:
    """Common root and phasors by variable projection on the given channels."""
    present = [c for c in channels if c in record]
    if not {"beta", "p", "r"} <= set(present):
        raise ParameterError("time-vector method needs beta, p and r in the record")
    t_abs = record["time"].to_numpy(dtype=float)
    t = t_abs - t_abs[0]
    Z = np.stack([record[c].to_numpy(dtype=float) for c in present])
    scale = np.std(Z, axis=1) + 1e-12
    if guess is None:
        freqs = np.fft.rfftfreq(len(t), t[1] - t[0])
        spec = np.abs(np.fft.rfft(Z[0] - Z[0].mean()))
        spec[0] = 0
        guess = (0.0, 2 * np.pi * float(freqs[int(np.argmax(spec))]))

    def residual(q: FloatArray) -> FloatArray:
        A = _basis(t, q[0], q[1], q[2])
        coef, *_ = np.linalg.lstsq(A, Z.T, rcond=None)
        return ((Z.T - A @ coef) / scale).T.ravel()

    sol = least_squares(residual, [guess[0], guess[1], -0.1],
                        bounds=([-5, 0.1, -5], [5, 50, -1e-4]), x_scale="jac")
    sigma, omega, s = sol.x
    A = _basis(t, sigma, omega, s)
    coef, *_ = np.linalg.lstsq(A, Z.T, rcond=None)
    resid = Z.T - A @ coef
    # Full Jacobian of the model in (sigma, omega, s, all linear coefficients), weighted.
    n_ch, N = len(present), len(t)
    noise = np.sqrt(np.mean(resid**2, axis=0))
    params = [sigma, omega, s, *coef.T.ravel().tolist()]

    def model(q: FloatArray) -> FloatArray:
        B = _basis(t, q[0], q[1], q[2])
        c = np.asarray(q[3:]).reshape(n_ch, 4)
        return ((B @ c.T) / noise).T.ravel()

    q0 = np.array(params)
    h = 1e-7 * np.maximum(np.abs(q0), 1e-3)
    f0 = model(q0)
    J = np.column_stack([(model(q0 + h[i] * np.eye(len(q0))[i]) - f0) / h[i]
                         for i in range(len(q0))])
    cov_full = np.linalg.pinv(J.T @ J)
    keep = [0, 1] + [3 + 4 * c + k for c in range(n_ch) for k in (0, 1)]
    cov = cov_full[np.ix_(keep, keep)]
    phasor = {c: complex(coef[0, i], coef[1, i]) for i, c in enumerate(present)}
    rms = {c: float(np.sqrt(np.mean(resid[:, i] ** 2))) for i, c in enumerate(present)}
    _ = N
    return Phasors(complex(sigma, omega), float(s), phasor, cov, present, float(t_abs[0]), rms)


def close_polygons(ph: Phasors, fc: FlightCondition,
                   assumed: Mapping[str, float] | None = None) -> dict[str, float]:
    """Solve Eqs. (1a)-(1c) at ``d/dt = lambda`` for n_v, n_r, l_v, l_p, y_v.

    ``assumed`` overrides the model's n_p, l_r, y_p, y_r (the weak derivatives)."""
    a = {"np": fc.np, "lr": fc.lr, "yp": fc.yp, "yr": fc.yr, **dict(assumed or {})}
    lam, X = ph.lam, ph.phasor
    B, P, R = X["beta"], X["p"], X["r"]
    Phi = X.get("phi", P / lam)
    Psi = X.get("psi", R / lam)
    q = fc.rho * fc.S * fc.V**2
    k = fc.s / fc.V

    def two_real(c1: complex, c2: complex, rhs: complex) -> tuple[float, float]:
        M = np.array([[c1.real, c2.real], [c1.imag, c2.imag]])
        sol = np.linalg.solve(M, [rhs.real, rhs.imag])
        return float(sol[0]), float(sol[1])

    n_v, n_r = two_real(q * fc.s * B, q * fc.s * k * R,
                        fc.Iz * lam * R - fc.Ixz * lam * P - q * fc.s * a["np"] * k * P)
    l_v, l_p = two_real(q * fc.s * B, q * fc.s * k * P,
                        fc.Ix * lam * P - fc.Ixz * lam * R - q * fc.s * a["lr"] * k * R)
    lhs = fc.V * (lam * B - fc.alpha_rad * P + R) - fc.g1 * Phi + fc.g2 * Psi
    rhs = lhs * fc.m / q - (a["yp"] * k * P + a["yr"] * k * R)
    y_v = float((np.conj(B) * rhs).real / abs(B) ** 2)
    return {"n1": n_v, "nr": n_r, "l1": l_v, "lp": l_p, "y1": y_v}


def _phasor_vector(ph: Phasors) -> FloatArray:
    vals = [ph.lam.real, ph.lam.imag]
    for c in ph.names:
        vals += [ph.phasor[c].real, ph.phasor[c].imag]
    return np.array(vals)


def _from_vector(ph: Phasors, v: FloatArray) -> Phasors:
    phasor = {c: complex(v[2 + 2 * i], v[3 + 2 * i]) for i, c in enumerate(ph.names)}
    return Phasors(complex(v[0], v[1]), ph.spiral, phasor, ph.cov, ph.names, ph.t0, ph.rms)


def free_oscillation_root(record: pd.DataFrame, t_start: float = 0.0) -> dict[str, float]:
    """The Dutch-roll root of a free oscillation (the record from ``t_start``) from the phasor
    fit of step 1: its real part (1/s) and frequency (Hz) with their standard deviations
    (from the fit's covariance)."""
    piece = record[record["time"] >= t_start].reset_index(drop=True)
    ph = fit_phasors(piece)
    sigma_sd, omega_sd = np.sqrt(np.diag(ph.cov)[:2])
    return {"real_part": float(ph.lam.real), "real_part_sd": float(sigma_sd),
            "frequency_hz": float(ph.lam.imag / (2 * np.pi)),
            "frequency_hz_sd": float(omega_sd / (2 * np.pi))}


#: The derivatives the vector polygons cannot close for, and so assume.
WEAK_DERIVATIVES = ("np", "lr", "yp", "yr")


def assumed_from(result: EstimationResult, where: str) -> tuple[dict[str, float],
                                                                dict[str, float]]:
    """The weak derivatives and their corrected standard errors from another method's
    estimate (``where`` names it in the error when one is missing)."""
    missing = [k for k in WEAK_DERIVATIVES if k not in result.estimates]
    if missing:
        raise ParameterError(f"{where}: the {result.method} estimate has no {missing} for the "
                             "time-vector method to assume")
    return ({k: float(result.estimates[k]["value"]) for k in WEAK_DERIVATIVES},
            {k: float(result.estimates[k]["se_corrected"]) for k in WEAK_DERIVATIVES})


def time_vector(record: pd.DataFrame, fc: FlightCondition,
                assumed: Mapping[str, float] | None = None,
                assumed_sd: Mapping[str, float] | None = None) -> EstimationResult:
    """The whole method on one free oscillation: derivatives with propagated uncertainty
    (the phasors' covariance and each assumed derivative's sd, taken as independent)."""
    ph = fit_phasors(record)
    values = close_polygons(ph, fc, assumed)
    names = list(values)
    v0 = _phasor_vector(ph)
    J = np.empty((len(names), len(v0)))
    for i in range(len(v0)):
        h = 1e-7 * max(abs(v0[i]), 1e-6)
        dv = v0.copy()
        dv[i] += h
        pert = close_polygons(_from_vector(ph, dv), fc, assumed)
        J[:, i] = [(pert[n] - values[n]) / h for n in names]
    cov = J @ ph.cov @ J.T
    base_assumed = {"np": fc.np, "lr": fc.lr, "yp": fc.yp, "yr": fc.yr, **dict(assumed or {})}
    for key, sd in dict(assumed_sd or {}).items():
        shifted = dict(base_assumed)
        h = 1e-6 * max(abs(shifted[key]), 1e-3)
        shifted[key] += h
        pert = close_polygons(ph, fc, shifted)
        col = np.array([(pert[n] - values[n]) / h for n in names])
        cov += np.outer(col, col) * sd**2
    se = np.sqrt(np.diag(cov))
    lam = ph.lam
    kinematic = abs(ph.phasor.get("phi", ph.phasor["p"] / lam) - ph.phasor["p"] / lam) / abs(
        ph.phasor["p"] / lam)
    params = {n: {"value": values[n], "se": float(se[i]), "se_corrected": float(se[i])}
              for i, n in enumerate(names)}
    fit = {c: {"rms": r, "r2": float("nan")} for c, r in ph.rms.items()}
    extra: dict[str, Any] = {"lambda": [lam.real, lam.imag], "spiral_root": ph.spiral,
                             "phi_kinematic_error": float(kinematic),
                             "assumed": base_assumed,
                             "assumed_sd": {k: float(v) for k, v in
                                            dict(assumed_sd or {}).items()},
                             "beta_amplitude_rad": abs(ph.phasor["beta"])}
    return EstimationResult("timevector", params, fit,
                            pd.DataFrame(cov, index=names, columns=names), extra=extra)


def describing_function_fit(amplitudes: FloatArray, n_eq: FloatArray, sd: FloatArray,
                            degree: int = 3) -> dict[str, float]:
    """Fit ``n_eq(A) = n1 + (3/4) n3 A^2 [+ (5/8) n5 A^4]`` to window-by-window estimates
    (A: first-harmonic sideslip amplitude, rad); weighted least squares."""
    A = np.asarray(amplitudes, dtype=float)
    cols = [np.ones_like(A), 0.75 * A**2] + ([0.625 * A**4] if degree >= 5 else [])
    X = np.column_stack(cols)
    w = 1.0 / np.asarray(sd, dtype=float) ** 2
    M = X.T @ (X * w[:, None])
    coef = np.linalg.solve(M, X.T @ (w * n_eq))
    cov = np.linalg.inv(M)
    names = ["n1", "n3", "n5"][: X.shape[1]]
    out = {n: float(c) for n, c in zip(names, coef, strict=True)}
    out.update({f"{n}_se": float(np.sqrt(cov[i, i])) for i, n in enumerate(names)})
    return out
