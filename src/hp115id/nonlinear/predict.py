"""Closing the loop: fitted sideslip polynomials replace the model's, and the limit-cycle
predictor runs at each fitted alpha."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import ParameterError
from hp115id.limitcycle.lateral import predict_approx, predict_exact

PREFIX = {"Cn": "n", "CY": "y", "Cl": "l"}


def coefficients_by_alpha(fit_files: list[dict[str, Any]]) -> dict[str, dict[float, list[float]]]:
    """``{"n": {alpha_deg: [n1, n3, ...]}, "y": ..., "l": ...}`` from fits files (per-alpha
    entries, or a joint fit's values at its table alphas)."""
    out: dict[str, dict[float, list[float]]] = {}
    for data in fit_files:
        for fit in data["fits"]:
            prefix = PREFIX[fit["coefficient"]]
            if fit.get("alpha_deg") is None:
                for row in fit["coefficients_at_alpha"]:
                    out.setdefault(prefix, {})[round(row["alpha_deg"], 9)] = [
                        row[k] for k in sorted((k for k in row if k != "alpha_deg"),
                                               key=lambda k: int(k[1:]))]
            else:
                coeffs = fit["coefficients"]
                out.setdefault(prefix, {})[round(fit["alpha_deg"], 9)] = [
                    coeffs[k] for k in sorted(coeffs, key=lambda k: int(k[1:]))]
    if "n" not in out:
        raise ParameterError("predict-from-fits needs a Cn fit (the yawing moment)")
    return out


def predict_from_fits(aircraft: Aircraft, variant: str, fit_files: list[dict[str, Any]],
                      method: str = "approx") -> list[dict[str, Any]]:
    """The limit cycle at every alpha of the Cn fits, with y and l replaced where fitted too.

    The variant's factors apply to fitted y, l, n as they do to the model's (the
    ``simulator`` variant halves y)."""
    coeffs = coefficients_by_alpha(fit_files)
    var = aircraft.variant(variant)
    scale = var.side_force_scale
    predict = predict_exact if method == "exact" else predict_approx
    rows = []
    for alpha_deg in sorted(coeffs["n"]):
        fc = aircraft.at(math.radians(alpha_deg), variant)
        changes: dict[str, Any] = {"n": var.yawing_moment_scale * np.array(coeffs["n"][alpha_deg])}
        if alpha_deg in coeffs.get("y", {}):
            changes["y"] = scale * np.array(coeffs["y"][alpha_deg])
        if alpha_deg in coeffs.get("l", {}):
            changes["l"] = var.rolling_moment_scale * np.array(coeffs["l"][alpha_deg])
        fitted = predict(LateralDynamics.from_condition(fc.replace(**changes)))
        stable = fitted.stable
        stable_truth = predict(LateralDynamics.from_condition(fc)).stable
        rows.append({
            "alpha_deg": alpha_deg, "exists": stable is not None, "reason": fitted.reason,
            "sigma_s_rad": stable.sigma_s_rad if stable else None,
            "omega_s": stable.omega_s if stable else None,
            "omega_s_rad_s": stable.omega_s if stable else None,
            "phi_amp": stable.amplitudes["phi"] if stable else None,
            "model_sigma_s_rad": stable_truth.sigma_s_rad if stable_truth else None,
            "fitted": {k: v[alpha_deg] for k, v in coeffs.items() if alpha_deg in v},
        })
    return rows
