"""The EKF and the UKF on nonlinear models (:class:`hp115id.Model`), with the parameters as
augmented states (FVSysID chapter 7), the settings and results of the linear models' filters
(:class:`~hp115id.estimation.ekf.AugmentedStateEstimator`).

EKF: the state predicted by RK4 over each sample (the model's ``hold`` and ``substeps``), its
transition matrix the exact sensitivity of that step to the augmented state (from the model's
Jacobians: not a series in ``A dt``, not differences), ``P <- Phi P Phi' + Q dt``; the update
with the exact measurement Jacobian ``[h_x, h_theta]`` in Joseph form. The whole pass is one
compiled loop (:func:`~hp115id.model.kernels.ekf_kernel`) for a model written as equations.

UKF: filterpy's :class:`~filterpy.kalman.UnscentedKalmanFilter` (its ``predict`` and
``update``), every sigma point carried through the nonlinear equations over the sample in one
compiled call (:func:`~hp115id.model.kernels.propagate_points_kernel`), the same sigma
points as the linear models' UKF.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pandas as pd
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.errors import ParameterError
from hp115id.estimation.ekf import AugmentedStateEstimator, FilterStart, filter_start, spd
from hp115id.estimation.record_models import as_model
from hp115id.kernel_cache import check_kernel
from hp115id.model import BoundRecord, Model
from hp115id.model.expressions import nearest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class _Prepared:
    model: Model
    bound: BoundRecord
    names: list[str]
    theta: FloatArray
    free: IntArray
    start: FilterStart


def _prepare(estimator: AugmentedStateEstimator, record: pd.DataFrame) -> _Prepared:
    """The model bound to the record, the free parameters and the filter's start."""
    model = as_model(estimator.spec)
    assert isinstance(model, Model)
    bound = model.bind(record)
    names = list(estimator.free) if estimator.free else list(model.parameters)
    unknown = [n for n in names if n not in model.parameters]
    if unknown:
        raise ParameterError(f"{estimator.method}: unknown parameter(s) {unknown}"
                             + nearest(unknown[0], model.parameters)
                             + f" (the model has {list(model.parameters)})")
    bad_noise = [s for s in estimator.process_noise if s not in model.states]
    if bad_noise:
        raise ParameterError(f"{estimator.method}: process_noise names {bad_noise[0]!r}, not "
                             f"a state" + nearest(bad_noise[0], model.states)
                             + f" (states: {list(model.states)})")
    theta = model.theta({k: v for k, v in estimator.start.items() if k in model.parameters})
    free = np.array([model.parameters.index(n) for n in names], dtype=np.int64)
    start = filter_start(model, names, theta, list(free), bound.z.T, estimator,
                         bound.initial)
    return _Prepared(model, bound, names, theta, free, start)


def _failure(model: Model, method: str, status: IntArray, bound: BoundRecord) -> str:
    at = float(bound.t[int(status[1])]) if int(status[0]) in (1, 2, 3) else float("nan")
    if int(status[0]) == 3:
        return (f"{method}: the innovation covariance is not positive definite at t = {at:g} s "
                "(give measurement_sd)")
    return (f"{method}: {model.backend.describe_failure(status)} is not finite at t = {at:g} "
            "s: the filter diverged (give better start values or smaller start_sd)")


@dataclass
class ModelExtendedKalman(AugmentedStateEstimator):
    """Parameter estimation by the augmented-state EKF on a nonlinear model (the settings of
    :class:`~hp115id.estimation.ekf.AugmentedStateEstimator`), and ``kernel``: the compiled
    pass or its numpy reference. No smoother."""

    kernel: str = "compiled"
    method: ClassVar[str] = "ekf"

    def fit(self, record: pd.DataFrame) -> ModelExtendedKalman:
        """Filter the record; the estimates are the final values."""
        check_kernel(self.kernel, "ekf")
        p = _prepare(self, record)
        model, bound, begin = p.model, p.bound, p.start
        n = len(model.states)
        done = model.backend.ekf(  # type: ignore[attr-defined]
            p.theta, bound.constants, p.free, bound.t, bound.u, bound.z, model.substeps,
            model.hold == "zoh", begin.x, begin.P, np.diag(begin.Q).copy(), begin.R,
            self.kernel)
        if done.status[0]:
            raise ParameterError(_failure(model, "ekf", done.status, bound))
        X = done.xs[:, n:].T
        sd = np.sqrt(done.variances[:, n:]).T
        self._store(model, p.names, bound.t, X, sd, done.P_last, -1, done.innovations.T,
                    bound.z.T)
        return self

    def _extra(self) -> dict[str, Any]:
        return {"smoothed": False, "fit_is": "innovations", "model": "nonlinear"}


