"""Data-compatibility check for lateral records (kinematic consistency), as SIDPAC and
FVSysID offer before estimation.

- Bank angle against the rates: ``phi' = p + tan(theta) (q sin(phi) + r cos(phi))``. With a
  scale factor ``k_p`` and a bias ``b_p`` on the roll-rate gyro, the measured phi should be
  ``phi0 + k_p int p dt - b_p t + int tan(theta)(q sin phi + r cos phi) dt``: a linear least
  squares in (phi0, k_p, b_p).
- Sideslip against the accelerometer: ``beta' = ay/V + p sin(alpha) - r cos(alpha) +
  g cos(theta) sin(phi)/V`` (small beta, body axes). The measured beta should be
  ``c0 + k_beta int(...) dt + c1 t``: least squares in (c0, k_beta, c1); c1 absorbs constant
  biases of ay and r.

Each check reports the RMS misfit before (nominal scale 1, no bias) and after the fit, and the
estimates. Channels absent from the record are taken as zero (q) or constant (theta = alpha).

``kinematics="paper"`` checks instead against the seed paper's linearised Eqs. (1a), (1d),
(1e), the equations the bundled HP 115 records were simulated with: ``phi' = p`` and
``beta' = ay/V + alpha p - r + (g cos(theta) phi + g sin(theta) psi)/V``, phi and psi small
rotations about the body axes. Checked with Euler kinematics those records show scale errors
of about 1 %, which are the difference between the two sets of equations, not sensor errors.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import cumulative_trapezoid

from hp115id.records.timehistory import TimeHistory

G0 = 9.80665


def _get(th: TimeHistory, name: str, default: float | np.ndarray) -> np.ndarray:
    frame = th.frame
    if name in frame:
        return frame[name].to_numpy(dtype=float)
    return np.broadcast_to(np.asarray(default, dtype=float), (len(frame),)).copy()


def _fit(y: np.ndarray, columns: list[np.ndarray]) -> tuple[np.ndarray, float]:
    X = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    return coef, float(np.sqrt(np.mean((y - X @ coef) ** 2)))


def check_lateral(th: TimeHistory, kinematics: str = "euler") -> dict[str, Any]:
    """Kinematic consistency of phi with (p, r) and of beta with (ay, p, r, phi)."""
    if kinematics not in ("euler", "paper"):
        raise ValueError(f"kinematics must be 'euler' or 'paper', got {kinematics!r}")
    paper = kinematics == "paper"
    t = th.frame["time"].to_numpy(dtype=float)
    tau = t - t[0]
    report: dict[str, Any] = {"record": th.provenance.get("source"), "kinematics": kinematics}
    if {"phi", "p"} <= set(th.frame.columns):
        phi = _get(th, "phi", 0.0)
        p = _get(th, "p", 0.0)
        r = _get(th, "r", 0.0)
        q = _get(th, "q", 0.0)
        alpha = _get(th, "alpha", 0.0)
        theta = _get(th, "theta", alpha)
        coupling = np.zeros_like(t) if paper else cumulative_trapezoid(
            np.tan(theta) * (q * np.sin(phi) + r * np.cos(phi)), t, initial=0.0)
        int_p = cumulative_trapezoid(p, t, initial=0.0)
        nominal = phi[0] + int_p + coupling
        y = phi - coupling
        coef, rms_after = _fit(y, [np.ones_like(t), int_p, -tau])
        report["phi"] = {"rms_before_rad": float(np.sqrt(np.mean((phi - nominal) ** 2))),
                         "rms_after_rad": rms_after, "phi0_rad": float(coef[0]),
                         "p_scale": float(coef[1]), "p_bias_rad_s": float(coef[2])}
    if {"beta", "ay", "V"} <= set(th.frame.columns):
        beta = _get(th, "beta", 0.0)
        ay, V = _get(th, "ay", 0.0), _get(th, "V", 1.0)
        p, r, phi = _get(th, "p", 0.0), _get(th, "r", 0.0), _get(th, "phi", 0.0)
        alpha = _get(th, "alpha", 0.0)
        theta = _get(th, "theta", alpha)
        if paper:
            psi = _get(th, "psi", 0.0)
            rate = ay / V + alpha * p - r + G0 * (np.cos(theta) * phi + np.sin(theta) * psi) / V
        else:
            rate = ay / V + p * np.sin(alpha) - r * np.cos(alpha) + G0 * np.cos(theta) * np.sin(
                phi) / V
        integral = cumulative_trapezoid(rate, t, initial=0.0)
        nominal = beta[0] + integral
        coef, rms_after = _fit(beta, [np.ones_like(t), integral, tau])
        report["beta"] = {"rms_before_rad": float(np.sqrt(np.mean((beta - nominal) ** 2))),
                          "rms_after_rad": rms_after, "beta_scale": float(coef[1]),
                          "drift_rad_s": float(coef[2])}
    report["consistent"] = all(
        v["rms_after_rad"] < math.radians(0.5) for k, v in report.items()
        if isinstance(v, dict))
    return report
