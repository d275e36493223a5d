"""Extended Kalman filter with the unknown parameters as augmented states (filterpy 2.0).

filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter` propagates linearly in ``predict``;
:class:`AugmentedStateEKF` overrides it with the nonlinear propagation of the augmented state
``(x, theta)`` of a :class:`StateSpaceModel` (RK4 over the sample, inputs linear between
samples) and the covariance through the transition matrix, the exact derivative of that RK4
step to the augmented state (as the nonlinear models' EKF, :mod:`hp115id.model.kernels`,
computes it). filterpy's own
``update`` (Joseph form) is used unchanged. The covariance is kept symmetric and positive
definite after every step (eigenvalues floored). An optional Rauch-Tung-Striebel pass smooths
the states and parameters.

Noise: measurement standard deviations per output (default: estimated from the record by
second differences, ``sd = std(diff(z, 2)) / sqrt(6)`` for white noise on a smooth signal);
process noise per state (turbulence: a standard-deviation density q, so the discrete
covariance over a sample is ``q^2 dt``, as in :mod:`hp115id.estimation.filter_error`;
default 0) and a random walk of the same kind on the parameters (default 0: constant).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, cast

import numpy as np
import pandas as pd
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.errors import ParameterError
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.state_space import StateSpaceModel
from hp115id.kernel_cache import check_kernel, kernel_array

FloatArray = NDArray[np.float64]


def white_noise_sd(z: FloatArray) -> FloatArray:
    """Measurement-noise sd of each row of ``z`` from second differences."""
    d2 = np.diff(np.asarray(z, dtype=float), n=2, axis=-1)
    return np.asarray(np.std(d2, axis=-1) / np.sqrt(6.0))


class AugmentedStateEKF(ExtendedKalmanFilter):
    """filterpy EKF on ``(x, theta_free)`` of a state-space model.

    Parameters
    ----------
    model : StateSpaceModel
        The model.
    free : sequence of int
        Indices of the estimated model parameters; the others stay at ``theta``.
    theta : ndarray
        All model parameters (start values).
    """

    x: FloatArray
    P: FloatArray
    Q: FloatArray
    R: FloatArray

    def __init__(self, model: StateSpaceModel, free: Sequence[int], theta: FloatArray) -> None:
        n, k = len(model.states), len(free)
        super().__init__(dim_x=n + k, dim_z=len(model.outputs))
        self.model, self.free = model, np.asarray(free, dtype=int)
        self.theta_full = np.asarray(theta, dtype=float).copy()
        self.n = n
        self.Phi = np.eye(n + k)
        ns = len(model.signals)
        self._eq_free = np.transpose(model.eq_grad[self.free], (1, 2, 0))  # (n, ns, k)
        self._out_free = np.transpose(model.out_grad[self.free], (1, 2, 0))
        self._shape_eq, self._shape_out = (n, ns), (len(model.outputs), ns)
        self._cache: tuple[bytes, FloatArray, FloatArray] | None = None
        self._updates = 0
        self._power_state = np.array([i for i, _ in model.powers], dtype=int)
        self._power_exp = np.array([p for _, p in model.powers], dtype=float)
        # C(theta) = (C0 + fixed parameters' part) + theta_free @ G_free, flattened.
        eq_base, eq_grad, out_base, out_grad = model.with_fixed(self.theta_full, free)
        self._eq_base, self._out_base = eq_base.ravel(), out_base.ravel()
        self._eq_grad_free = eq_grad.reshape(k, -1)
        self._out_grad_free = out_grad.reshape(k, -1)

    # ---------------------------------------------------------------- model pieces
    def _matrices_at(self, xa: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Model matrices at the parameters held in the augmented state ``xa``."""
        theta_free = xa[self.n:, 0]
        key = theta_free.tobytes()
        if self._cache is None or self._cache[0] != key:
            Ceq = (self._eq_base + theta_free @ self._eq_grad_free).reshape(self._shape_eq)
            Cout = (self._out_base + theta_free @ self._out_grad_free).reshape(self._shape_out)
            self._cache = (key, Ceq, Cout)
        return self._cache[1], self._cache[2]

    def _signals(self, x: FloatArray, w: FloatArray) -> FloatArray:
        if not len(self._power_state):
            return np.concatenate((x, w))
        return np.concatenate((x, w, x[self._power_state] ** self._power_exp))

    # ---------------------------------------------------------------- filter steps
    def _split(self, C: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n, m = self.n, len(self.model.inputs) + 1
        return C[:, :n], C[:, n:n + m], C[:, n + m:]

    def predict(self, u: object = None) -> None:
        """Propagate from one sample to the next; ``u = (w0, w1, dt)`` (inputs with the
        constant at both ends of the interval, and its length): classical RK4, the transition
        the exact derivative of the step to ``(x, theta_free)`` (each stage's Jacobian carried
        through the stages)."""
        w0, w1, dt = cast(tuple[FloatArray, FloatArray, float], u)
        Ceq, _ = self._matrices_at(self.x)
        A, B, Cp = self._split(Ceq)
        x = self.x[:self.n, 0]
        wm = 0.5 * (w0 + w1)
        ps, pe = self._power_state, self._power_exp
        n, na = self.n, self.dim_x

        def f(xx: FloatArray, w: FloatArray) -> FloatArray:
            out = A @ xx + B @ w
            return np.asarray(out + Cp @ xx[ps] ** pe) if len(ps) else np.asarray(out)

        S = np.eye(n, na)
        states: list[FloatArray] = []
        slopes: list[FloatArray] = []
        sens: list[FloatArray] = []
        stage, S_stage = x, S
        for c, w in ((0.0, w0), (0.5, wm), (0.5, wm), (1.0, w1)):
            if states:
                stage = x + c * dt * slopes[-1]
                S_stage = S + c * dt * sens[-1]
            J = self._jacobian(Ceq, self._eq_free, stage, w)
            states.append(stage)
            slopes.append(f(stage, w))
            K = J[:, :n] @ S_stage
            K[:, n:] += J[:, n:]
            sens.append(K)
        x_new = x + dt / 6 * (slopes[0] + 2 * slopes[1] + 2 * slopes[2] + slopes[3])
        Phi = self._I.copy()
        Phi[:n] = S + dt / 6 * (sens[0] + 2 * sens[1] + 2 * sens[2] + sens[3])
        self.Phi = Phi
        self.x = np.concatenate((x_new, self.x[n:, 0]))[:, None]
        P = Phi @ self.P @ Phi.T + self.Q * dt
        self.P = 0.5 * (P + P.T)
        self.x_prior, self.P_prior = self.x, self.P  # new arrays every step: no copies needed

    def update(self, z: FloatArray, HJacobian: Any, Hx: Any, R: Any = None,
               args: tuple[Any, ...] = (), hx_args: tuple[Any, ...] = (),
               residual: Any = np.subtract) -> None:
        """filterpy's ``update`` (same signature, same equations, Joseph form), without its
        per-call deep copies and with numpy's (not scipy's checked) inverse. The covariance
        is symmetrised every step; Joseph form keeps it positive semi-definite up to rounding,
        and every 10th step (or at once if a variance is not positive) eigenvalues are
        floored. ``tests/test_ekf.py`` checks it against the base class."""
        if R is None:
            R = self.R
        elif np.isscalar(R):
            R = np.eye(self.dim_z) * float(cast(float, R))
        H = HJacobian(self.x, *args)
        PHT = self.P @ H.T
        self.S = H @ PHT + R
        self.SI = np.linalg.inv(self.S)
        self.K = PHT @ self.SI
        self.y = residual(z, Hx(self.x, *hx_args))
        self.x = self.x + self.K @ self.y
        I_KH = self._I - self.K @ H
        P = I_KH @ self.P @ I_KH.T + self.K @ R @ self.K.T
        self.P = 0.5 * (P + P.T)
        self._updates += 1
        if self._updates % 10 == 0 or np.min(np.diag(self.P)) <= 0:
            self.P = spd(self.P)
        self._log_likelihood = self._likelihood = self._mahalanobis = None
        self.z = z
        self.x_post = self.x
        self.P_post = self.P

    def _jacobian(self, C: FloatArray, grad_free: FloatArray, x: FloatArray, w: FloatArray
                  ) -> FloatArray:
        """Jacobian of ``C(theta) s(x, w)`` with respect to ``(x, theta_free)``."""
        A, _, Cp = self._split(C)
        dx = A.copy()
        ps, pe = self._power_state, self._power_exp
        for j in range(len(ps)):
            dx[:, ps[j]] += Cp[:, j] * pe[j] * x[ps[j]] ** (pe[j] - 1)
        return np.hstack([dx, self._signals(x, w) @ grad_free])

    def hx(self, xa: FloatArray, w: FloatArray) -> FloatArray:
        """Predicted measurement (column)."""
        _, Cout = self._matrices_at(xa)
        return np.asarray(Cout @ self._signals(xa[:self.n, 0], w))[:, None]

    def h_jacobian(self, xa: FloatArray, w: FloatArray) -> FloatArray:
        """Measurement Jacobian with respect to the augmented state."""
        _, Cout = self._matrices_at(xa)
        return self._jacobian(Cout, self._out_free, xa[:self.n, 0], w)


def _floor_eigenvalues(P: FloatArray, floor: float = 1e-30) -> FloatArray:
    """``P`` (symmetric) with its eigenvalues raised to at least ``floor``."""
    values, vectors = np.linalg.eigh(P)
    return np.asarray((vectors * np.maximum(values, floor)) @ vectors.T)


def spd(P: FloatArray, floor: float = 1e-30) -> FloatArray:
    """Symmetric, positive definite (eigenvalues floored) copy of ``P``."""
    P = 0.5 * (P + P.T)
    try:
        np.linalg.cholesky(P)
        return P
    except np.linalg.LinAlgError:
        return _floor_eigenvalues(P, floor)


@dataclass
class AugmentedStateEstimator:
    """What the EKF and the UKF estimators share: their settings, the fitted attributes, the
    checks before a pass and the result after it.

    Parameters
    ----------
    spec : StateSpaceSpec, NonlinearModelSpec or Model
        The model (a nonlinear one through :mod:`hp115id.estimation.model_kalman`).
    free : sequence of str, optional
        Estimated parameters (default: every model parameter).
    start : mapping
        Start values by name (over the model file's).
    start_sd : mapping
        Prior sd of each free parameter (default 50 % of |start|, at least 0.1).
    measurement_sd : mapping
        Output -> noise sd (default: from second differences of the record).
    process_noise : mapping
        State -> process-noise density q (turbulence; covariance ``q^2 dt``); default 0.
    state_sd : mapping
        Prior sd of the initial states that are not measured (default 1 in the state's
        unit); a measured state starts at its first sample with the measurement's sd.
    parameter_noise : float
        Random-walk density on the parameters (default 0).
    hold : {"linear", "zoh"}
        Inputs between samples (``"zoh"`` for steps that change exactly at a sample).
    """

    spec: Any
    free: Sequence[str] | None = None
    start: Mapping[str, float] = field(default_factory=dict)
    start_sd: Mapping[str, float] = field(default_factory=dict)
    measurement_sd: Mapping[str, float] = field(default_factory=dict)
    process_noise: Mapping[str, float] = field(default_factory=dict)
    state_sd: Mapping[str, float] = field(default_factory=dict)
    parameter_noise: float = 0.0
    hold: str = "linear"
    progress: bool = False
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    history_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    innovations_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    outputs_: tuple[str, ...] = field(default=(), init=False)
    z_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    method: ClassVar[str] = ""

    def _prepare(self, record: pd.DataFrame) -> tuple[StateSpaceModel, list[str], FloatArray,
                                                      FloatArray, FloatArray, FloatArray,
                                                      list[int]]:
        """The model, the free names, the record's data and the start parameters."""
        model = StateSpaceModel.build(self.spec, record, "model")
        names = list(self.free) if self.free else list(model.parameters)
        unknown = [n for n in names if n not in model.parameters]
        if unknown:
            raise ParameterError(f"{self.method}: unknown parameter(s) {unknown} (the model "
                                 f"has {list(model.parameters)})")
        t, w, z = model.data(record, "record")
        theta = np.array([self.start.get(p, model.start.get(p, 0.0)) for p in model.parameters])
        return model, names, t, w, z, theta, [model.parameters.index(n) for n in names]

    def _store(self, model: Any, names: list[str], t: FloatArray,
               X: FloatArray, sd: FloatArray, P: FloatArray, pick: int,
               innovations: FloatArray, z: FloatArray) -> None:
        """The fitted attributes from the parameter histories ``X``, ``sd`` (k, N), the
        covariance ``P`` of the augmented state at the sample ``pick``."""
        n = len(model.states)
        self.params_ = dict(zip(names, X[:, pick].tolist(), strict=True))
        self.stderr_ = dict(zip(names, sd[:, pick].tolist(), strict=True))
        self.cov_ = pd.DataFrame(P[n:, n:], index=names, columns=names)
        self.history_ = pd.DataFrame({"time": t, **{nm: X[i] for i, nm in enumerate(names)},
                                      **{f"{nm}_sd": sd[i] for i, nm in enumerate(names)}})
        self.innovations_, self.outputs_, self.z_ = innovations, model.outputs, z

    def _extra(self) -> dict[str, Any]:
        return {"fit_is": "innovations"}

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (se: the filter's parameter sd; a filter has no
        coloured-residual correction, so se_corrected repeats it); ``fit`` is of the
        innovations."""
        params = {n: {"value": v, "se": self.stderr_[n], "se_corrected": self.stderr_[n]}
                  for n, v in self.params_.items()}
        fit = {}
        for i, o in enumerate(self.outputs_):
            v = self.innovations_[i]
            zc = self.z_[i] - self.z_[i].mean()
            fit[o] = {"rms": float(np.sqrt(np.mean(v**2))),
                      "r2": float(1 - np.sum(v**2) / np.sum(zc**2))}
        return EstimationResult(self.method, params, fit, self.cov_, True, 1, self._extra())


@dataclass
class ExtendedKalmanEstimator(AugmentedStateEstimator):
    """Parameter estimation by the augmented-state EKF on one record (the settings of
    :class:`AugmentedStateEstimator`, and):

    Parameters
    ----------
    smooth : bool
        Run the RTS smoother after the filter.
    kernel : {"compiled", "reference"}
        The filter pass as one numba-compiled loop (:mod:`hp115id.estimation.ekf_kernel`) or
        filterpy's step by step (the reference the tests compare it with, to 1e-9).
    """

    smooth: bool = False
    kernel: str = "compiled"
    method: ClassVar[str] = "ekf"

    def fit(self, record: pd.DataFrame) -> ExtendedKalmanEstimator:
        """Filter the record; the estimates are the final (or smoothed initial) values."""
        model, names, t, w, z, theta, free = self._prepare(record)
        ekf, xs, Ps, xp, Pp, Phis, innovations, *variance_rows = self._filter(
            model, names, theta, free, t, w, z)
        n = len(model.states)
        if not np.all(np.isfinite(ekf.x)):
            raise ParameterError("ekf: the filter diverged; give better start values or "
                                 "smaller start_sd")
        states = np.array([np.ravel(x) for x in xs]) if isinstance(xs, list) else xs  # (N, na)
        if self.smooth:
            smoothed = _rts(list(states), list(np.asarray(Ps)), [np.ravel(x) for x in xp],
                            list(Pp), list(Phis))
            states, Ps = np.array(smoothed[0]), np.array(smoothed[1])
            variances = np.diagonal(Ps, axis1=1, axis2=2)
        elif variance_rows:  # the compiled pass keeps the variances and the last covariance
            variances = variance_rows[0]
        else:
            variances = np.diagonal(np.asarray(Ps), axis1=1, axis2=2)
        X = states[:, n:].T  # (k, N)
        sd = np.sqrt(variances[:, n:]).T
        pick = 0 if self.smooth else -1
        self._store(model, names, t, X, sd, Ps[pick], pick, innovations, z)
        return self

    def _filter(self, model: StateSpaceModel, names: list[str], theta: FloatArray,
                free: list[int], t: FloatArray, w: FloatArray, z: FloatArray
                ) -> tuple[Any, ...]:
        """One pass of the filter over the record (stored for the smoother)."""
        ekf = AugmentedStateEKF(model, free, theta)
        self._initialise(ekf, model, names, theta, free, z)
        if check_kernel(self.kernel, "ekf") == "compiled":
            return self._filter_compiled(ekf, t, w, z)
        N = len(t)
        xs, Ps, xp, Pp, Phis = [], [], [], [], []
        innovations = np.zeros((len(model.outputs), N))
        for k in tqdm(range(N), desc="ekf", unit="sample", leave=False,
                      disable=not self.progress):
            if k > 0:
                ekf.predict((w[:, k - 1], w[:, k - 1] if self.hold == "zoh" else w[:, k],
                             t[k] - t[k - 1]))
            if self.smooth:
                xp.append(ekf.x)
                Pp.append(ekf.P)
                Phis.append(ekf.Phi)
            ekf.update(z[:, k:k + 1], ekf.h_jacobian, ekf.hx, args=(w[:, k],),
                       hx_args=(w[:, k],))
            innovations[:, k] = ekf.y[:, 0]
            xs.append(ekf.x)
            Ps.append(ekf.P)
        return ekf, xs, Ps, xp, Pp, Phis, innovations

    def _filter_compiled(self, ekf: AugmentedStateEKF, t: FloatArray, w: FloatArray,
                         z: FloatArray) -> tuple[Any, ...]:
        """The same pass by :func:`~hp115id.estimation.ekf_kernel.ekf_pass_kernel`."""
        from hp115id.estimation.ekf_kernel import ekf_pass, sparse_gradients

        na, count = ekf.dim_x, len(t)
        ny = z.shape[0]
        kept = count if self.smooth else 0
        xs, variances = np.empty((count, na)), np.empty((count, na))
        Ps = np.empty((count if self.smooth else 1, na, na))  # all for the smoother, or the last
        xp, Pp, Phis = np.empty((kept, na)), np.empty((kept, na, na)), np.empty((kept, na, na))
        innovations = np.empty((count, ny))

        c = kernel_array
        x, P = c(ekf.x[:, 0]).copy(), c(ekf.P).copy()
        ny_, ns = ekf._shape_out
        eq = sparse_gradients(ekf._eq_grad_free.reshape(-1, ekf.n, ns))
        out = sparse_gradients(ekf._out_grad_free.reshape(-1, ny_, ns))
        args = (c(ekf.Q), c(ekf.R), c(t), c(w.T), c(z.T), ekf.n, c(ekf._eq_base), *eq,
                c(ekf._out_base), *out, c(ekf._power_state, np.int64), c(ekf._power_exp),
                self.hold == "zoh", self.smooth)
        ekf_pass(x, P, *args, 0, xs, variances, Ps, xp, Pp, Phis, innovations)
        ekf.x, ekf.P = xs[-1][:, None], Ps[-1]
        if not self.smooth:
            return ekf, xs, Ps, [], [], [], innovations.T, variances
        return ekf, xs, Ps, xp, Pp, Phis, innovations.T, variances

    def _initialise(self, ekf: AugmentedStateEKF, model: StateSpaceModel, names: list[str],
                    theta: FloatArray, free: list[int], z: FloatArray) -> None:
        start = filter_start(model, names, theta, free, z, self)
        ekf.x, ekf.P, ekf.Q, ekf.R = start.x[:, None], start.P, start.Q, start.R

    def _extra(self) -> dict[str, Any]:
        return {"smoothed": self.smooth, "fit_is": "innovations"}


@dataclass(frozen=True)
class FilterStart:
    """A Kalman filter's start on the augmented state: ``x`` (na,), ``P`` (na, na), process
    noise density squared ``Q`` (na, na) and measurement covariance ``R``."""

    x: FloatArray
    P: FloatArray
    Q: FloatArray
    R: FloatArray


def filter_start(model: Any, names: list[str], theta: FloatArray,
                 free: list[int], z: FloatArray, settings: Any,
                 initial: Mapping[str, float] | None = None) -> FilterStart:
    """The start of the EKF and the UKF: a state ``initial`` gives (a nonlinear model's
    ``initial``) there, else a measured state at its first sample, both with the
    measurement's variance when measured, others at 0; unmeasured ones with ``state_sd``; the
    parameters at ``theta`` with ``start_sd`` (default 50 % of |start|, at least 0.1); ``R``
    from ``measurement_sd`` or the record's second differences (``z`` (n_out, N)).
    ``settings`` is the estimator (its noise fields)."""
    initial = initial or {}
    n = len(model.states)
    sd_meas = white_noise_sd(z)
    for i, o in enumerate(model.outputs):
        sd_meas[i] = settings.measurement_sd.get(o, sd_meas[i])
    if np.any(sd_meas <= 0):
        raise ParameterError("a measurement has zero noise; give measurement_sd")
    x0 = np.zeros(n)
    p0 = np.array([settings.state_sd.get(s, 1.0) ** 2 for s in model.states])
    for i, s in enumerate(model.states):
        if s in model.outputs:
            j = model.outputs.index(s)
            x0[i], p0[i] = z[j, 0], sd_meas[j] ** 2
        if s in initial:
            x0[i] = initial[s]
    prior = [settings.start_sd.get(nm, max(0.5 * abs(theta[j]), 0.1))
             for nm, j in zip(names, free, strict=True)]
    q = [settings.process_noise.get(s, 0.0) for s in model.states]
    Q = np.diag(np.square(np.concatenate([q, np.full(len(free), settings.parameter_noise)])))
    return FilterStart(np.concatenate([x0, theta[free]]),
                       np.diag(np.concatenate([p0, np.square(prior)])), Q, np.diag(sd_meas**2))


def _rts(xs: list[FloatArray], Ps: list[FloatArray], xp: list[FloatArray],
         Pp: list[FloatArray], Phis: list[FloatArray]) -> tuple[list[FloatArray],
                                                                 list[FloatArray]]:
    """Rauch-Tung-Striebel smoother on the stored filter pass."""
    xs_s, Ps_s = list(xs), list(Ps)
    for k in range(len(xs) - 2, -1, -1):
        # G = P_k Phi^T Pp^-1, by least squares: Pp grows ill-conditioned as the parameters
        # become known and correlated.
        G = np.linalg.lstsq(Pp[k + 1], Phis[k + 1] @ Ps[k], rcond=1e-13)[0].T
        xs_s[k] = xs[k] + G @ (xs_s[k + 1] - xp[k + 1])
        Ps_s[k] = spd(Ps[k] + G @ (Ps_s[k + 1] - Pp[k + 1]) @ G.T)
    return xs_s, Ps_s
