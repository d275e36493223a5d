"""Maximum-likelihood output-error core shared by every model: Gauss-Newton with
Levenberg-Marquardt damping and bounds, the measurement-noise covariance estimated, one or
several records at once, Cramer-Rao bounds conventional and corrected for coloured residuals.

Two rules for the noise covariance ``R`` (diagonal, one variance per output, shared by all
records):

``"full"``
    ``R`` is re-estimated from the residuals before every Gauss-Newton step and the
    iteration runs to convergence (relative cost change below 1e-6 or every step below 1 %
    of its standard error).
``"sidpac"``
    SIDPAC's ``oe.m``: ``R`` is held fixed for a block of Gauss-Newton steps (until the
    relative cost change is below 1e-3), then re-estimated; stop once no variance changes
    by more than 5 %.

The corrected bounds follow Morelli and Klein (1997): with the residual autocorrelation
``r_o(k)`` of each output, ``Cov = M^-1 [sum_o S_o^T T(r_o) S_o / R_o^2] M^-1``, ``T`` the
Toeplitz matrix of ``r_o`` and ``S_o`` the output sensitivities (products by ``T`` done by FFT).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.fft import next_fast_len, rfft
from tqdm import tqdm

from hp115id.errors import ParameterError
from hp115id.estimation.colored import residual_autocorrelation
from hp115id.estimation.gain_bound import GainBound, is_feasible, project_step

FloatArray = NDArray[np.float64]
Predictor = Callable[[FloatArray], FloatArray]  # (P, n_theta) -> (P, n_out, N)
NOISE_RULES = ("full", "sidpac")


@dataclass
class Problem:
    """One record: measured outputs ``z`` (n_out, N), a batched predictor and, where the
    model gives them exactly, ``jacobian(theta) -> (y (n_out, N), sensitivities (n_theta,
    n_out, N))`` (otherwise forward differences of ``predict``)."""

    name: str
    z: FloatArray
    predict: Predictor
    jacobian: Callable[[FloatArray], tuple[FloatArray, FloatArray]] | None = None


@dataclass
class MLFit:
    """What :func:`maximum_likelihood` found."""

    theta: FloatArray
    cov: FloatArray
    cov_corrected: FloatArray
    noise_cov: FloatArray
    residuals: list[FloatArray]
    iterations: int
    converged: bool
    simulations: int
    history: list[float] = field(default_factory=list)
    noise_updates: int = 0
    start_residuals: list[FloatArray] = field(default_factory=list)


def _evaluate(problems: Sequence[Problem], thetas: FloatArray
              ) -> tuple[list[FloatArray], int]:
    return [p.predict(thetas) for p in problems], len(thetas) * len(problems)


def _trial(problems: Sequence[Problem], theta: FloatArray) -> tuple[list[FloatArray], int]:
    """Outputs at a trial point: where a problem gives exact sensitivities, computed with
    them (the model keeps the last, so an accepted step's next iteration reuses it)."""
    ys = [p.jacobian(theta)[0][None] if p.jacobian is not None else p.predict(theta[None])
          for p in problems]
    return ys, len(problems)


def _noise(residuals: Sequence[FloatArray]) -> FloatArray:
    v = np.concatenate(residuals, axis=1)
    return np.maximum(np.mean(v**2, axis=1), 1e-300)


def _cost(problems: Sequence[Problem], ys: Sequence[FloatArray], Rinv: FloatArray) -> float:
    """The weighted sum of squares (inf for a trial step whose outputs overflow)."""
    with np.errstate(over="ignore", invalid="ignore"):
        cost = float(sum(np.sum((p.z - y) ** 2 * Rinv[:, None])
                         for p, y in zip(problems, ys, strict=True)))
    return cost if np.isfinite(cost) else np.inf


def _sensitivities(problems: Sequence[Problem], theta: FloatArray, steps: FloatArray
                   ) -> tuple[list[FloatArray], list[FloatArray]]:
    """Output sensitivities (exact where a problem gives them, else forward differences) and
    residuals of every record."""
    batch = np.vstack([theta, theta + np.diag(steps)])
    sens, res = [], []
    for p in problems:
        if p.jacobian is not None:
            y, S = p.jacobian(theta)
            sens.append(S)
            res.append(p.z - y)
            continue
        ys = p.predict(batch)
        sens.append((ys[1:] - ys[0][None]) / steps[:, None, None])  # (n, n_out, N)
        res.append(p.z - ys[0])
    return sens, res


def _normal_equations(sens: Sequence[FloatArray], res: Sequence[FloatArray],
                      Rinv: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Information matrix and gradient for output weights ``Rinv`` (one matrix product per
    record)."""
    n = sens[0].shape[0]
    M, g = np.zeros((n, n)), np.zeros(n)
    for S, v in zip(sens, res, strict=True):
        weighted = (S * Rinv[None, :, None]).reshape(n, -1)
        M += weighted @ S.reshape(n, -1).T
        g += weighted @ v.ravel()
    return M, g


def colored_information(sensitivities: Sequence[FloatArray], residuals: Sequence[FloatArray],
                        Rinv: FloatArray) -> FloatArray:
    """``sum_o S_o^T T(r_o) S_o / R_o^2`` over records (Morelli-Klein middle factor).

    ``T(r_o)`` is the leading block of the symmetric circulant ``C`` whose first column is
    ``r_o`` and its mirror, zero-padded to a length ``L >= 2N - 1``; for columns padded with
    zeros ``x' T y = x' C y = (1/L) sum_k conj(X_k) Lambda_k Y_k`` (Parseval), ``Lambda`` the
    real spectrum of ``C``: one real FFT of the sensitivities and one complex product, the
    half spectrum's interior bins counted twice."""
    n = sensitivities[0].shape[0]
    middle = np.zeros((n, n))
    for S, v in zip(sensitivities, residuals, strict=True):
        count = v.shape[1]
        size = next_fast_len(2 * count - 1, real=True)
        r = residual_autocorrelation(v)                             # (n_out, N)
        circulant = np.zeros((v.shape[0], size))
        circulant[:, :count] = r
        circulant[:, size - count + 1:] = r[:, :0:-1]
        spectrum = rfft(circulant, axis=-1).real                    # (n_out, F)
        twice = np.full(spectrum.shape[1], 2.0)
        twice[0] = 1.0
        if size % 2 == 0:
            twice[-1] = 1.0
        weights = (spectrum * twice[None] * (Rinv**2)[:, None]).ravel() / size
        spectra = rfft(S, size, axis=-1).reshape(n, -1)             # (n, n_out F)
        middle += ((spectra.conj() * weights[None]) @ spectra.T).real
    return middle


def _bounded_solve(A: FloatArray, g: FloatArray, theta: FloatArray, lo: FloatArray,
                   hi: FloatArray) -> FloatArray:
    """The step ``A^-1 g`` with the parameters that sit on a bound and would step beyond it
    held there (bounded-variable Gauss-Newton: the others' step solved without them), and
    those the records carry no information on (a zero diagonal: an intensity the filter no
    longer feels) held where they are instead of making every step singular."""
    free = np.diag(A) > 0
    step = np.zeros(len(g))
    for _ in range(len(g)):
        step[:] = 0.0
        step[free] = np.linalg.solve(A[np.ix_(free, free)], g[free])
        out = free & (((theta <= lo) & (step < 0)) | ((theta >= hi) & (step > 0)))
        if not out.any():
            break
        free &= ~out
    return step


def _step(problems: Sequence[Problem], theta: FloatArray, M: FloatArray, g: FloatArray,
          Rinv: FloatArray, cost: float, lam: float, lo: FloatArray, hi: FloatArray,
          bound: GainBound | None = None, restoring: bool = False
          ) -> tuple[FloatArray | None, float, float, int]:
    """One Levenberg-Marquardt step: new theta (None if no improvement), its cost, lambda.
    With a ``bound`` the step is projected onto it; ``restoring`` (``theta`` violates the
    bound: a start value) takes the first feasible step whatever its cost."""
    sims = 0
    for _ in range(12):
        A = M + lam * np.diag(np.diag(M))
        try:
            step = _bounded_solve(A, g, theta, lo, hi)
        except np.linalg.LinAlgError:
            lam *= 10
            continue
        if bound is None:
            trial = np.clip(theta + step, lo, hi)
        else:
            try:
                trial = project_step(bound, theta, step, A, lo, hi)
            except ParameterError:
                lam *= 10
                continue
            if not is_feasible(bound, trial, 1e-4):
                lam *= 10
                continue
        try:
            ys, used = _trial(problems, trial)
        except ParameterError:
            lam *= 10
            sims += len(problems)
            continue
        sims += used
        trial_cost = _cost(problems, [y[0] for y in ys], Rinv)
        if trial_cost < cost or (restoring and np.isfinite(trial_cost)):
            return trial, trial_cost, max(lam / 10, 1e-9), sims
        lam *= 10
    return None, cost, lam, sims


def maximum_likelihood(problems: Sequence[Problem], names: Sequence[str], theta0: FloatArray,
                       lo: FloatArray, hi: FloatArray, noise_rule: str = "full",
                       max_iter: int = 40, progress: bool = False,
                       noise_cov: FloatArray | None = None,
                       bound: GainBound | None = None,
                       undetermined: Callable[[FloatArray], Sequence[int]] | None = None
                       ) -> MLFit:
    """Fit ``theta`` to every problem at once.

    Parameters
    ----------
    problems : sequence of Problem
        The records.
    names : sequence of str
        Parameter names (for messages).
    theta0, lo, hi : ndarray
        Start values and bounds.
    noise_rule : {"full", "sidpac"}
        How the noise covariance is updated (module docstring).
    max_iter : int
        Gauss-Newton steps at most.
    noise_cov : ndarray, optional
        Fixed output variances (the noise covariance is then not estimated).
    bound : GainBound, optional
        A constraint every step is projected onto (filter error's ``diag(K C) <= 1``).
    undetermined : callable, optional
        ``undetermined(theta)``: the indices of parameters the caller knows carry no
        information at ``theta`` (filter error's intensities of states the filter follows).
        Consulted only when the information matrix at the estimate is singular: the
        covariance is then conditional on those parameters, their rows and columns NaN. A
        matrix still singular without them raises as it would without the argument.
    """
    if noise_rule not in NOISE_RULES:
        raise ParameterError(f"noise_rule must be one of {NOISE_RULES}, not {noise_rule!r}")
    theta = np.clip(np.asarray(theta0, dtype=float), lo, hi)
    steps = 1e-6 * np.maximum(np.abs(theta), 1e-3)
    ys, sims = _trial(problems, theta)
    start_residuals = [p.z - y[0] for p, y in zip(problems, ys, strict=True)]
    R = _noise(start_residuals) if noise_cov is None else np.asarray(noise_cov, dtype=float)
    lam, history, converged, iteration, updates = 1e-3, [], False, 0, 0
    bar = tqdm(total=max_iter, desc="output error", unit="it", leave=False,
               disable=not progress)
    block_start_R = R.copy()
    while iteration < max_iter:
        iteration += 1
        bar.update(1)
        sens, res = _sensitivities(problems, theta, steps)
        sims += (len(theta) + 1) * len(problems)
        if noise_rule == "full" and noise_cov is None:
            R = _noise(res)
        Rinv = 1.0 / R
        M, g = _normal_equations(sens, res, Rinv)
        cost = float(sum(np.sum(v**2 * Rinv[:, None]) for v in res))
        history.append(cost)
        restoring = not is_feasible(bound, theta)
        new, new_cost, lam, used = _step(problems, theta, M, g, Rinv, cost, lam, lo, hi,
                                         bound, restoring)
        sims += used
        small = False
        if restoring and new is not None:  # onto the bound first: no test of convergence
            theta = new
            continue
        if new is not None:
            sd = np.sqrt(np.clip(np.diag(_pinv(M)), 1e-300, None))
            small = bool(np.max(np.abs(new - theta) / sd) < 1e-2)
            rel = (cost - new_cost) / cost
            theta = new
        else:
            rel = 0.0
        if noise_rule == "full" or noise_cov is not None:
            if new is None or rel < 1e-6 or small:
                converged = True
                break
            continue
        if new is None or rel < 1e-3 or small:  # end of a SIDPAC block: re-estimate R
            ys, used = _evaluate(problems, theta[None])
            sims += used
            R_new = _noise([p.z - y[0] for p, y in zip(problems, ys, strict=True)])
            updates += 1
            change = float(np.max(np.abs(R_new - block_start_R) / block_start_R))
            R, block_start_R = R_new, R_new.copy()
            if change <= 0.05:
                converged = True
                break
    bar.close()
    Rinv = 1.0 / R
    sens, res = _sensitivities(problems, theta, steps)
    M, _ = _normal_equations(sens, res, Rinv)
    sims += (len(theta) + 1) * len(problems)
    cov, cov_corrected = _covariances(M, colored_information(sens, res, Rinv), names,
                                      [] if undetermined is None else undetermined(theta))
    return MLFit(theta, cov, cov_corrected, R, res, iteration, converged, sims, history,
                 updates, start_residuals)


def _covariances(M: FloatArray, middle: FloatArray, names: Sequence[str],
                 undetermined: Sequence[int]) -> tuple[FloatArray, FloatArray]:
    """The conventional and corrected covariances from the information ``M`` and the
    Morelli-Klein middle factor; where ``M`` is singular and ``undetermined`` names
    parameters, conditional on those (their rows and columns NaN)."""
    try:
        _check_identifiable(M, names)
        keep = np.arange(len(names))
    except ParameterError:
        keep = np.setdiff1d(np.arange(len(names)), np.asarray(undetermined, dtype=int))
        if len(keep) == len(names):
            raise
        _check_identifiable(M[np.ix_(keep, keep)], [names[int(i)] for i in keep])
    cov = np.full(M.shape, np.nan)
    corrected = np.full(M.shape, np.nan)
    block = np.ix_(keep, keep)
    cov[block] = np.linalg.inv(M[block])
    corrected[block] = cov[block] @ middle[block] @ cov[block]
    return cov, corrected


def _pinv(M: FloatArray) -> FloatArray:
    try:
        return np.asarray(np.linalg.inv(M), dtype=float)
    except np.linalg.LinAlgError:
        return np.asarray(np.linalg.pinv(M), dtype=float)


def _check_identifiable(M: FloatArray, names: Sequence[str]) -> None:
    """Raise naming the least-determined parameters when ``M`` is (nearly) singular."""
    d = np.sqrt(np.clip(np.diag(M), 1e-300, None))
    scaled = M / np.outer(d, d)
    if np.any(np.diag(M) <= 0) or np.linalg.cond(scaled) > 1e12:
        _, vectors = np.linalg.eigh(scaled)
        weakest = vectors[:, 0]
        order = np.argsort(-np.abs(weakest))
        involved = [names[i] for i in order if abs(weakest[i]) > 0.2][:4]
        raise ParameterError(
            "information matrix singular: parameters not identifiable from this record "
            f"(the least-determined combination involves {', '.join(involved)}; "
            "fix one of them or add excitation)")
