"""Output error on a state-space model from a pipeline file, one record or several at once,
and prediction on a further record with only the per-record parameters re-estimated.

Parameters are addressed by name: the model's (``CY_beta``, ``Lp``, ...) and the initial
states ``<state>0`` (zero unless estimated). Names listed in ``per_record`` (biases, initial
states) are estimated once per record and reported as ``NAME@RECORD`` when several records
are fitted; every other free parameter is shared.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.estimation.ml import MLFit, Problem, maximum_likelihood
from hp115id.estimation.record_models import (
    AnyModel,
    NonlinearRecord,
    RecordModel,
    as_model,
    record_model,
)
from hp115id.estimation.result import EstimationResult, fit_statistics
from hp115id.model.expressions import nearest

FloatArray = NDArray[np.float64]
UNITS = {"beta": "rad", "p": "rad/s", "r": "rad/s", "phi": "rad", "psi": "rad", "ay": "m/s²",
         "pdot": "rad/s²", "rdot": "rad/s²", "v": "m/s"}


@dataclass
class _Layout:
    """Where each global parameter goes in one record's (model theta, x0), and the record's
    simulator (:mod:`hp115id.estimation.record_models`)."""

    record: RecordModel
    t: FloatArray
    z: FloatArray
    base_theta: FloatArray
    base_x0: FloatArray
    theta_slots: list[tuple[int, int]]  # (global index, model parameter index)
    x0_slots: list[tuple[int, int]]     # (global index, state index)
    _last: tuple[bytes, FloatArray, FloatArray] | None = None

    def _full(self, thetas: FloatArray) -> tuple[FloatArray, FloatArray]:
        P = thetas.shape[0]
        theta = np.tile(self.base_theta, (P, 1))
        x0 = np.tile(self.base_x0, (P, 1))
        for g, j in self.theta_slots:
            theta[:, j] = thetas[:, g]
        for g, j in self.x0_slots:
            x0[:, j] = thetas[:, g]
        return theta, x0

    def predict(self, thetas: FloatArray) -> FloatArray:
        """Outputs (P, n_out, N) of global parameter sets (P, n_global)."""
        theta, x0 = self._full(thetas)
        return self.record.predict(theta, x0)

    def jacobian(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Outputs (n_out, N) and their exact sensitivities (n_global, n_out, N); the last
        one is kept, so that asking again at the same point (the Gauss-Newton step after an
        accepted trial) costs nothing."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        found = self._jacobian(theta)
        self._last = (key, *found)
        return found

    def _jacobian(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        full, x0 = self._full(theta[None])
        pcol = np.full(full.shape[1], -1, dtype=np.int64)
        xcol = np.full(x0.shape[1], -1, dtype=np.int64)
        globals_: list[int] = []
        for g, j in self.theta_slots:
            pcol[j] = len(globals_)
            globals_.append(g)
        for g, j in self.x0_slots:
            xcol[j] = len(globals_)
            globals_.append(g)
        y, S = self.record.sensitivities(full[0], x0[0], pcol, xcol, len(globals_))
        out = np.zeros((len(theta), *y.shape))
        out[globals_] = S
        return y, out


@dataclass
class StateSpaceOutputError:
    """Maximum-likelihood output error on a linear state-space model
    (:class:`~hp115id.estimation.model_spec.StateSpaceSpec`) or a nonlinear one
    (:class:`hp115id.Model`, or its section :class:`~hp115id.model.NonlinearModelSpec`):
    the nonlinear model integrated by RK4 with its exact sensitivities, the linear one
    discretised exactly with forward-difference sensitivities.

    Parameters
    ----------
    spec : StateSpaceSpec, NonlinearModelSpec or Model
        The model.
    free : sequence of str, optional
        Estimated parameters (default: every model parameter).
    per_record : sequence of str
        Free parameters estimated separately for each record (biases, initial states).
    start, bounds : mapping
        Start values (over the model file's) and (low, high) bounds by name.
    noise_rule : {"full", "sidpac"}
        Noise-covariance rule (:mod:`hp115id.estimation.ml`).
    hold : {"linear", "zoh"}
        Inputs between samples.
    kernel : {"compiled", "reference"}
        The model's simulations by the numba loop or numpy (see
        :meth:`~hp115id.estimation.state_space.StateSpaceModel.simulate`).
    stabilization : {None, "decoupling", "artificial", "eigen"}
        For an unstable model (:mod:`hp115id.estimation.stabilization`); ``None`` is plain
        output error, which warns when its model grows by more than 10 over the record.
    stabilization_value : float, optional
        The artificial stabilization's gain or the eigenvalue shift (1/s).
    """

    spec: AnyModel
    free: Sequence[str] | None = None
    per_record: Sequence[str] = ()
    start: Mapping[str, float] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    noise_rule: str = "full"
    hold: str = "linear"
    max_iter: int = 50
    progress: bool = False
    kernel: str = "compiled"
    stabilization: str | None = None
    stabilization_value: float | None = None
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    fit_: MLFit | None = field(default=None, init=False)
    outputs_: tuple[str, ...] = field(default=(), init=False)
    measured_: list[FloatArray] = field(default_factory=list, init=False)
    times_: dict[str, FloatArray] = field(default_factory=dict, init=False)
    warnings_: list[str] = field(default_factory=list, init=False)
    stabilized_: dict[str, float | str] = field(default_factory=dict, init=False)

    def fit(self, records: pd.DataFrame | Mapping[str, pd.DataFrame]) -> StateSpaceOutputError:
        """Fit one record (a frame) or several (name -> frame) at once; returns ``self``."""
        named = {"record": records} if isinstance(records, pd.DataFrame) else dict(records)
        model = as_model(self.spec)
        bound = {n: record_model(model, f, n, self.hold, self.kernel, self.stabilization,
                                 self.stabilization_value, self.start)
                 for n, f in named.items()}
        first = next(iter(bound.values()))
        known = [*first.parameters, *(f"{s}0" for s in first.states)]
        free = list(self.free) if self.free else list(first.parameters)
        unknown = [n for n in [*free, *self.per_record] if n not in known]
        if unknown:
            raise ParameterError(f"output error: unknown parameter(s) {unknown} "
                                 + nearest(unknown[0], known) + f" (the model has {known})")
        shared = [n for n in free if n not in self.per_record]
        names = list(shared)
        several = len(named) > 1
        for rec in named:
            names.extend(f"{n}@{rec}" if several else n for n in self.per_record)
        layouts = [self._layout(bound[rec], rec, names) for rec in named]
        theta0 = np.array([self._initial(n, first, layouts, list(named)) for n in names])
        lo = np.array([self.bounds.get(n.split("@")[0], (-np.inf, np.inf))[0] for n in names])
        hi = np.array([self.bounds.get(n.split("@")[0], (-np.inf, np.inf))[1] for n in names])
        problems = [Problem(rec, lay.z, lay.predict,
                            lay.jacobian if lay.record.exact else None)
                    for rec, lay in zip(named, layouts, strict=True)]
        fit = maximum_likelihood(problems, names, theta0, lo, hi, self.noise_rule,
                                 self.max_iter, self.progress)
        self.fit_, self.outputs_ = fit, first.outputs
        self.stabilized_ = first.stabilized
        self.measured_ = [lay.z for lay in layouts]
        self.times_ = {rec: lay.t for rec, lay in zip(named, layouts, strict=True)}
        self.params_ = dict(zip(names, fit.theta.tolist(), strict=True))
        self.stderr_ = dict(zip(names, np.sqrt(np.diag(fit.cov)).tolist(), strict=True))
        self.stderr_corrected_ = dict(zip(names, np.sqrt(np.diag(fit.cov_corrected)).tolist(),
                                          strict=True))
        self.cov_ = pd.DataFrame(fit.cov, index=names, columns=names)
        self.warnings_ = self._growth(layouts, list(named), fit, theta0)
        return self

    def _growth(self, layouts: list[_Layout], records: list[str], fit: MLFit,
                theta0: FloatArray) -> list[str]:
        """Plain output error on a model that grows over the record: a warning each for the
        start and the estimate (stabilized fits are not warned), from the outputs the fit
        computed there."""
        if self.stabilization is not None:
            return []
        found = []
        for label, vector, residuals in (("start", theta0, fit.start_residuals),
                                         ("estimate", fit.theta, fit.residuals)):
            for rec, lay, res in zip(records, layouts, residuals, strict=True):
                full = lay.base_theta.copy()
                for g, j in lay.theta_slots:
                    full[j] = vector[g]
                warning = lay.record.growth_warning(full, (lay.z - res).T)
                if warning:
                    found.append(f"output error ({label}, {rec}): {warning}")
                    break
        return found

    def _initial(self, full: str, model: RecordModel, layouts: list[_Layout],
                 records: list[str]) -> float:
        """Start value; an initial state not given starts where the model's ``initial``
        puts it, else at its first measured sample."""
        name, _, owner = full.partition("@")
        state = name[:-1]
        if name in self.start or name in model.parameters or state not in model.states:
            return self._start_value(name, model)
        layout = layouts[records.index(owner)] if owner else layouts[0]
        found = layout.record.initial(state)
        return self._start_value(name, model) if found is None else found

    def _start_value(self, name: str, model: RecordModel) -> float:
        if name in self.start:
            return float(self.start[name])
        return float(model.start.get(name, 0.0))

    def _layout(self, record: RecordModel, rec: str, names: list[str]) -> _Layout:
        base_theta = np.array([self._start_value(n, record) for n in record.parameters])
        base_x0 = np.array([self._base_initial(s, record) for s in record.states])
        theta_slots, x0_slots = [], []
        for g, full in enumerate(names):
            name, _, owner = full.partition("@")
            if owner and owner != rec:
                continue
            if name in record.parameters:
                theta_slots.append((g, record.parameters.index(name)))
            else:
                x0_slots.append((g, record.states.index(name[:-1])))
        return _Layout(record, record.t, record.z, base_theta, base_x0, theta_slots, x0_slots)

    def _base_initial(self, state: str, record: RecordModel) -> float:
        """A fixed initial state: ``<state>0`` of the start values, else (a nonlinear model)
        its ``initial``, else 0."""
        key = f"{state}0"
        if key in self.start or key in record.start:
            return self._start_value(key, record)
        if isinstance(record, NonlinearRecord):
            return float(record.bound.initial.get(state, 0.0))
        return 0.0

    def predict(self, record: pd.DataFrame, name: str = "prediction") -> EstimationResult:
        """Prediction on another record: every shared parameter fixed at its estimate, only
        the ``per_record`` ones re-estimated. The result's ``fit`` is the prediction residual."""
        if self.fit_ is None:
            raise ParameterError("output error: fit before predicting")
        fixed = {n: v for n, v in self.params_.items() if "@" not in n
                 and n not in self.per_record}
        if not self.per_record:
            raise ParameterError("prediction needs per_record parameters (biases) to "
                                 "re-estimate; the model has none listed")
        start = {**self.start, **fixed}
        pred = StateSpaceOutputError(self.spec, list(self.per_record), self.per_record,
                                     start, self.bounds, self.noise_rule, self.hold,
                                     self.max_iter).fit(record)
        result = pred.result(kind="prediction", names=[name])
        result.extra.update({"record": name, "fixed": fixed})
        return EstimationResult("oe-prediction", result.estimates, result.fit,
                                result.covariance, result.converged, result.iterations,
                                result.extra)

    def histories(self, kind: str = "fit", names: list[str] | None = None
                  ) -> dict[str, dict[str, object]]:
        """Measured and model outputs over time per record (perturbations if the model
        uses them), for the residual figures."""
        assert self.fit_ is not None
        out: dict[str, dict[str, object]] = {}
        records = names or list(self.times_)
        for rec, t, z, v in zip(records, self.times_.values(), self.measured_,
                                self.fit_.residuals, strict=True):
            out[rec] = {"kind": kind, "time": t.tolist(),
                        "measured": {o: z[i].tolist() for i, o in enumerate(self.outputs_)},
                        "model": {o: (z[i] - v[i]).tolist()
                                  for i, o in enumerate(self.outputs_)},
                        "units": {o: UNITS.get(o, "") for o in self.outputs_}}
        return out

    def result(self, kind: str = "fit", names: list[str] | None = None) -> EstimationResult:
        """As an :class:`EstimationResult` (se: Cramer-Rao bound, se_corrected: corrected for
        coloured residuals); ``extra["histories"]`` holds the time histories."""
        assert self.fit_ is not None
        params = {n: {"value": self.params_[n], "se": self.stderr_[n],
                      "se_corrected": self.stderr_corrected_[n]} for n in self.params_}
        return EstimationResult(
            "oe", params, fit_statistics(self.outputs_, self.fit_.residuals, self.measured_),
            self.cov_, self.fit_.converged, self.fit_.iterations,
            {"simulations": self.fit_.simulations, "noise_rule": self.noise_rule,
             "noise_updates": self.fit_.noise_updates,
             "noise_sd": dict(zip(self.outputs_, np.sqrt(self.fit_.noise_cov).tolist(),
                                  strict=True)),
             "histories": self.histories(kind, names),
             "stabilization": self.stabilized_ or None, "warnings": list(self.warnings_)})
