"""Unscented Kalman filter with the unknown parameters as augmented states (FVSysID chapter
7; filterpy 2.0's :class:`~filterpy.kalman.UnscentedKalmanFilter`), on the same model
description and with the same start and noise settings as the EKF
(:func:`~hp115id.estimation.ekf.filter_start`).

The sigma points (:class:`~filterpy.kalman.MerweScaledSigmaPoints`, ``alpha = 1, beta = 2,
kappa = 0``: points at ``+- sqrt(L)`` sd, no negative weights on the mean) are propagated
through the model by RK4 over each sample, all at once (:meth:`AugmentedStateUKF.
compute_process_sigmas` and the cross covariance are computed for all sigma points at once;
filterpy's ``predict`` and ``update`` are used as they are, with the sigma points' outputs
computed together and the covariance kept symmetric positive definite after each update).
No Jacobians: the UKF captures the product of parameters and states (the bilinear terms that
the EKF linearises) to second order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pandas as pd
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.errors import ParameterError
from hp115id.estimation.ekf import AugmentedStateEstimator, filter_start, spd
from hp115id.estimation.state_space import StateSpaceModel

FloatArray = NDArray[np.float64]


class _SigmaPoints(MerweScaledSigmaPoints):
    """filterpy's Merwe points, the ``2 n`` of them formed at once (filterpy forms them one
    by one in a Python loop, and takes scipy's Cholesky: the same LAPACK factor, with more
    checks around it; the points are the same)."""

    def sigma_points(self, x: Any, P: Any) -> FloatArray:
        x, P = np.asarray(x, dtype=float).ravel(), np.atleast_2d(P)
        n = self.n
        if x.size != n:
            raise ValueError(f"expected size(x) {n}, but size is {x.size}")
        lambda_ = self.alpha**2 * (n + self.kappa) - n
        U = np.linalg.cholesky((lambda_ + n) * P).T  # the upper factor, as filterpy's
        return np.vstack([x[None], x[None] + U, x[None] - U])


class AugmentedStateUKF(UnscentedKalmanFilter):
    """filterpy's UKF on ``(x, theta_free)`` of a state-space model.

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
        points = _SigmaPoints(n + k, alpha=1.0, beta=2.0, kappa=0.0)
        super().__init__(dim_x=n + k, dim_z=len(model.outputs), dt=1.0, hx=self._hx,
                         fx=self._fx, points=points)
        self.model, self.n = model, n
        self._eq_base, self._eq_grad, self._out_base, self._out_grad = model.with_fixed(
            theta, free)
        self._powers = model.powers

    def _signals(self, x: FloatArray, w: FloatArray) -> FloatArray:
        """Signals (S, ns) of states ``x`` (S, n) with inputs ``w`` (m + 1,)."""
        n, m = x.shape[1], len(w)
        out = np.empty((x.shape[0], n + m + len(self._powers)))
        out[:, :n] = x
        out[:, n:n + m] = w
        for j, (i, power) in enumerate(self._powers):
            out[:, n + m + j] = x[:, i] ** power
        return out

    def _fx(self, sigma: FloatArray, dt: float, w0: FloatArray, w1: FloatArray) -> FloatArray:
        return self.propagate(sigma[None], dt, w0, w1)[0]

    def propagate(self, sigmas: FloatArray, dt: float, w0: FloatArray, w1: FloatArray
                  ) -> FloatArray:
        """RK4 over one sample for every sigma point (S, L) at once; inputs linear."""
        n = self.n
        theta = sigmas[:, n:]
        Ceq = self._eq_base + np.tensordot(theta, self._eq_grad, 1)  # (S, n, ns)
        wm = 0.5 * (w0 + w1)

        def f(x: FloatArray, w: FloatArray) -> FloatArray:
            return np.matmul(Ceq, self._signals(x, w)[:, :, None])[:, :, 0]

        x = sigmas[:, :n]
        k1 = f(x, w0)
        k2 = f(x + 0.5 * dt * k1, wm)
        k3 = f(x + 0.5 * dt * k2, wm)
        k4 = f(x + dt * k3, w1)
        return np.hstack([x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), theta])

    def _hx(self, sigma: FloatArray, w: FloatArray) -> FloatArray:
        return self.measure(sigma[None], w)[0]

    def measure(self, sigmas: FloatArray, w: FloatArray) -> FloatArray:
        """The outputs (S, n_out) of every sigma point (S, L) at once."""
        Cout = self._out_base + np.tensordot(sigmas[:, self.n:], self._out_grad, 1)
        return np.matmul(Cout, self._signals(sigmas[:, :self.n], w)[:, :, None])[:, :, 0]

    def compute_process_sigmas(self, dt: float, fx: Any = None, **fx_args: Any) -> None:
        """filterpy's, with all sigma points propagated in one call."""
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = self.propagate(sigmas, dt, fx_args["w0"], fx_args["w1"])

    def cross_variance(self, x: FloatArray, z: FloatArray, sigmas_f: FloatArray,
                       sigmas_h: FloatArray) -> FloatArray:
        """filterpy's ``sum_i Wc_i (sigma_f,i - x)(sigma_h,i - z)'`` as one matrix product
        (filterpy sums the outer products in a Python loop)."""
        return np.asarray(((sigmas_f - x).T * self.Wc) @ (sigmas_h - z))

    def update(self, z: Any, R: Any = None, UT: Any = None, hx: Any = None,
               **hx_args: Any) -> None:
        """filterpy's update with the sigma points' outputs computed together (filterpy asks
        for them one by one, in order), then the covariance made symmetric positive
        definite."""
        rows = iter(self.measure(self.sigmas_f, hx_args["w"]))
        super().update(z, R, UT, lambda sigma, **_: next(rows), **hx_args)
        self.P = spd(self.P)


@dataclass
class UnscentedKalmanEstimator(AugmentedStateEstimator):
    """Parameter estimation by the augmented-state UKF on one record, with the settings of
    :class:`~hp115id.estimation.ekf.AugmentedStateEstimator` (those of the EKF)."""

    method: ClassVar[str] = "ukf"

    def fit(self, record: pd.DataFrame) -> UnscentedKalmanEstimator:
        """Filter the record; the estimates are the final values."""
        model, names, t, w, z, theta, free = self._prepare(record)
        ukf = AugmentedStateUKF(model, free, theta)
        begin = filter_start(model, names, theta, free, z, self)
        ukf.x, ukf.P, ukf.R = begin.x.copy(), begin.P.copy(), begin.R
        N, n = len(t), len(model.states)
        states, variances = np.empty((N, len(begin.x))), np.empty((N, len(begin.x)))
        innovations = np.empty((len(model.outputs), N))
        for k in tqdm(range(N), desc="ukf", unit="sample", leave=False,
                      disable=not self.progress):
            if k > 0:
                dt = float(t[k] - t[k - 1])
                ukf.Q = begin.Q * dt
                ukf.predict(dt=dt, w0=w[:, k - 1],
                            w1=w[:, k - 1] if self.hold == "zoh" else w[:, k])
            ukf.update(z[:, k], w=w[:, k])
            if not np.all(np.isfinite(ukf.x)):
                raise ParameterError("ukf: the filter diverged; give better start values or "
                                     "smaller start_sd")
            innovations[:, k] = ukf.y
            states[k], variances[k] = ukf.x, np.diag(ukf.P)
        self._store(model, names, t, states[:, n:].T, np.sqrt(variances[:, n:]).T, ukf.P, -1,
                    innovations, z)
        return self

    def _extra(self) -> dict[str, Any]:
        return {"fit_is": "innovations", "sigma_points": "Merwe, alpha 1"}
