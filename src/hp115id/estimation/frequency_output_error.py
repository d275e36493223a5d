"""Frequency-domain output error (SIDPAC's ``fdoe``): the measured outputs' transforms over a
band fitted by those of a linear state-space model from a pipeline file, by Gauss-Newton.

At each frequency of the band (:mod:`hp115id.estimation.fourier`) the model gives

    X(f) = (j w I - A)^-1 (B W(f) + x_T exp(-j w T) - x_0),    Y(f) = C X(f) + D W(f),

``W`` the transforms of the inputs and the constant (biases), ``x_0`` the initial state (zero
for perturbations, or estimated as ``<state>0``) and ``x_T`` the state at the end of the record,
estimated with the parameters (reported as ``end_<state>`` in ``extra``): a record need not
end at rest. The cost is ``sum_f r(f)^H S^-1 r(f)``, ``S`` the outputs' residual covariance
(re-estimated every iteration, as output error does in the time domain). The covariance is the
Cramer-Rao bound with independent frequencies (``se``) and with the correlation of
neighbouring frequencies for residuals white in time (``se_corrected``; see
:func:`~hp115id.estimation.fourier.frequency_covariance`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.errors import ParameterError
from hp115id.estimation.fourier import (
    FrequencyBand,
    fourier_transform,
    frequency_covariance,
    held_transform,
    residual_covariance,
    stack,
    transform_rows,
    uniform_step,
)
from hp115id.estimation.fourier_regression import (
    SpectralFit,
    band_dict,
    frequency_result,
    held_rows,
    live_parameters,
)
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.state_space import StateSpaceModel, StateSpaceSpec

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass
class _Problem:
    """One record's transforms and the parameter layout."""

    model: StateSpaceModel
    jw: ComplexArray          # (M,)
    W: ComplexArray           # (m + 1, M): inputs and the constant
    Z: ComplexArray           # (n_out, M)
    end_phase: ComplexArray   # (M,): exp(-j w T)
    free: list[int]           # model parameter indices estimated
    x0_free: list[int]        # states whose initial value is estimated
    theta: FloatArray         # all model parameters (start values)

    @property
    def n(self) -> int:
        return len(self.model.states)

    def split(self, vector: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(model parameters, x0, x_T) from the estimated vector."""
        theta = self.theta.copy()
        k = len(self.free)
        theta[self.free] = vector[:k]
        x0 = np.zeros(self.n)
        x0[self.x0_free] = vector[k:k + len(self.x0_free)]
        return theta, x0, vector[k + len(self.x0_free):]

    def outputs(self, vector: FloatArray) -> tuple[ComplexArray, ComplexArray]:
        """Model outputs (n_out, M) and their sensitivities (n_out, M, p)."""
        theta, x0, xT = self.split(vector)
        n, ni = self.n, self.W.shape[0]
        Ceq, Cout = self.model.matrices(theta)
        Ceq, Cout = Ceq[0], Cout[0]
        A, B = Ceq[:, :n], Ceq[:, n:n + ni]
        C, D = Cout[:, :n], Cout[:, n:n + ni]
        H = np.linalg.inv(self.jw[:, None, None] * np.eye(n) - A)  # (M, n, n)
        drive = (B @ self.W).T + np.outer(self.end_phase, xT) - x0  # (M, n)
        X = np.einsum("mij,mj->mi", H, drive)                         # (M, n)
        Y = (X @ C.T + (D @ self.W).T).T                              # (n_out, M)
        sens = []
        for k in self.free:
            dA, dB = self.model.eq_grad[k][:, :n], self.model.eq_grad[k][:, n:n + ni]
            dC, dD = self.model.out_grad[k][:, :n], self.model.out_grad[k][:, n:n + ni]
            dX = np.einsum("mij,mj->mi", H, X @ dA.T + (dB @ self.W).T)
            sens.append((X @ dC.T + (dD @ self.W).T + dX @ C.T).T)
        for i in self.x0_free:
            sens.append(-(H[:, :, i] @ C.T).T)
        for i in range(n):
            sens.append((self.end_phase[:, None] * (H[:, :, i] @ C.T)).T)
        return Y, np.stack(sens, axis=-1)


@dataclass
class FrequencyOutputError:
    """Output error in the frequency domain on a linear state-space model.

    Parameters
    ----------
    spec : StateSpaceSpec
        The model (linear in the states: no powers).
    free : sequence of str, optional
        Estimated parameters (default: every model parameter, except those of an input
        that never moves); ``<state>0`` estimates an initial state.
    start : mapping
        Start values (over the model file's).
    band : FrequencyBand
        The frequencies.
    max_iter : int
        Gauss-Newton iterations at most.
    hold : {"linear", "zoh"}
        The inputs between samples (see :class:`~hp115id.estimation.fourier_regression.
        FourierRegression`).
    """

    spec: StateSpaceSpec
    free: Sequence[str] | None = None
    start: Mapping[str, float] = field(default_factory=dict)
    band: FrequencyBand = field(default_factory=FrequencyBand)
    max_iter: int = 50
    progress: bool = False
    hold: str = "linear"
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    end_state_: dict[str, float] = field(default_factory=dict, init=False)
    converged_: bool = field(default=False, init=False)
    iterations_: int = field(default=0, init=False)
    spectral_: SpectralFit | None = field(default=None, init=False)
    residual_cov_: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), init=False)

    def _problem(self, record: pd.DataFrame) -> tuple[_Problem, FloatArray, float, int]:
        model = StateSpaceModel.build(self.spec, record, "model")
        if not model.is_linear:
            powers = model.signals[len(model.states) + len(model.inputs) + 1:]
            raise ParameterError(f"fdoe needs a model linear in the states (it has powers "
                                 f"{list(powers)}); Fourier-transform regression (ftr) "
                                 "takes them")
        known = [*model.parameters, *(f"{s}0" for s in model.states)]
        t, w, z = model.data(record, "record")
        names = list(self.free) if self.free else [
            model.parameters[k] for k in live_parameters(
                model, np.vstack([np.ones((len(model.states), len(t))), w]))]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ParameterError(f"fdoe: unknown parameter(s) {unknown} (the model has "
                                 f"{known})")
        dt = uniform_step(t, "fdoe")
        f = self.band.frequencies_hz
        free = [model.parameters.index(n) for n in names if n in model.parameters]
        x0_free = [model.states.index(n[:-1]) for n in names if n not in model.parameters]
        self.band.check(dt, t[-1] - t[0], len(free) + len(x0_free) + len(model.states))
        theta = np.array([self.start.get(p, model.start.get(p, 0.0)) for p in model.parameters])
        T = dt * (len(t) - 1)
        W = np.asarray(fourier_transform(w, dt, f), dtype=complex)
        rows = [r - len(model.states) for r in held_rows(model, self.hold)]
        if rows:
            W[rows] = held_transform(w[rows], dt, f)
        jw: ComplexArray = np.asarray(2j * np.pi * f, dtype=complex)
        problem = _Problem(model, jw, W,
                           fourier_transform(z, dt, f), np.exp(-2j * np.pi * f * T), free,
                           x0_free, theta)
        end = [float(z[model.outputs.index(s), -1]) if s in model.outputs else 0.0
               for s in model.states]
        x0 = [self.start.get(f"{model.states[i]}0", 0.0) for i in x0_free]
        vector = np.concatenate([theta[free], x0, end])
        return problem, vector, dt, len(t)

    def fit(self, record: pd.DataFrame) -> FrequencyOutputError:
        """Estimate on one record; returns ``self``."""
        problem, vector, dt, count = self._problem(record)
        omega = (Wr := transform_rows(count, dt, self.band.frequencies_hz)) @ Wr.T
        target = stack(problem.Z)

        def residual(v: FloatArray) -> tuple[FloatArray, FloatArray]:
            Y, sens = problem.outputs(v)
            return target - stack(Y), np.moveaxis(stack(np.moveaxis(sens, 2, 1)), 1, 2)

        with tqdm(total=self.max_iter, desc="fdoe", unit="iter", leave=False,
                  disable=not self.progress) as bar:
            vector, J, S, iterations, self.converged_ = gauss_newton(
                residual, vector, omega, self.max_iter, bar.update)
        self._finish(problem, vector, J, S, omega, target, iterations)
        return self

    def _finish(self, problem: _Problem, vector: FloatArray, J: FloatArray, S: FloatArray,
                omega: FloatArray, target: FloatArray, iterations: int) -> None:
        model = problem.model
        names = [model.parameters[k] for k in problem.free] \
            + [f"{model.states[i]}0" for i in problem.x0_free]
        k = len(names)
        cov = frequency_covariance(J, S, omega)
        self.params_ = dict(zip(names, vector[:k].tolist(), strict=True))
        self.stderr_ = dict(zip(names, np.sqrt(np.diag(cov.conventional))[:k].tolist(),
                                strict=True))
        self.stderr_corrected_ = dict(zip(names, np.sqrt(np.diag(cov.sandwich))[:k].tolist(),
                                          strict=True))
        self.cov_ = pd.DataFrame(cov.sandwich[:k, :k], index=names, columns=names)
        self.end_state_ = dict(zip(model.states, vector[k:].tolist(), strict=True))
        self.iterations_, self.residual_cov_ = iterations, S
        self.spectral_ = SpectralFit(model.outputs, self.band.frequencies_hz, target,
                                     stack(problem.outputs(vector)[0]))

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult`; ``extra["spectra"]`` holds the measured and model
        outputs' magnitudes over the band, ``extra["end_state"]`` the estimated end state."""
        assert self.spectral_ is not None
        return frequency_result("fdoe", self.spectral_, self.params_, self.stderr_,
                                self.stderr_corrected_, self.cov_, self.residual_cov_,
                                self.iterations_, {"band_hz": band_dict(self.band),
                                                   "end_state": self.end_state_},
                                self.converged_)


def gauss_newton(residual: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
                 vector: FloatArray, omega: FloatArray, max_iter: int,
                 tick: Callable[[int], object]) -> tuple[FloatArray, FloatArray, FloatArray,
                                                        int, bool]:
    """Minimise ``sum r^T (S^-1 kron I) r`` with ``S`` re-estimated after each step
    (Levenberg damping when a step does not lower the cost); stop when no parameter moves by
    more than 1e-4 of its standard error. Returns the estimate, its sensitivities, ``S``, the
    iterations and whether it converged."""
    r, J = residual(vector)
    S = residual_covariance(r, omega, len(vector))
    cost, damping = _cost(r, S), 0.0
    for iteration in range(1, max_iter + 1):
        tick(1)
        S_inv = np.linalg.inv(S)
        M = np.einsum("ef,eap,faq->pq", S_inv, J, J)
        g = np.einsum("ef,eap,fa->p", S_inv, J, r)
        while True:
            step = np.linalg.solve(M + damping * np.diag(np.diag(M)), g)
            r_new, J_new = residual(vector + step)
            if _cost(r_new, S) <= cost * (1 + 1e-12) or damping > 1e6:
                break
            damping = max(10 * damping, 1e-4)
        vector, r, J = vector + step, r_new, J_new
        S = residual_covariance(r, omega, len(vector))
        cost, damping = _cost(r, S), 0.1 * damping
        se = np.sqrt(np.diag(np.linalg.inv(M)) * np.trace(omega) / omega.shape[0])
        if np.all(np.abs(step) <= 1e-4 * se):
            return vector, J, S, iteration, True
    return vector, J, S, max_iter, False


def _cost(r: FloatArray, S: FloatArray) -> float:
    return float(np.einsum("ea,ef,fa->", r, np.linalg.inv(S), r))
