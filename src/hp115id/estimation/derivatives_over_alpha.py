"""Derivatives against alpha from every method on a pipeline's Dutch-roll records, beside the
truth of the model that made them (the report's counterpart of the paper's Figs. 3-5).

For each record of ``[derivatives]``: equation error on the paper's model, output error
(seven linear derivatives and the initial state, started from equation error), the EKF (the
same derivatives, started from equation error), the time-vector method on the free
oscillation from ``t_start``, and the methods SIDPAC and FVSysID add: Fourier-transform
regression on the paper's model with its cubic terms, frequency-domain output error (the
seven derivatives, from equation error), recursive least squares on equation error's
regression, recursive Fourier-transform regression and the UKF (as the EKF); the frequency
methods on SIDPAC's band 0.1-1.5 Hz. A method that fails on a record is reported in the table's
``error`` column, not fatal.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from hp115id.errors import HP115Error
from hp115id.estimation.ekf import ExtendedKalmanEstimator
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.paper_equation_error import paper_equation_error
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.settings import DERIVATIVE_METHODS, EstimationSetup
from hp115id.estimation.time_vector import assumed_from, time_vector

LINEAR = ("y1", "l1", "n1", "lp", "lr", "np", "nr")


def _truth(fc: Any) -> dict[str, float]:
    named = fc.derivatives()
    return {name: named[name] for name in LINEAR}


def estimates_over_alpha(cfg: EstimationSetup, progress: bool = False) -> pd.DataFrame:
    """One row per (record, method, parameter): value, se, se_corrected, truth."""
    from tqdm import tqdm

    from hp115id.estimation.run import load_record, record_condition

    section = cfg.derivatives
    if section is None:
        raise HP115Error(f"pipeline {cfg.name!r} has no [derivatives] section")
    rows: list[dict[str, Any]] = []
    for name in tqdm(section.records, desc="derivatives over alpha", leave=False,
                     disable=not progress):
        frame = load_record(cfg, name).frame
        fc = record_condition(cfg, name)
        truth = _truth(fc)
        base = {"record": name, "alpha_deg": math.degrees(fc.alpha_rad)}
        results: dict[str, EstimationResult | str] = {}
        for method in section.methods:
            try:
                results[method] = _estimate(method, frame, fc, results, section.t_start)
            except (HP115Error, ValueError, FloatingPointError) as exc:
                results[method] = f"{type(exc).__name__}: {exc}"
        for method_name, res in results.items():
            if isinstance(res, str):
                rows.append({**base, "method": method_name, "error": res})
                continue
            for p in LINEAR:
                if p in res.estimates:
                    rows.append({**base, "method": method_name, "parameter": p,
                                 **res.estimates[p], "truth": truth[p], "error": ""})
    return pd.DataFrame(rows)


def _estimate(method: str, frame: pd.DataFrame, fc: Any,
              earlier: dict[str, EstimationResult | str], t_start: float
              ) -> EstimationResult:
    ee = earlier.get("ee")
    start = ({p: ee.estimates[p]["value"] for p in LINEAR if p in ee.estimates}
             if isinstance(ee, EstimationResult) else {})
    if method == "ee":
        return paper_equation_error(frame, fc)
    if method == "oe":
        spec = hp115_spec(fc)
        return StateSpaceOutputError(spec, [*LINEAR, "beta0", "p0", "r0", "phi0"],
                                     start=start, hold="zoh").fit(frame).result()
    if method == "ekf":
        return ExtendedKalmanEstimator(hp115_spec(fc), list(LINEAR), start=start,
                                       hold="zoh").fit(frame).result()
    if method == "timevector":  # the weak derivatives from equation error, never the model
        if not isinstance(ee, EstimationResult):
            raise HP115Error("timevector: needs the equation-error estimate (list 'ee' before "
                             "it in derivatives.methods) for the derivatives it assumes")
        assumed, assumed_sd = assumed_from(ee, "derivatives")
        return time_vector(frame[frame["time"] >= t_start].reset_index(drop=True), fc,
                           assumed, assumed_sd)
    if method in ("ftr", "rftr", "fdoe", "rls", "ukf"):
        return _sidpac_fvsysid(method, frame, fc, start)
    raise HP115Error(f"derivatives: unknown method {method!r} "
                     f"(use {', '.join(DERIVATIVE_METHODS)})")


def _sidpac_fvsysid(method: str, frame: pd.DataFrame, fc: Any, start: dict[str, float]
                    ) -> EstimationResult:
    """The frequency-domain and recursive methods on one record."""
    from hp115id.estimation.fourier_regression import FourierRegression
    from hp115id.estimation.frequency_output_error import FrequencyOutputError
    from hp115id.estimation.recursive import (
        RecursiveFourierRegression,
        recursive_paper_equation_error,
    )
    from hp115id.estimation.ukf import UnscentedKalmanEstimator

    if method == "ftr":
        return FourierRegression(hp115_spec(fc), hold="zoh").fit(frame).result()
    if method == "rftr":
        return RecursiveFourierRegression(FourierRegression(hp115_spec(fc), hold="zoh"),
                                          update_s=0.5).fit(frame).result()
    if method == "fdoe":
        return FrequencyOutputError(hp115_spec(fc, linear=True), list(LINEAR),
                                    start=start, hold="zoh").fit(frame).result()
    if method == "rls":
        return recursive_paper_equation_error(frame, fc)
    return UnscentedKalmanEstimator(hp115_spec(fc), list(LINEAR), start=start,
                                    hold="zoh").fit(frame).result()
