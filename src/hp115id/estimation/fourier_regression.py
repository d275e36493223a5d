"""Fourier-transform regression (SIDPAC's ``fdlr``/example 7.1: equation error in the
frequency domain) on a state-space model from a pipeline file.

Every state must be a measured channel of the record. Each state equation
``x_i' = sum_s Ceq_is(theta) s(t)`` becomes, transformed over the band (:mod:`.fourier`),

    j w X_i(f) + x_i(T) exp(-j w T) - x_i(0) = sum_s Ceq_is(theta) S_s(f),

with ``S_s`` the transforms of the measured signals (states, inputs, the constant, powers of
states: the regression is linear in the parameters, so the HP 115's cubic terms are estimated
as easily as the linear ones). Outputs that are not states (``ay``) add their measurement
equations ``Z_o(f) = sum_s Cout_os(theta) S_s(f)``. No numerical differentiation: the
derivative is ``j w X``. The equations are weighted by the inverse of their residual
covariance (estimated, iterated to a fixed point), and the covariance is reported both
conventional and corrected for correlated neighbouring frequencies
(:func:`~hp115id.estimation.fourier.frequency_covariance`).

:meth:`FourierRegression.regression` returns the complex regression itself, which the
recursive form (:mod:`hp115id.estimation.recursive`) updates sample by sample.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.estimation.fourier import (
    FrequencyBand,
    end_terms,
    fourier_transform,
    frequency_covariance,
    held_transform,
    residual_covariance,
    stack,
    transform_rows,
    uniform_step,
)
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.state_space import StateSpaceModel, StateSpaceSpec

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class Regression:
    """The regression ``target_e = sum_k theta_k regressors_ek`` of every equation ``e``.

    Attributes
    ----------
    equations : tuple of str
        ``"d<state>/dt"`` or ``"<output>"``.
    parameters : tuple of str
        The estimated parameters.
    target, regressors : ndarray
        Stacked real and imaginary parts: (E, 2M) and (E, 2M, p).
    omega : ndarray
        Covariance (2M, 2M) of the stacked transform of unit white noise.
    frequencies_hz : ndarray
        The band.
    """

    equations: tuple[str, ...]
    parameters: tuple[str, ...]
    target: FloatArray
    regressors: FloatArray
    omega: FloatArray
    frequencies_hz: FloatArray


@dataclass(frozen=True)
class EquationSet:
    """A record's equations before they are transformed (:meth:`FourierRegression.equations`):
    the signals, states and measured outputs in time, and each kept equation's fixed part
    ``base`` (E, n_sig) and parameter part ``grad`` (E, p, n_sig). The recursive form
    transforms growing prefixes of the record and calls :meth:`regression` on them."""

    equations: tuple[str, ...]
    parameters: tuple[str, ...]
    dt: float
    signals: FloatArray
    states: FloatArray
    measured: FloatArray
    n_states: int
    base: FloatArray
    grad: FloatArray
    rows: list[int]
    band: FrequencyBand
    held_rows: tuple[int, ...] = ()
    fixed: dict[str, float] = field(default_factory=dict)

    def regression(self, S: ComplexArray, end: ComplexArray, Z: ComplexArray,
                   omega: FloatArray) -> Regression:
        """The regression from the transforms of the signals ``S`` (n_sig, M), the states'
        end terms (n, M), the measured outputs ``Z`` and the noise covariance ``omega``."""
        f = self.band.frequencies_hz
        lhs = np.concatenate([2j * np.pi * f * S[:self.n_states] + end, Z])[self.rows]
        target = lhs - self.base @ S
        regress = np.einsum("eks,sm->ekm", self.grad, S)
        return Regression(self.equations, self.parameters, stack(target),
                          np.moveaxis(stack(regress), 1, 2), omega, f)


def _measured_states(model: StateSpaceModel, record: pd.DataFrame) -> FloatArray:
    """States (n, N) from the record's channels of the same names."""
    missing = [s for s in model.states if s not in record]
    if missing:
        raise ParameterError(f"Fourier-transform regression needs every state measured: "
                             f"state(s) {missing} are not channels of the record (channels: "
                             f"{list(record.columns)})")
    x = np.stack([record[s].to_numpy(dtype=float) for s in model.states])
    return x - x[:, :1] if model.perturbation == "first" else x


def live_parameters(model: StateSpaceModel, signals: FloatArray) -> list[int]:
    """Indices of the parameters that multiply a signal that is not zero throughout the record
    (``signals`` (n_sig, N)): a control that never moves says nothing of its derivatives."""
    live = np.any(signals != 0, axis=1)
    grads = np.concatenate([model.eq_grad, model.out_grad], axis=1)  # (P, rows, n_sig)
    return [k for k in range(len(model.parameters)) if np.any(grads[k][:, live])]


