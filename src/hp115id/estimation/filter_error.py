"""Filter error: output error with a Kalman filter inside, for records with turbulence.

Plain output error assumes the only noise is on the measurements; turbulence (process noise)
then biases it. The filter-error method predicts each output one step ahead with a
steady-state Kalman filter of the model and fits the parameters *and* the process-noise
intensities to the innovations by maximum likelihood (the prediction-error form of
Jategaonkar's filter-error method, chapter 5).

Linear state-space models or nonlinear ones (:class:`hp115id.Model`: the state predicted
by the nonlinear equations over each sample and corrected with the steady-state gain of the
model linearised, exactly, at the record's initial state and first input, FVSysID's
``ml_fem``), on a uniform time base; process noise ``q_<state>``
(standard deviation density, so the discrete covariance is ``q^2 dt``) on the states named in
``process_noise``; measurement-noise standard deviations fixed from the record by second
differences (:func:`hp115id.estimation.ekf.white_noise_sd`) unless given. The gain comes
from the discrete algebraic Riccati equation for every parameter set of a Gauss-Newton batch;
the cost and its minimisation are :func:`hp115id.estimation.ml.maximum_likelihood`'s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.linalg import LinAlgError

from hp115id.errors import ParameterError
from hp115id.estimation.ekf import white_noise_sd
from hp115id.estimation.gain_bound import GainBound
from hp115id.estimation.ml import MLFit, Problem, maximum_likelihood
from hp115id.estimation.record_models import as_model
from hp115id.estimation.result import EstimationResult, fit_statistics
from hp115id.estimation.riccati import discrete_are
from hp115id.estimation.state_space import StateSpaceModel, StateSpaceSpec, discretised
from hp115id.model import Model

FloatArray = NDArray[np.float64]


def kalman_predictions(model: StateSpaceModel, theta: FloatArray, q: FloatArray,
                       r_sd: FloatArray, w: FloatArray, z: FloatArray, dt: float,
                       hold: str = "zoh", kernel: str = "compiled") -> FloatArray:
    """One-step-ahead output predictions (P, n_out, N) of a steady-state Kalman filter.

    ``theta`` (P, n_parameters), ``q`` (P, n_states) process-noise densities, ``r_sd``
    (n_out,) measurement sd; inputs held over each sample (``"zoh"``) or linear between
    samples (``"linear"``: the exact first-order-hold discretisation, as output error's).
    The filter's recursion ``x[k+1] = Phi (x[k] + K (z[k] - y[k])) + drive[k]`` is linear
    and time-invariant: ``kernel="compiled"`` runs it as ``x[k+1] = Phi (I - K C) x[k] +
    Phi K (z[k] - D w[k]) + drive[k]`` in output error's compiled loop
    (:func:`~hp115id.estimation.simulation_kernels.discrete_kernel`) for every parameter set
    at once; ``"reference"`` steps it sample by sample in numpy.
    """
    Ceq, Cout = model.matrices(theta)
    n, m = len(model.states), w.shape[0]
    Phi, Gam, Gam1 = discretised(Ceq, dt, n, m)
    C, D = Cout[:, :, :n], Cout[:, :, n:n + m]
    K = steady_gains(Phi, C, q, r_sd, dt)[0]
    if kernel == "reference":
        drive, feed = _drive_and_feed(Gam, Gam1, D, w, hold)
        return _predictions_stepped(Phi, C, K, drive, feed, z)
    return filtered_outputs(Phi, Gam, Gam1, C, D, K, w, z, hold)


def _drive_and_feed(Gam: FloatArray, Gam1: FloatArray, D: FloatArray, w: FloatArray,
                    hold: str) -> tuple[FloatArray, FloatArray]:
    """The inputs' push on the states (P, n, N) and their feed-through to the outputs."""
    drive = np.einsum("pim,mk->pik", Gam, w)
    if hold == "linear":
        drive[:, :, :-1] += np.einsum("pim,mk->pik", Gam1, np.diff(w, axis=1))
    return drive, np.einsum("pom,mk->pok", D, w)


def filtered_outputs(Phi: FloatArray, Gam: FloatArray, Gam1: FloatArray, C: FloatArray,
                     D: FloatArray, K: FloatArray, w: FloatArray, z: FloatArray,
                     hold: str) -> FloatArray:
    """The steady-state filter's one-step predictions (P, n_out, N) with gains ``K``, its
    recursion in output error's compiled loop (see :func:`kalman_predictions`)."""
    from hp115id.estimation.simulation_kernels import discrete
    from hp115id.kernel_cache import kernel_array

    drive, feed = _drive_and_feed(Gam, Gam1, D, w, hold)
    PhiK = Phi @ K
    b = np.einsum("pio,pok->pki", PhiK, z[None] - feed) + np.transpose(drive, (0, 2, 1))
    X = np.empty((Phi.shape[0], z.shape[1], Phi.shape[1]))
    discrete(kernel_array(Phi - PhiK @ C), kernel_array(b[:, :-1]),
             np.zeros((Phi.shape[0], Phi.shape[1])), X)
    return np.asarray(np.einsum("pon,pkn->pok", C, X) + feed)


def filter_record(spec: StateSpaceSpec, record: pd.DataFrame
                  ) -> tuple[StateSpaceModel, FloatArray, FloatArray, float]:
    """The linear model of ``record`` with its inputs, measurements and (uniform) step, or a
    clear error."""
    model = StateSpaceModel.build(spec, record, "model")
    if not model.is_linear:
        raise ParameterError("filter error needs a linear model (no state powers)")
    t, w, z = model.data(record, "record")
    dt = np.diff(t)
    if np.ptp(dt) > 1e-6 * dt[0]:
        raise ParameterError("filter error needs a uniform time base (resample first)")
    return model, w, z, float(dt[0])


def steady_gains(Phi: FloatArray, C: FloatArray, q: FloatArray, r_sd: FloatArray,
                 dt: float) -> tuple[FloatArray, FloatArray]:
    """The steady-state Kalman gains (P, n, n_out) from the discrete algebraic Riccati
    equation of every parameter set, and the innovation covariances ``B = C P C' + R``
    (P, n_out, n_out); ``r_sd`` the measurement sd, one row for all sets (n_out,) or one
    per set (P, n_out)."""
    P, n = Phi.shape[0], Phi.shape[1]
    r = np.broadcast_to(np.asarray(r_sd, dtype=float), (P, C.shape[1]))
    Q = (np.asarray(q, dtype=float)[:, :, None] ** 2 * dt * np.eye(n)
         + 1e-14 * np.eye(n))
    R = r[:, :, None] ** 2 * np.eye(C.shape[1])
    Ct = np.swapaxes(C, -1, -2)
    try:
        Pp = discrete_are(np.swapaxes(Phi, -1, -2), Ct, Q, R)
    except (LinAlgError, ValueError):
        raise ParameterError("filter error: no steady-state Kalman gain for these "
                             "parameters (unstable or undetectable model)") from None
    B = C @ Pp @ Ct + R
    K = np.swapaxes(np.linalg.solve(B, C @ Pp), -1, -2)   # Pp C' B^-1 (B symmetric)
    return K, B


def following_states(KC: FloatArray, states: Sequence[str],
                     threshold: float = 0.99) -> list[str]:
    """The states whose diagonal element of ``K C`` (the steady-state gain times the output
    matrix, (n, n)) reaches ``threshold``: the filter resets them to their measurement every
    sample, so any larger process noise on them fits the record as well (Jategaonkar's
    filter-error method bounds these elements by 1 for this reason)."""
    return [s for s, g in zip(states, np.diag(KC), strict=True) if g >= threshold]


def _predictions_stepped(Phi: FloatArray, C: FloatArray, K: FloatArray, drive: FloatArray,
                         feed: FloatArray, z: FloatArray) -> FloatArray:
    """The filter stepped sample by sample (numpy), the reference of the compiled loop."""
    P, n = Phi.shape[0], Phi.shape[1]
    Y = np.empty((P, z.shape[0], z.shape[1]))
    for j in range(P):
        x = np.zeros(n)
        for k in range(z.shape[1]):
            y = C[j] @ x + feed[j, :, k]
            Y[j, :, k] = y
            x = Phi[j] @ (x + K[j] @ (z[:, k] - y)) + drive[j, :, k]
    return Y


def _followed(KC: FloatArray, states: Sequence[str]) -> list[str]:
    """A warning when the filter at the estimate follows some measured states."""
    followed = following_states(KC, states)
    if not followed:
        return []
    return [f"filter error: the filter follows the measured {', '.join(followed)} (diagonal "
            "of K C at 1): their process-noise intensities are not determined, any "
            "larger value fits as well, and their standard errors mean nothing"]


def _bound_report(bound: GainBound | None, theta: FloatArray, KC: FloatArray,
                  states: Sequence[str]) -> dict[str, object]:
    """What the result says of the gain bound: the limit, ``diag(K C)`` by state as the
    bound measures it (FVSysID's) and as the filter runs (the exact discrete gain), and the
    states at the bound."""
    if bound is None:
        return {"limit": None, "kc_filter": dict(zip(states, np.diag(KC).tolist(),
                                                        strict=True))}
    measured = bound.values(theta[None])[0]
    return {"limit": bound.limit,
            "kc_fvsysid": dict(zip(states, measured.tolist(), strict=True)),
            "kc_filter": dict(zip(states, np.diag(KC).tolist(), strict=True)),
            "at_bound": [s for s, v in zip(states, measured, strict=True)
                         if v >= bound.limit * (1 - 1e-3)]}


def _at_bound(report: Mapping[str, object]) -> list[str]:
    """A note for every state whose gain is at the bound."""
    states = report.get("at_bound") or []
    if not isinstance(states, list) or not states:
        return []
    return [f"filter error: the process-noise intensity of {', '.join(states)} stops at the "
            f"gain bound diag(K C) <= {report['limit']:g} (beyond it the filter would follow "
            "the measurement); its value is the bound's and its standard error is "
            "conditional on it"]


class _Filtered(Protocol):
    """One record as filter error predicts it, for either kind of model."""

    states: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[str, ...]
    start: dict[str, float]
    z: FloatArray
    dt: float

    def predictions(self, theta: FloatArray, q: FloatArray, r_sd: FloatArray
                    ) -> FloatArray: ...

    def linearised(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]: ...


def linearised_gains(filtered: _Filtered, theta: FloatArray, q: FloatArray,
                     r_sd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The steady-state gains (P, n, n_out) of either kind of model's filter, from its
    linearisation (``A`` discretised exactly), and its ``C`` (P, n_out, n)."""
    A, C = filtered.linearised(theta)
    Phi = discretised(A, filtered.dt, len(filtered.states), 0)[0]
    return steady_gains(Phi, C, q, r_sd, filtered.dt)[0], C


class _LinearFilter:
    """A linear model's steady-state filter (:func:`kalman_predictions`)."""

    def __init__(self, spec: StateSpaceSpec, record: pd.DataFrame, hold: str,
                 kernel: str) -> None:
        self.model, self.w, self.z, self.dt = filter_record(spec, record)
        self.states, self.outputs = self.model.states, self.model.outputs
        self.parameters, self.start = self.model.parameters, self.model.start
        self.hold, self.kernel = hold, kernel

    def predictions(self, theta: FloatArray, q: FloatArray, r_sd: FloatArray) -> FloatArray:
        return kalman_predictions(self.model, theta, q, r_sd, self.w, self.z, self.dt,
                                  self.hold, self.kernel)

    def linearised(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``A`` (P, n, n) and ``C`` (P, n_out, n) of every parameter set."""
        Ceq, Cout = self.model.matrices(theta)
        n = len(self.states)
        return Ceq[:, :, :n], Cout[:, :, :n]


class _NonlinearFilter:
    """A nonlinear model's filter (FVSysID chapter 5): the state predicted by the nonlinear
    model over each sample and corrected by a steady-state gain, the gain from the model
    linearised (exactly) at the record's initial state and first input, recomputed for every
    parameter set."""

    def __init__(self, model: Model, record: pd.DataFrame, kernel: str) -> None:
        self.model, self.kernel = model, kernel
        self.bound = model.bind(record)
        t = self.bound.t
        dt = np.diff(t)
        if np.ptp(dt) > 1e-6 * dt[0]:
            raise ParameterError("filter error needs a uniform time base (resample first)")
        self.dt = float(dt[0])
        self.states, self.outputs = model.states, model.outputs
        self.parameters, self.start = model.parameters, model.start
        self.z = self.bound.z.T
        self.x0 = model.initial_state(self.bound)

    def linearised(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``A`` (P, n, n) and ``C`` (P, n_out, n) at the initial state and first input of
        every parameter set (exact Jacobians)."""
        n = len(self.states)
        A, C = [], []
        for th in theta:
            p = self.model.backend.point(self.x0, self.bound.u[0], float(self.bound.t[0]), th,
                                         self.bound.constants, jacobians=True)
            A.append(p.fx)
            C.append(p.hx)
        return (np.asarray(A).reshape(len(theta), n, n),
                np.asarray(C).reshape(len(theta), -1, n))

    def predictions(self, theta: FloatArray, q: FloatArray, r_sd: FloatArray) -> FloatArray:
        K, _ = linearised_gains(self, theta, q, r_sd)
        return np.stack([self.model.run(th, self.bound, self.x0, gain=k, kernel=self.kernel).Y.T
                         for th, k in zip(theta, K, strict=True)])


@dataclass
class FilterError:
    """Filter-error estimator (see the module docstring).

    Parameters
    ----------
    spec : StateSpaceSpec
        A linear model.
    free : sequence of str, optional
        Estimated model parameters (default all).
    process_noise : sequence of str
        States driven by process noise; their ``q_<state>`` are estimated.
    start, bounds : mapping
        By name (``q_<state>`` included; default start 0.01).
    measurement_sd : mapping
        Output -> measurement sd (default: from the record).
    hold : {"zoh", "linear"}
        Inputs between samples in the filter's discretisation.
    kernel : {"compiled", "reference"}
        The filter's recursion compiled for every parameter set at once, or stepped in numpy
        (:func:`kalman_predictions`).
    gain_bound : float or None
        Every Gauss-Newton step is held to ``diag(K C) <= gain_bound``, ``K C`` as FVSysID
        computes it (:mod:`hp115id.estimation.gain_bound`; default 1, FVSysID's); ``None``
        leaves the intensities free.
    """

    spec: StateSpaceSpec
    free: Sequence[str] | None = None
    process_noise: Sequence[str] = ()
    start: Mapping[str, float] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    measurement_sd: Mapping[str, float] = field(default_factory=dict)
    max_iter: int = 50
    progress: bool = False
    hold: str = "zoh"
    kernel: str = "compiled"
    gain_bound: float | None = 1.0
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    fit_: MLFit | None = field(default=None, init=False)
    outputs_: tuple[str, ...] = field(default=(), init=False)
    z_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    warnings_: list[str] = field(default_factory=list, init=False)
    bound_: dict[str, object] = field(default_factory=dict, init=False)
    cov_: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), init=False)
    cov_corrected_: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), init=False)

    def fit(self, record: pd.DataFrame) -> FilterError:
        """Fit the parameters and process-noise densities; returns ``self``.

        The densities are fitted as variances ``q^2`` (the likelihood is smooth in them down
        to zero, where in ``q`` its gradient vanishes and a zero intensity would never leave
        zero) and reported as densities with their standard errors by the delta method."""
        if self.gain_bound is not None and not (math.isfinite(self.gain_bound)
                                                and self.gain_bound > 0):
            raise ParameterError("filter error: gain_bound must be a positive number (or "
                                 f"None for no bound), not {self.gain_bound!r}")
        found = as_model(self.spec)
        if isinstance(found, Model):
            filtered: _Filtered = _NonlinearFilter(found, record, self.kernel)
        else:
            filtered = _LinearFilter(found, record, self.hold, self.kernel)
        names = self._free_names(filtered)
        q_names = [f"q_{s}" for s in self.process_noise]
        all_names = [*names, *q_names]
        base = np.array([self.start.get(p, filtered.start.get(p, 0.0))
                         for p in filtered.parameters])
        idx = [filtered.parameters.index(n) for n in names]
        q_idx = [filtered.states.index(s) for s in self.process_noise]
        z = filtered.z
        r_sd = white_noise_sd(z)
        for i, o in enumerate(filtered.outputs):
            r_sd[i] = self.measurement_sd.get(o, r_sd[i])

        def full(thetas: FloatArray) -> tuple[FloatArray, FloatArray]:
            theta = np.tile(base, (len(thetas), 1))
            theta[:, idx] = thetas[:, :len(names)]
            q = np.zeros((len(thetas), len(filtered.states)))
            q[:, q_idx] = np.sqrt(np.maximum(thetas[:, len(names):], 0.0))
            return theta, q

        def predict(thetas: FloatArray) -> FloatArray:
            return filtered.predictions(*full(thetas), r_sd)

        theta0, lo, hi = self._start_and_limits(filtered, names, q_names)
        bound = None
        if self.gain_bound is not None and q_idx:
            def linearised(thetas: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
                theta, q = full(thetas)
                return (*filtered.linearised(theta), q)

            bound = GainBound(linearised, r_sd, filtered.dt, float(self.gain_bound))
        def followed_intensities(thetas: FloatArray) -> list[int]:
            K, C = linearised_gains(filtered, *full(thetas[None]), r_sd)
            followed = following_states(K[0] @ C[0], filtered.states)
            return [len(names) + j for j, s in enumerate(self.process_noise) if s in followed]

        fit = maximum_likelihood([Problem("record", z, predict)], all_names, theta0, lo, hi,
                                 "full", self.max_iter, self.progress, bound=bound,
                                 undetermined=followed_intensities)
        self.fit_, self.outputs_, self.z_ = fit, filtered.outputs, z
        value = fit.theta.copy()
        value[len(names):] = np.sqrt(np.maximum(value[len(names):], 0.0))
        jac = np.ones(len(value))
        with np.errstate(divide="ignore"):
            jac[len(names):] = 0.5 / value[len(names):]   # d q / d q^2
        self.cov_ = fit.cov * np.outer(jac, jac)
        self.cov_corrected_ = fit.cov_corrected * np.outer(jac, jac)
        self.params_ = dict(zip(all_names, value.tolist(), strict=True))
        self.stderr_ = dict(zip(all_names, np.sqrt(np.diag(self.cov_)).tolist(), strict=True))
        theta, q = full(fit.theta[None])
        K, C = linearised_gains(filtered, theta, q, r_sd)
        KC = K[0] @ C[0]
        self.warnings_ = _followed(KC, filtered.states)
        unknown = [n for n, sd in self.stderr_.items() if math.isnan(sd)]
        if unknown:
            self.warnings_.append(
                f"filter error: the information matrix is singular in {', '.join(unknown)} "
                "(the filter follows the measurement so closely that the likelihood no longer "
                "changes with them): the covariance is conditional on them, their standard "
                "errors NaN")
        self.bound_ = _bound_report(bound, fit.theta, KC, filtered.states)
        self.warnings_ += _at_bound(self.bound_)
        return self

    def _free_names(self, filtered: _Filtered) -> list[str]:
        """The estimated model parameters, or an error naming unknown ones."""
        names = list(self.free) if self.free else list(filtered.parameters)
        unknown = [n for n in names if n not in filtered.parameters]
        bad_states = [s for s in self.process_noise if s not in filtered.states]
        if unknown or bad_states:
            raise ParameterError(f"filter error: unknown parameter(s) {unknown + bad_states} "
                                 f"(parameters {list(filtered.parameters)}, states "
                                 f"{list(filtered.states)})")
        return names

    def _start_and_limits(self, filtered: _Filtered, names: Sequence[str],
                          q_names: Sequence[str]
                          ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Start values and bounds of the fitted vector (the densities as variances)."""
        theta0 = np.array([self.start.get(n, filtered.start.get(n, 0.0)) for n in names]
                          + [self.start.get(n, 0.01) ** 2 for n in q_names])
        lo = np.array([self.bounds.get(n, (-np.inf, np.inf))[0] for n in names]
                      + [max(self.bounds.get(n, (0.0, np.inf))[0], 0.0) ** 2
                         for n in q_names])
        hi = np.array([self.bounds.get(n, (-np.inf, np.inf))[1] for n in names]
                      + [self.bounds.get(n, (0.0, np.inf))[1] ** 2 for n in q_names])
        return theta0, lo, hi

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (``fit`` is of the innovations)."""
        assert self.fit_ is not None
        corrected = np.sqrt(np.diag(self.cov_corrected_))
        params = {n: {"value": v, "se": self.stderr_[n], "se_corrected": float(corrected[i])}
                  for i, (n, v) in enumerate(self.params_.items())}
        names = list(self.params_)
        return EstimationResult(
            "fem", params, fit_statistics(self.outputs_, self.fit_.residuals, [self.z_]),
            pd.DataFrame(self.cov_, index=names, columns=names), self.fit_.converged,
            self.fit_.iterations, {"simulations": self.fit_.simulations,
                                   "fit_is": "innovations",
                                   "gain_bound": dict(self.bound_),
                                   "warnings": list(self.warnings_)})