class ModelUKF(UnscentedKalmanFilter):
    """filterpy's UKF on ``(x, theta_free)`` of a nonlinear model: sigma points carried
    through the model over each sample and measured together."""

    x: FloatArray
    P: FloatArray
    Q: FloatArray
    R: FloatArray

    def __init__(self, prepared: _Prepared, kernel: str = "compiled") -> None:
        n, k = len(prepared.model.states), len(prepared.free)
        points = MerweScaledSigmaPoints(n + k, alpha=1.0, beta=2.0, kappa=0.0)
        super().__init__(dim_x=n + k, dim_z=len(prepared.model.outputs), dt=1.0,
                         hx=lambda s, **_: s, fx=lambda s, dt, **_: s, points=points)
        self.prepared, self.kernel = prepared, kernel

    def compute_process_sigmas(self, dt: float, fx: Any = None, **fx_args: Any) -> None:
        """filterpy's, with every sigma point carried over the sample in one call."""
        p = self.prepared
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        out, status = p.model.backend.propagate_points(  # type: ignore[attr-defined]
            p.theta, p.bound.constants, p.free, sigmas, fx_args["u0"], fx_args["u1"],
            fx_args["t0"], fx_args["t0"] + dt, p.model.substeps, p.model.hold == "zoh",
            self.kernel)
        if status[0]:
            status = np.array([status[0], fx_args["k"], status[2]])
            raise ParameterError(_failure(p.model, "ukf", status, p.bound))
        self.sigmas_f = out

    def update(self, z: Any, R: Any = None, UT: Any = None, hx: Any = None,
               **hx_args: Any) -> None:
        """filterpy's update with the sigma points' outputs computed together, then the
        covariance made symmetric positive definite."""
        p = self.prepared
        out, status = p.model.backend.measure_points(  # type: ignore[attr-defined]
            p.theta, p.bound.constants, p.free, self.sigmas_f, hx_args["u"], hx_args["t"],
            self.kernel)
        if status[0]:
            status = np.array([status[0], hx_args["k"], status[2]])
            raise ParameterError(_failure(p.model, "ukf", status, p.bound))
        rows = iter(out)
        super().update(z, R, UT, lambda sigma, **_: next(rows))
        self.P = spd(self.P)


@dataclass
class ModelUnscentedKalman(AugmentedStateEstimator):
    """Parameter estimation by the augmented-state UKF on a nonlinear model, with the EKF's
    settings."""

    kernel: str = "compiled"
    method: ClassVar[str] = "ukf"

    def fit(self, record: pd.DataFrame) -> ModelUnscentedKalman:
        """Filter the record; the estimates are the final values."""
        check_kernel(self.kernel, "ukf")
        p = _prepare(self, record)
        model, bound, begin = p.model, p.bound, p.start
        ukf = ModelUKF(p, self.kernel)
        ukf.x, ukf.P, ukf.R = begin.x.copy(), begin.P.copy(), begin.R
        N, n = len(bound.t), len(model.states)
        states, variances = np.empty((N, len(begin.x))), np.empty((N, len(begin.x)))
        innovations = np.empty((len(model.outputs), N))
        for k in tqdm(range(N), desc="ukf", unit="sample", leave=False,
                      disable=not self.progress):
            if k > 0:
                dt = float(bound.t[k] - bound.t[k - 1])
                ukf.Q = begin.Q * dt
                ukf.predict(dt=dt, u0=bound.u[k - 1], u1=bound.u[k], t0=float(bound.t[k - 1]),
                            k=k)
            ukf.update(bound.z[k], u=bound.u[k], t=float(bound.t[k]), k=k)
            if not np.all(np.isfinite(ukf.x)):
                raise ParameterError("ukf: the filter diverged; give better start values or "
                                     "smaller start_sd")
            innovations[:, k] = ukf.y
            states[k], variances[k] = ukf.x, np.diag(ukf.P)
        self._store(model, p.names, bound.t, states[:, n:].T, np.sqrt(variances[:, n:]).T,
                    ukf.P, -1, innovations, bound.z.T)
        return self

    def _extra(self) -> dict[str, Any]:
        return {"fit_is": "innovations", "sigma_points": "Merwe, alpha 1",
                "model": "nonlinear"}