def held_rows(model: StateSpaceModel, hold: str) -> tuple[int, ...]:
    """The rows of the model's signals that are inputs, when they are held between samples."""
    if hold not in ("linear", "zoh"):
        raise ParameterError(f"hold must be 'linear' or 'zoh', got {hold!r}")
    n = len(model.states)
    return tuple(range(n, n + len(model.inputs))) if hold == "zoh" else ()


def check_identifiable(reg: Regression, tol: float = 1e-10) -> None:
    """A clear error when the regressors of some parameters are linearly dependent over the
    band (two constants in one equation, say ``CY_0`` and ``bias_ay`` when only the ``ay``
    equation holds them), naming the parameters of each dependence."""
    J = reg.regressors.reshape(-1, len(reg.parameters))
    norms = np.linalg.norm(J, axis=0)
    dead = [reg.parameters[k] for k in np.flatnonzero(norms == 0)]
    if dead:
        raise ParameterError(f"ftr: parameter(s) {dead} multiply nothing over the band; "
                             f"leave them out of free")
    values, vectors = np.linalg.eigh((J / norms).T @ (J / norms))
    groups = [[reg.parameters[k] for k in np.flatnonzero(np.abs(vectors[:, i]) > 0.1)]
              for i in np.flatnonzero(values < tol * values.max())]
    if groups:
        raise ParameterError(f"ftr: the regressors of {' and of '.join(map(str, groups))} are "
                             f"linearly dependent in the equations used "
                             f"{list(reg.equations)}: hold one of each group at its start "
                             f"value (leave it out of free)")


def solve_weighted(target: FloatArray, regressors: FloatArray, weights: FloatArray
                   ) -> tuple[FloatArray, FloatArray]:
    """``theta`` minimising ``sum r^T (weights kron I) r`` (weights (E, E)), and the
    information matrix."""
    flat = regressors.reshape(-1, regressors.shape[-1])                 # (E a, p)
    weighted = np.tensordot(weights, regressors, axes=(1, 0)).reshape(flat.shape)
    M = flat.T @ weighted            # sum_ef w_ef R_e' R_f, as two matrix products
    b = flat.T @ (weights @ target).reshape(-1)
    return np.asarray(np.linalg.solve(M, b)), M


