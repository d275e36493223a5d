"""Output error: maximum likelihood with the measurement-noise covariance estimated
(Gauss-Newton with Levenberg-Marquardt damping, bounds by name), on the paper's lateral model,
linear or nonlinear in sideslip.

The model is Eqs. (1a)-(1e) at the record's trim alpha (:class:`LateralDynamics`); parameters
are addressed by name: the paper's derivatives (``y1, y3, l1, l3, n1, n3, n5, yp, yr, lp, lr,
np, nr`` and controls ``y_da, l_da, n_dr, ...``), initial states (``beta0, p0, r0, phi0,
psi0``) and output biases (``bias_beta, bias_p, ...``). Free parameters are estimated; every
other one keeps its model value.

Simulation: fixed-step fourth-order Runge-Kutta on the record's time base with the measured
controls, vectorised over the nominal and all perturbed parameter sets at once, so one
Gauss-Newton iteration costs one batched integration (forward-difference sensitivities).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.aircraft import FlightCondition
from hp115id.dynamics import LateralDynamics
from hp115id.errors import ParameterError
from hp115id.estimation.ml import MLFit, Problem, maximum_likelihood
from hp115id.estimation.result import EstimationResult

FloatArray = NDArray[np.float64]
OUTPUTS = ("beta", "p", "r", "phi", "ay")
STATE_PARAMS = ("beta0", "p0", "r0", "phi0", "psi0")
POLY_PARAMS = {"y": "y", "l": "l", "n": "n"}
SCALAR_PARAMS = ("yp", "yr", "lp", "lr", "np", "nr")
CONTROL_PARAMS = ("y_da", "y_dr", "l_da", "l_dr", "n_da", "n_dr")


def _condition_with(fc: FlightCondition, values: Mapping[str, float]) -> FlightCondition:
    changes: dict[str, Any] = {}
    polys = {k: list(getattr(fc, k)) for k in POLY_PARAMS}
    controls = dict(fc.controls)
    for name, value in values.items():
        if name in SCALAR_PARAMS:
            changes[name] = value
        elif name in CONTROL_PARAMS:
            controls[name] = value
        elif name[0] in POLY_PARAMS and name[1:].isdigit() and int(name[1:]) % 2 == 1:
            k = (int(name[1:]) - 1) // 2
            coeffs = polys[name[0]]
            coeffs.extend([0.0] * (k + 1 - len(coeffs)))
            coeffs[k] = value
        elif name in STATE_PARAMS or name.startswith("bias_"):
            continue
        else:
            raise ParameterError(f"unknown parameter {name!r}")
    for key, coeffs in polys.items():
        changes[key] = np.array(coeffs)
    changes["controls"] = controls
    return fc.replace(**changes)


def model_values(fc: FlightCondition, names: Sequence[str]) -> dict[str, float]:
    """Current model values of named parameters (0 for states and biases)."""
    out = {}
    for name in names:
        if name in SCALAR_PARAMS:
            out[name] = float(getattr(fc, name))
        elif name in CONTROL_PARAMS:
            out[name] = float(fc.controls.get(name, 0.0))
        elif name[0] in POLY_PARAMS and name[1:].isdigit():
            k = (int(name[1:]) - 1) // 2
            coeffs = getattr(fc, name[0])
            out[name] = float(coeffs[k]) if k < len(coeffs) else 0.0
        elif name in STATE_PARAMS or name.startswith("bias_"):
            out[name] = 0.0
        else:
            raise ParameterError(f"unknown parameter {name!r}")
    return out


def _stack(dyns: list[LateralDynamics]) -> LateralDynamics:
    """One LateralDynamics whose coefficients have a trailing batch axis (for ``rhs``)."""
    K = max(len(d.Yb) for d in dyns)

    def col(attr: str) -> FloatArray:
        return np.stack([np.pad(getattr(d, attr), (0, K - len(getattr(d, attr))))
                         for d in dyns], axis=-1)

    def scalar(attr: str) -> FloatArray:
        return np.array([getattr(d, attr) for d in dyns])

    return LateralDynamics(
        condition=dyns[0].condition, Yb=col("Yb"), Lb=col("Lb"), Nb=col("Nb"),
        Yp=scalar("Yp"), Yr=scalar("Yr"), Lp=scalar("Lp"), Lr=scalar("Lr"),  # type: ignore[arg-type]
        Np=scalar("Np"), Nr=scalar("Nr"), Gphi=scalar("Gphi"), Gpsi=scalar("Gpsi"),  # type: ignore[arg-type]
        B=np.stack([d.B for d in dyns], axis=-1),
    )


def simulate_outputs(dyns: list[LateralDynamics], x0: FloatArray, t: FloatArray,
                     u: FloatArray, hold: str = "linear", max_step_s: float = 0.025
                     ) -> FloatArray:
    """Outputs ``(beta, p, r, phi, ay)`` of each model: shape (P, 5, N). RK4 on the record's
    steps; controls linear between samples (``hold="linear"``) or held from each sample to the
    next (``"zoh"``, right for step inputs that change exactly at a sample). ``x0`` has shape
    (5, P). Each sample interval is split into RK4 steps of at most ``max_step_s`` (the
    phase error of RK4 accumulates over long records: on a 600-s growth record at 0.42 Hz,
    0.1-s steps bias n3 by 6 standard errors and 0.05-s steps n1 by 13; 0.025-s steps leave
    both within 1.5)."""
    dyn = _stack(dyns)
    P, N = len(dyns), len(t)
    Yb, Lb, Nb = dyn.Yb, dyn.Lb, dyn.Nb  # (K, P)
    Yp, Yr, Lp, Lr, Np, Nr = dyn.Yp, dyn.Yr, dyn.Lp, dyn.Lr, dyn.Np, dyn.Nr
    Gphi, Gpsi, B = dyn.Gphi, dyn.Gpsi, dyn.B  # B: (3, 2, P)
    K = Yb.shape[0]

    def rhs(x: FloatArray, uu: FloatArray) -> FloatArray:
        beta, p, r, phi, psi = x
        b2 = beta * beta
        y, lb, nb = Yb[K - 1], Lb[K - 1], Nb[K - 1]
        for k in range(K - 2, -1, -1):
            y, lb, nb = y * b2 + Yb[k], lb * b2 + Lb[k], nb * b2 + Nb[k]
        du = B[:, 0, :] * uu[0] + B[:, 1, :] * uu[1]
        return np.stack([y * beta + Yp * p + Yr * r + Gphi * phi + Gpsi * psi + du[0],
                         lb * beta + Lp * p + Lr * r + du[1],
                         nb * beta + Np * p + Nr * r + du[2], p, r])

    x = np.array(x0, dtype=float)
    states = np.empty((5, P, N))
    states[:, :, 0] = x
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(N - 1):
            interval = t[k + 1] - t[k]
            m = max(1, math.ceil(interval / max_step_s - 1e-9))
            h = interval / m
            ua = u[:, k]
            ub = ua if hold == "zoh" else u[:, k + 1]
            for j in range(m):
                u0 = ua + (ub - ua) * (j / m)
                u1 = ua + (ub - ua) * ((j + 1) / m)
                um = 0.5 * (u0 + u1)
                k1 = rhs(x, u0)
                k2 = rhs(x + 0.5 * h * k1, um)
                k3 = rhs(x + 0.5 * h * k2, um)
                k4 = rhs(x + h * k3, u1)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            states[:, :, k + 1] = x
    if not np.all(np.isfinite(states)):
        raise ParameterError("the simulation diverged (parameters far from a stable "
                             "model): try other start values or bounds")
    out = np.empty((P, 5, N))
    for j, d in enumerate(dyns):
        x = states[:, j]
        out[j] = np.stack([x[0], x[1], x[2], x[3], d.side_acceleration(x, u)])
    return out


@dataclass
class OutputError:
    """Output-error estimator on one record of the paper's model.

    Parameters
    ----------
    condition : FlightCondition
        The model at the record's trim alpha (start values of every parameter).
    free : sequence of str
        Names of the estimated parameters.
    bounds : mapping, optional
        Name -> (low, high).
    start : mapping, optional
        Start values overriding the model's (e.g. from equation error).
    max_iter : int
        Gauss-Newton iterations at most.
    hold : {"linear", "zoh"}
        How controls vary between samples.
    noise_rule : {"full", "sidpac"}
        How the noise covariance is re-estimated (:mod:`hp115id.estimation.ml`).
    progress : bool
        Show a tqdm bar of Gauss-Newton iterations.
    """

    condition: FlightCondition
    free: Sequence[str]
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    start: Mapping[str, float] = field(default_factory=dict)
    max_iter: int = 40
    outputs: Sequence[str] = OUTPUTS
    hold: str = "linear"
    noise_rule: str = "full"
    progress: bool = False
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    noise_cov_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    iterations_: int = field(default=0, init=False)
    converged_: bool = field(default=False, init=False)
    simulations_: int = field(default=0, init=False)
    residuals_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    measured_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    history_: list[float] = field(default_factory=list, init=False)

    def fit(self, record: pd.DataFrame) -> OutputError:
        """Estimate the free parameters from a record (channels time, beta, p, r, phi, ay, da,
        dr in SI); returns ``self``."""
        names = list(self.free)
        if not names:
            raise ParameterError("output error needs at least one free parameter")
        missing = [c for c in (*self.outputs, "time") if c not in record]
        if missing:
            raise ParameterError(f"output error: record lacks channel(s) {missing}")
        t = record["time"].to_numpy(dtype=float)
        z = np.stack([record[c].to_numpy(dtype=float) for c in self.outputs])
        u = np.stack([record[c].to_numpy(dtype=float) if c in record else np.zeros_like(t)
                      for c in ("da", "dr")])
        theta = np.array([self.start.get(n, v) for n, v in
                          model_values(self.condition, names).items()])
        for i, n in enumerate(names):
            if n in STATE_PARAMS and n not in self.start:
                state_channel = {"beta0": "beta", "p0": "p", "r0": "r", "phi0": "phi"}.get(n)
                theta[i] = float(record[state_channel].iloc[0]) if state_channel else 0.0
        lo = np.array([self.bounds.get(n, (-np.inf, np.inf))[0] for n in names])
        hi = np.array([self.bounds.get(n, (-np.inf, np.inf))[1] for n in names])
        idx = [list(OUTPUTS).index(o) for o in self.outputs]

        def predict(thetas: FloatArray) -> FloatArray:
            dyns, x0s, biases = [], [], []
            for th in thetas:
                values = dict(zip(names, th.tolist(), strict=True))
                fc = _condition_with(self.condition, values)
                dyns.append(LateralDynamics.from_condition(fc))
                x0s.append([values.get(s, 0.0) for s in STATE_PARAMS])
                biases.append([values.get(f"bias_{o}", 0.0) for o in self.outputs])
            y = simulate_outputs(dyns, np.array(x0s).T, t, u, self.hold)[:, idx, :]
            return y + np.array(biases)[:, :, None]

        fit = maximum_likelihood([Problem("record", z, predict)], names, theta, lo, hi,
                                 self.noise_rule, self.max_iter, self.progress)
        self._store(names, fit)
        self.measured_ = z
        return self

    def _store(self, names: list[str], fit: MLFit) -> None:
        self.params_ = dict(zip(names, fit.theta.tolist(), strict=True))
        self.stderr_ = dict(zip(names, np.sqrt(np.diag(fit.cov)).tolist(), strict=True))
        self.stderr_corrected_ = dict(zip(names, np.sqrt(np.diag(fit.cov_corrected)).tolist(),
                                          strict=True))
        self.cov_ = pd.DataFrame(fit.cov, index=names, columns=names)
        self.noise_cov_ = np.diag(fit.noise_cov)
        self.residuals_ = fit.residuals[0]
        self.iterations_, self.converged_ = fit.iterations, fit.converged
        self.simulations_, self.history_ = fit.simulations, fit.history

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (se: Cramer-Rao bound; se_corrected: corrected
        for coloured residuals)."""
        params = {n: {"value": self.params_[n], "se": self.stderr_[n],
                      "se_corrected": self.stderr_corrected_[n]} for n in self.params_}
        return EstimationResult("oe", params, fit_statistics(self.outputs, [self.residuals_],
                                                             [self.measured_]),
                                self.cov_, self.converged_, self.iterations_,
                                {"simulations": self.simulations_,
                                 "noise_rule": self.noise_rule})


def fit_statistics(outputs: Sequence[str], residuals: Sequence[FloatArray],
                   measured: Sequence[FloatArray] | None) -> dict[str, dict[str, float]]:
    """RMS residual and coefficient of determination of each output over all records."""
    v = np.concatenate(residuals, axis=1)
    out = {}
    for i, o in enumerate(outputs):
        r2 = math.nan
        if measured is not None:
            z = np.concatenate([m[i] for m in measured])
            r2 = float(1.0 - np.sum(v[i] ** 2) / np.sum((z - z.mean()) ** 2))
        out[o] = {"rms": float(np.sqrt(np.mean(v[i] ** 2))), "r2": r2}
    return out
