"""Recursive (real-time) estimation: recursive least squares (FVSysID chapter 7, SIDPAC's
``rlesq``) on the equation-error regressors, and SIDPAC's recursive Fourier-transform
regression (``rtpid``: the transforms updated sample by sample, the regression re-solved).

Both report parameter histories with their standard deviations over time
(:class:`RecursiveHistory`); with no forgetting, their last values are the batch estimates
(least squares exactly, up to the vanishing prior; the Fourier regression to the accuracy of
its running weights).

Recursive least squares per output ``y_k = phi_k^T theta + e_k``::

    K_k = P_(k-1) phi_k / (lambda + phi_k^T P_(k-1) phi_k)
    theta_k = theta_(k-1) + K_k (y_k - phi_k^T theta_(k-1))
    P_k = (P_(k-1) - K_k phi_k^T P_(k-1)) / lambda

and the least-squares cost itself recursively, ``J_k = lambda J_(k-1) + eps_k^2 / (1 +
phi_k^T P_(k-1) phi_k / lambda)`` (exact), so ``sd_k = sqrt(diag(P_k) J_k / (k - p))`` is the
batch standard error of the data so far.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.aircraft import FlightCondition
from hp115id.errors import ParameterError
from hp115id.estimation.colored import colored_covariance
from hp115id.estimation.equation_error import EquationError
from hp115id.estimation.fourier import (
    FrequencyCovariance,
    end_correction,
    frequency_covariance,
    residual_covariance,
)
from hp115id.estimation.fourier_regression import (
    EquationSet,
    FourierRegression,
    Regression,
    SpectralFit,
    WeightedFit,
    band_dict,
    frequency_result,
    noise_shape,
    solve_weighted,
)
from hp115id.estimation.paper_equation_error import paper_regression, to_paper
from hp115id.estimation.result import EstimationResult

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RecursiveHistory:
    """Parameter estimates and their sd over time.

    Attributes
    ----------
    time_s : ndarray
        The update times.
    values, sd : ndarray
        (len(time_s), p) each.
    names : tuple of str
        The parameters.
    """

    time_s: FloatArray
    values: FloatArray
    sd: FloatArray
    names: tuple[str, ...]

    def to_frame(self) -> pd.DataFrame:
        """``time`` then ``NAME`` and ``NAME_sd`` per parameter (the EKF's layout)."""
        return pd.DataFrame({"time": self.time_s,
                             **{n: self.values[:, i] for i, n in enumerate(self.names)},
                             **{f"{n}_sd": self.sd[:, i] for i, n in enumerate(self.names)}})


def rls(Phi: FloatArray, y: FloatArray, forgetting: float = 1.0, prior_sd: float = 1e4
        ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Recursive least squares over the rows of ``Phi`` (N, p): estimates (N, p), their
    covariance (N, p, p) and a-priori residuals (N,). The prior is ``theta = 0`` with sd
    ``prior_sd`` times the regressors' first nonzero size (negligible beside the data)."""
    N, p = Phi.shape
    scale = np.array([np.abs(col[np.nonzero(col)[0][0]]) if np.any(col) else 1.0
                      for col in Phi.T])
    P = np.diag((prior_sd / scale) ** 2)
    theta = np.zeros(p)
    cost = 0.0
    values, covs, eps = np.empty((N, p)), np.empty((N, p, p)), np.empty(N)
    for k in range(N):
        phi = Phi[k]
        Pphi = P @ phi
        denom = forgetting + phi @ Pphi
        gain = Pphi / denom
        e = y[k] - phi @ theta
        theta = theta + gain * e
        P = (P - np.outer(gain, Pphi)) / forgetting
        P = 0.5 * (P + P.T)
        cost = forgetting * cost + e * e * forgetting / denom
        values[k], eps[k] = theta, e
        covs[k] = P * (cost / (k + 1 - p) if k + 1 > p else np.nan)
    return values, covs, eps


@dataclass(frozen=True)
class _OutputRun:
    """Recursive least squares on one output: its regressors, estimates over time (N, p)
    and their covariance (N, p, p)."""

    output: str
    names: list[str]
    Phi: FloatArray
    y: FloatArray
    theta: FloatArray
    cov: FloatArray

    @property
    def residuals(self) -> FloatArray:
        return np.asarray(self.y - self.Phi @ self.theta[-1])


def _run_outputs(record: pd.DataFrame, models: Mapping[str, Mapping[str, str]],
                 forgetting: float) -> list[_OutputRun]:
    if not 0.9 <= forgetting <= 1.0:
        raise ParameterError(f"rls: forgetting must be in [0.9, 1], got {forgetting}")
    runs = []
    for output, terms in models.items():
        if output not in record:
            raise ParameterError(f"rls: output {output!r} is not in the record "
                                 f"(channels: {list(record.columns)})")
        Phi, names = EquationError._regressors(record, terms)
        y = record[output].to_numpy(dtype=float)
        theta, cov, _ = rls(Phi, y, forgetting)
        runs.append(_OutputRun(output, names, Phi, y, theta, cov))
    return runs


def _fit_statistics(runs: list[_OutputRun]) -> dict[str, dict[str, float]]:
    fit = {}
    for run in runs:
        v = run.residuals
        fit[run.output] = {"rms": float(np.sqrt(np.mean(v**2))),
                           "r2": float(1 - np.sum(v**2) / np.sum((run.y - run.y.mean()) ** 2))}
    return fit


@dataclass
class RecursiveLeastSquares:
    """Recursive least squares on the regressors of :class:`EquationError` models.

    Parameters
    ----------
    models : mapping
        Output -> parameter -> regressor (as ``[estimate.ee.models]``).
    forgetting : float
        Forgetting factor lambda (1: none; 0.99 forgets with a time constant of 100 samples).
    """

    models: Mapping[str, Mapping[str, str]]
    forgetting: float = 1.0
    params_: dict[str, float] = field(default_factory=dict, init=False)
    history_: RecursiveHistory | None = field(default=None, init=False)
    result_: EstimationResult | None = field(default=None, init=False)

    def fit(self, record: pd.DataFrame) -> RecursiveLeastSquares:
        """Run over the record; returns ``self``."""
        t = record["time"].to_numpy(dtype=float)
        runs = _run_outputs(record, self.models, self.forgetting)
        params, blocks = {}, []
        for run in runs:
            sd = np.sqrt(np.diag(run.cov[-1]))
            corrected = np.sqrt(np.diag(colored_covariance(run.Phi, run.residuals)))
            for i, n in enumerate(run.names):
                params[n] = {"value": float(run.theta[-1, i]), "se": float(sd[i]),
                             "se_corrected": float(corrected[i])}
            blocks.append(pd.DataFrame(run.cov[-1], index=run.names, columns=run.names))
        names = [n for run in runs for n in run.names]
        self.history_ = RecursiveHistory(
            t, np.hstack([r.theta for r in runs]),
            np.hstack([np.sqrt(np.diagonal(r.cov, axis1=1, axis2=2)) for r in runs]),
            tuple(names))
        self.params_ = {n: p["value"] for n, p in params.items()}
        covariance = pd.concat(blocks).reindex(columns=names).fillna(0.0)
        self.result_ = EstimationResult("rls", params, _fit_statistics(runs), covariance,
                                        True, len(t), {
                                            "forgetting": self.forgetting,
                                            "history": self.history_.to_frame().to_dict(
                                                orient="list")})
        return self

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult`: the last estimates (se: the recursion's;
        se_corrected: for coloured residuals on the whole record), ``extra["history"]`` the
        histories."""
        assert self.result_ is not None
        return self.result_


def recursive_paper_equation_error(record: pd.DataFrame, fc: FlightCondition,
                                   forgetting: float = 1.0, window_s: float = 1.0,
                                   every_s: float = 0.5) -> EstimationResult:
    """Recursive least squares on the regression of the paper's equation error
    (:func:`~hp115id.estimation.paper_equation_error.paper_regression`: smoothed states and
    derivatives), reported in the paper's derivatives; the history every ``every_s``."""
    from scipy.linalg import block_diag

    frame, rows = paper_regression(record, fc, window_s)
    runs = _run_outputs(frame, rows, forgetting)
    t = frame["time"].to_numpy(dtype=float)
    order = [n for run in runs for n in run.names]
    dimensional = {n: float(v) for n, v in zip(order, np.concatenate(
        [r.theta[-1] for r in runs]), strict=True)}
    final_cov = block_diag(*[r.cov[-1] for r in runs])
    corrected = block_diag(*[colored_covariance(r.Phi, r.residuals) for r in runs])
    names, values, (cov, cov_c) = to_paper(fc, dimensional, [final_cov, corrected])
    step = max(1, round(every_s / float(np.median(np.diff(t)))))
    picks = [k for k in range(0, len(t), step)
             if k + 1 > max(len(r.names) for r in runs)] + [len(t) - 1]
    hist_values, hist_sd = [], []
    for k in picks:
        at = dict(zip(order, np.concatenate([r.theta[k] for r in runs]), strict=True))
        _, v, (c,) = to_paper(fc, at, [block_diag(*[r.cov[k] for r in runs])])
        hist_values.append(v)
        hist_sd.append(np.sqrt(np.maximum(np.diag(c), 0.0)))
    history = RecursiveHistory(t[picks], np.array(hist_values), np.array(hist_sd), tuple(names))
    params = {n: {"value": float(values[i]), "se": float(np.sqrt(cov[i, i])),
                  "se_corrected": float(np.sqrt(cov_c[i, i]))} for i, n in enumerate(names)}
    return EstimationResult("rls", params, _fit_statistics(runs),
                            pd.DataFrame(cov, index=names, columns=names), True, len(t),
                            {"model": "paper", "forgetting": forgetting,
                             "history": history.to_frame().to_dict(orient="list")})


@dataclass
class RecursiveFourierRegression:
    """SIDPAC's recursive Fourier-transform regression on a state-space model.

    The finite Fourier transforms of every signal are updated with each sample (one complex
    multiply-add per signal and frequency); every ``update_s`` from ``start_s`` on the
    regression of :class:`FourierRegression` is solved on the transforms so far, once, with
    the weights of the previous solution (so the recursion never revisits old data).

    Parameters
    ----------
    regression : FourierRegression
        Model, free parameters, band.
    update_s : float
        Interval between solutions (s).
    start_s : float
        First solution after this much record (s).
    """

    regression: FourierRegression
    update_s: float = 0.1
    start_s: float = 2.0
    progress: bool = False
    history_: RecursiveHistory | None = field(default=None, init=False)
    result_: EstimationResult | None = field(default=None, init=False)

    def fit(self, record: pd.DataFrame) -> RecursiveFourierRegression:
        """Run over the record; returns ``self``."""
        eqs = self.regression.equations(record)
        f = eqs.band.frequencies_hz
        N = eqs.signals.shape[1]
        step = max(1, round(self.update_s / eqs.dt))
        first = max(round(self.start_s / eqs.dt), 2 * len(eqs.parameters))
        if first >= N:
            raise ParameterError(f"rftr: start_s {self.start_s:g} s is beyond the record "
                                 f"({(N - 1) * eqs.dt:g} s)")
        updates = list(range(first, N, step))
        if updates[-1] != N - 1:
            updates.append(N - 1)
        times, values, sds = [], [], []
        running = _RunningTransform(eqs, f)
        fitted: WeightedFit | None = None
        for k in tqdm(updates, desc="rftr", unit="update", leave=False,
                      disable=not self.progress):
            reg = running.advance_to(k)
            fitted = _one_step(reg, fitted)
            cov = frequency_covariance(fitted.scaled(reg.regressors), fitted.S, reg.omega)
            times.append(k * eqs.dt)
            values.append(fitted.theta)
            sds.append(np.sqrt(np.diag(cov.sandwich)))
        assert fitted is not None
        t0 = float(record["time"].iloc[0])
        self.history_ = RecursiveHistory(t0 + np.array(times), np.array(values),
                                         np.array(sds), eqs.parameters)
        batch = _final_result(self.regression, eqs, reg, fitted, cov)
        batch.extra["history"] = self.history_.to_frame().to_dict(orient="list")
        batch.extra["update_s"] = step * eqs.dt
        self.result_ = batch
        return self

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult`: the last estimates, ``extra["history"]``."""
        assert self.result_ is not None
        return self.result_


class _RunningTransform:
    """Transforms of a growing prefix of the record, updated sample by sample."""

    def __init__(self, eqs: EquationSet, frequencies_hz: FloatArray) -> None:
        self.eqs, self.f = eqs, frequencies_hz
        self.k = -1
        self.sums = np.zeros((eqs.signals.shape[0] + eqs.measured.shape[0], len(frequencies_hz)),
                             dtype=complex)
        self.data = np.vstack([eqs.signals, eqs.measured])
        self.omega_sum = np.zeros((2 * len(frequencies_hz),) * 2)

    def _column(self, k: int) -> FloatArray:
        phase = 2 * np.pi * self.f * k * self.eqs.dt
        return np.concatenate([np.cos(phase), -np.sin(phase)])

    def advance_to(self, k: int) -> Regression:
        dt = self.eqs.dt
        new = np.arange(self.k + 1, k + 1)
        rot = np.exp(-2j * np.pi * np.outer(new * dt, self.f))  # (len(new), M)
        self.sums += dt * (self.data[:, new] @ rot)
        cols = np.stack([self._column(int(i)) for i in new], axis=1)
        self.omega_sum += dt * dt * (cols @ cols.T)
        self.k = k
        last = rot[-1] if len(new) else np.exp(-2j * np.pi * self.f * k * dt)
        half = 0.5 * dt * (self.data[:, :1] + self.data[:, k:k + 1] * last)
        S_all = self.sums - half + end_correction(self.data[:, :k + 1], dt, self.f)
        n_sig = self.eqs.signals.shape[0]
        rows = list(self.eqs.held_rows)
        if rows:  # held inputs: the samples before k, each over its interval
            jw = 2j * np.pi * self.f
            S_all[rows] = (self.sums[rows] - dt * self.data[rows, k:k + 1] * last) \
                * (1 - np.exp(-jw * dt)) / (jw * dt)
        c0, ck = self._column(0), self._column(k)
        omega = self.omega_sum - 0.75 * dt * dt * (np.outer(c0, c0) + np.outer(ck, ck))
        x = self.eqs.states
        end = np.asarray(x[:, k:k + 1] * last - x[:, :1], dtype=np.complex128)
        return self.eqs.regression(S_all[:n_sig], end, S_all[n_sig:], omega)


def _one_step(reg: Regression, previous: WeightedFit | None) -> WeightedFit:
    """One reweighted solution with the previous solution's weights."""
    E, twoM = reg.target.shape
    if previous is None:
        shape = np.ones((E, twoM))
        S = np.diag(np.mean(reg.target**2, axis=1) / np.trace(reg.omega) + 1e-300)
    else:
        shape, S = previous.shape, previous.S
    theta, _ = solve_weighted(reg.target / shape, reg.regressors / shape[:, :, None],
                              np.linalg.inv(S))
    residuals = reg.target - reg.regressors @ theta
    shape = noise_shape(residuals, reg.frequencies_hz)
    S = residual_covariance(residuals / shape, reg.omega, len(theta))
    S = S + 1e-12 * np.eye(E) * np.trace(S) / E
    return WeightedFit(theta, S, shape, 1)


def _final_result(ftr: FourierRegression, eqs: EquationSet, reg: Regression,
                  fitted: WeightedFit, cov: FrequencyCovariance) -> EstimationResult:
    names = list(reg.parameters)
    spectral = SpectralFit(reg.equations, reg.frequencies_hz, reg.target,
                           reg.regressors @ fitted.theta)
    return frequency_result(
        "rftr", spectral, dict(zip(names, fitted.theta.tolist(), strict=True)),
        dict(zip(names, np.sqrt(np.diag(cov.conventional)).tolist(), strict=True)),
        dict(zip(names, np.sqrt(np.diag(cov.sandwich)).tolist(), strict=True)),
        pd.DataFrame(cov.sandwich, index=names, columns=names), fitted.S, 1,
        {"fixed": eqs.fixed, "band_hz": band_dict(ftr.band)})
