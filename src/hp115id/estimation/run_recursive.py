"""Runners of the recursive estimators new beside the EKF: recursive least squares on the
equation-error regressors and the unscented Kalman filter."""

from __future__ import annotations

from typing import Any

from hp115id.errors import ParameterError
from hp115id.estimation.recursive import RecursiveLeastSquares
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.run import (
    earlier_result,
    filter_noise,
    is_model,
    load_record,
    model_for,
    section,
    start_values,
)
from hp115id.estimation.settings import EstimationSetup
from hp115id.estimation.ukf import UnscentedKalmanEstimator


def run_rls(cfg: EstimationSetup, record: str | None, progress: bool,
            earlier: dict[str, EstimationResult]) -> EstimationResult:
    """Recursive least squares on ``[estimate.ee]``'s regressor models."""
    ee, rls = section(cfg, "ee"), section(cfg, "rls")
    if ee.model == "paper" or not ee.models:
        raise ParameterError("estimate.rls: needs [estimate.ee] with regressor models "
                             "(estimate.ee.models); the paper's model is not one")
    name = record or rls.record or ee.record
    result = RecursiveLeastSquares(ee.models, rls.forgetting).fit(
        load_record(cfg, name).frame).result()
    result.extra["record"] = name
    return result


def run_ukf(cfg: EstimationSetup, record: str | None, progress: bool,
            earlier: dict[str, EstimationResult]) -> EstimationResult:
    """The unscented Kalman filter with the parameters as augmented states (the EKF's
    settings)."""
    uk = section(cfg, "ukf")
    name = record or uk.record
    spec = model_for(cfg, uk, name, "estimate.ukf.model")

    def estimate(method: str) -> EstimationResult:
        return earlier_result(cfg, method, earlier)

    start = start_values(cfg, uk.start_from, uk.free, uk.start, estimate)
    process, measurement = filter_noise(uk, estimate)
    if is_model(spec):
        from hp115id.estimation.model_kalman import ModelUnscentedKalman

        est: Any = ModelUnscentedKalman(spec, uk.free or None, start, uk.start_sd,
                                        measurement, process, progress=progress)
    else:
        est = UnscentedKalmanEstimator(spec, uk.free or None, start, uk.start_sd,
                                       measurement, process, hold=uk.hold, progress=progress)
    result = est.fit(load_record(cfg, name).frame).result()
    result.extra.update({"record": name, "process_noise": process,
                         "history": est.history_.to_dict(orient="list")})
    return result