@dataclass
class FourierRegression:
    """Equation error in the frequency domain.

    Parameters
    ----------
    spec : StateSpaceSpec
        The model (every state measured).
    free : sequence of str, optional
        Estimated parameters (default: every parameter of the equations used, except those
        of signals that are zero throughout, such as a control that never moves); the others
        stay at their start values.
    start : mapping
        Values of the parameters that are not estimated.
    band : FrequencyBand
        The frequencies.
    outputs : bool
        Also use the measurement equations of outputs that are not states.
    hold : {"linear", "zoh"}
        The inputs between samples: linear (trapezoid rule, as for the states) or held
        (exact transform of steps at the samples, as a simulator's doublet or 3-2-1-1).
    equation_names : sequence of str, optional
        The equations to use, by name (``"dp/dt"``, ``"dr/dt"``, ``"ay"``, ...; default
        every state equation and, with ``outputs``, every measurement equation of an output
        that is not a state). ``["dp/dt", "dr/dt", "ay"]`` is the force and moment form of
        SIDPAC's Fourier-transform regression (the coefficients CY, Cl and Cn regressed),
        which leaves out the kinematic sideslip equation, whose residual carries every error
        of the sideslip measurement.
    """

    spec: StateSpaceSpec
    free: Sequence[str] | None = None
    start: Mapping[str, float] = field(default_factory=dict)
    band: FrequencyBand = field(default_factory=FrequencyBand)
    outputs: bool = True
    hold: str = "linear"
    equation_names: Sequence[str] | None = None
    max_iter: int = 200
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    regression_: Regression | None = field(default=None, init=False)
    residual_cov_: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), init=False)
    iterations_: int = field(default=0, init=False)
    fixed_: dict[str, float] = field(default_factory=dict, init=False)

    def equations(self, record: pd.DataFrame) -> EquationSet:
        """The equations of ``record`` in the time domain, ready to transform."""
        model = StateSpaceModel.build(self.spec, record, "model")
        t, w, z = model.data(record, "record")
        dt = uniform_step(t, "ftr")
        x = _measured_states(model, record)
        signals = model.signal_values(x.T, w.T).T  # (n_sig, N)
        rows = [(f"d{s}/dt", model.eq0[i], model.eq_grad[:, i])
                for i, s in enumerate(model.states)]
        picked: list[int] = []
        if self.outputs:
            picked = [i for i, o in enumerate(model.outputs)
                      if o not in model.states and np.any(model.out_grad[:, i])]
            rows += [(model.outputs[i], model.out0[i], model.out_grad[:, i]) for i in picked]
        chosen = self._chosen([name for name, _, _ in rows])
        unknown = [n for n in (self.free or []) if n not in model.parameters]
        if unknown:
            raise ParameterError(f"ftr: unknown parameter(s) {unknown} (the model has "
                                 f"{list(model.parameters)})")
        live = np.any(signals != 0, axis=1)  # a control that never moves says nothing
        used = [k for k in live_parameters(model, signals)
                if any(np.any(rows[e][2][k][live]) for e in chosen)]
        free = [model.parameters.index(n) for n in self.free] if self.free else used
        theta = np.array([self.start.get(p, model.start.get(p, 0.0))
                          for p in model.parameters])
        held = [k for k in range(len(theta)) if k not in free]
        grad = np.stack([g[free] for _, _, g in rows])  # (E, p, n_sig)
        keep = [e for e in chosen if np.any(grad[e])]
        self.band.check(dt, t[-1] - t[0], len(free))
        return EquationSet(tuple(rows[e][0] for e in keep),
                           tuple(model.parameters[k] for k in free), dt, signals, x,
                           z[picked], len(model.states),
                           np.stack([rows[e][1] + theta[held] @ rows[e][2][held]
                                     for e in keep]), grad[keep], keep, self.band,
                           held_rows(model, self.hold),
                           {model.parameters[k]: float(theta[k]) for k in held})

    def _chosen(self, names: list[str]) -> list[int]:
        """Indices of the equations named in ``equation_names`` (default: all)."""
        if self.equation_names is None:
            return list(range(len(names)))
        unknown = [n for n in self.equation_names if n not in names]
        if unknown or not self.equation_names:
            raise ParameterError(f"ftr: equations {list(self.equation_names)} must name some "
                                 f"of the model's equations {names}")
        return [i for i, name in enumerate(names) if name in self.equation_names]

    def regression(self, record: pd.DataFrame) -> Regression:
        """The transformed equations of ``record`` (see the module docstring)."""
        return self._transformed(self.equations(record))

    def _transformed(self, eqs: EquationSet) -> Regression:
        f = self.band.frequencies_hz
        count = eqs.signals.shape[1]
        S = fourier_transform(eqs.signals, eqs.dt, f)
        if eqs.held_rows:
            S[list(eqs.held_rows)] = held_transform(eqs.signals[list(eqs.held_rows)], eqs.dt, f)
        return eqs.regression(S, end_terms(eqs.states, eqs.dt, f),
                              fourier_transform(eqs.measured, eqs.dt, f),
                              (W := transform_rows(count, eqs.dt, f)) @ W.T)

    def fit(self, record: pd.DataFrame) -> FourierRegression:
        """Estimate on one record; returns ``self``."""
        eqs = self.equations(record)
        reg = self._transformed(eqs)
        check_identifiable(reg)
        self.regression_, self.fixed_ = reg, eqs.fixed
        fitted = weighted_fit(reg, self.max_iter)
        theta, S, iterations = fitted.theta, fitted.S, fitted.iterations
        cov = frequency_covariance(fitted.scaled(reg.regressors), S, reg.omega)
        names = list(reg.parameters)
        self.params_ = dict(zip(names, theta.tolist(), strict=True))
        self.stderr_ = dict(zip(names, np.sqrt(np.diag(cov.conventional)).tolist(),
                                strict=True))
        self.stderr_corrected_ = dict(zip(names, np.sqrt(np.diag(cov.sandwich)).tolist(),
                                          strict=True))
        self.cov_ = pd.DataFrame(cov.sandwich, index=names, columns=names)
        self.residual_cov_, self.iterations_ = S, iterations
        return self

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (se: frequencies independent; se_corrected: with
        their correlation); ``extra["spectra"]`` holds the fit of every equation."""
        reg = self.regression_
        assert reg is not None
        theta = np.array(list(self.params_.values()))
        spectral = SpectralFit(reg.equations, reg.frequencies_hz, reg.target,
                               reg.regressors @ theta)
        return frequency_result("ftr", spectral, self.params_, self.stderr_,
                                self.stderr_corrected_, self.cov_, self.residual_cov_,
                                self.iterations_, {"fixed": self.fixed_,
                                                   "band_hz": band_dict(self.band)},
                                self.iterations_ < self.max_iter)


def noise_shape(residuals: FloatArray, frequencies_hz: FloatArray) -> FloatArray:
    """The residual sd's shape over frequency, ``sqrt(a + b w^2)`` with ``a, b >= 0`` fitted
    to ``|r(f)|^2`` (a derivative's measurement noise grows as ``w``), scaled to mean 1;
    stacked (E, 2M) like the residuals."""
    from scipy.optimize import nnls

    M = len(frequencies_hz)
    power = residuals[:, :M] ** 2 + residuals[:, M:] ** 2
    basis = np.column_stack([np.ones(M), (2 * np.pi * frequencies_hz) ** 2])
    shapes = []
    for row in power:
        coef = nnls(basis / row.mean(), row / row.mean())[0] if row.mean() > 0 \
            else np.array([1.0, 0.0])
        sd = np.sqrt(np.maximum(basis @ coef, 1e-12 * max(coef.max(), 1e-300)))
        sd = sd / sd.mean() if sd.mean() > 0 else np.ones(M)
        shapes.append(np.concatenate([sd, sd]))
    return np.array(shapes)


@dataclass(frozen=True)
class WeightedFit:
    """A fit by :func:`weighted_fit`: ``theta``, the equations' residual covariance ``S``
    (of the residuals divided by ``shape``), the residual sd's shape over frequency (E, 2M)
    and the iterations taken."""

    theta: FloatArray
    S: FloatArray
    shape: FloatArray
    iterations: int

    def scaled(self, J: FloatArray) -> FloatArray:
        """Sensitivities (E, 2M, p) divided by the residual shape."""
        return J / self.shape[:, :, None]


def weighted_fit(reg: Regression, max_iter: int = 200, tol: float = 1e-4) -> WeightedFit:
    """Iteratively reweighted least squares: each equation's residuals are weighted by the
    inverse of their sd at each frequency (:func:`noise_shape`) and the equations by the
    inverse of their residual covariance, iterated until no estimate moves by more than
    ``tol`` of its standard error."""
    E, twoM = reg.target.shape
    shape = np.ones((E, twoM))
    S = np.diag(np.mean(reg.target**2, axis=1) / np.trace(reg.omega) + 1e-300)
    theta = np.zeros(len(reg.parameters))
    for iteration in range(1, max_iter + 1):
        theta_new, M = solve_weighted(reg.target / shape, reg.regressors / shape[:, :, None],
                                      np.linalg.inv(S))
        se = np.sqrt(np.diag(np.linalg.inv(M)) * np.trace(reg.omega) / reg.omega.shape[0])
        residuals = reg.target - reg.regressors @ theta_new
        shape = noise_shape(residuals, reg.frequencies_hz)
        S = residual_covariance(residuals / shape, reg.omega, len(theta_new))
        S = S + 1e-12 * np.eye(E) * np.trace(S) / E
        done = bool(np.all(np.abs(theta_new - theta) <= tol * se))
        theta = theta_new
        if done:
            return WeightedFit(theta, S, shape, iteration)
    return WeightedFit(theta, S, shape, max_iter)


def band_dict(band: FrequencyBand) -> dict[str, float]:
    return {"low": band.low_hz, "high": band.high_hz, "step": band.step_hz}


@dataclass(frozen=True)
class SpectralFit:
    """What a frequency-domain fit matched: per equation (or output) the stacked measured
    transform and the model's, over the band."""

    equations: tuple[str, ...]
    frequencies_hz: FloatArray
    measured: FloatArray
    model: FloatArray


def frequency_result(method: str, spectral: SpectralFit, estimates: Mapping[str, float],
                     se: Mapping[str, float], se_corrected: Mapping[str, float],
                     cov: pd.DataFrame, residual_cov: FloatArray, iterations: int,
                     extra: dict[str, object], converged: bool = True) -> EstimationResult:
    """An :class:`EstimationResult` of a frequency-domain fit: the fit statistics of the
    transformed equations, and their magnitudes in ``extra["spectra"]``."""
    M = len(spectral.frequencies_hz)
    fit, spectra = {}, {}
    for e, name in enumerate(spectral.equations):
        measured, model = spectral.measured[e], spectral.model[e]
        r = measured - model
        power = np.sum(measured**2)
        fit[name] = {"rms": float(np.sqrt(np.mean(r**2))),
                     "r2": float(1 - np.sum(r**2) / power) if power > 0 else float("nan")}
        spectra[name] = {"measured": np.hypot(measured[:M], measured[M:]).tolist(),
                         "model": np.hypot(model[:M], model[M:]).tolist()}
    params = {n: {"value": float(v), "se": float(se[n]), "se_corrected": float(se_corrected[n])}
              for n, v in estimates.items()}
    return EstimationResult(method, params, fit, cov, converged, iterations, {
        **extra, "fit_is": "transformed equations over the band",
        "frequency_hz": spectral.frequencies_hz.tolist(), "spectra": spectra,
        "residual_sd": dict(zip(spectral.equations, np.sqrt(np.diag(residual_cov)).tolist(),
                                strict=True))})
