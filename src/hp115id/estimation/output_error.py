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
    """Output-error estimator on one record.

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
    progress: bool = False
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    noise_cov_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    iterations_: int = field(default=0, init=False)
    converged_: bool = field(default=False, init=False)
    simulations_: int = field(default=0, init=False)
    residuals_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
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
        theta = np.clip(theta, lo, hi)
        idx = [list(OUTPUTS).index(o) for o in self.outputs]

        def predict(thetas: list[FloatArray]) -> FloatArray:
            dyns, x0s, biases = [], [], []
            for th in thetas:
                values = dict(zip(names, th.tolist(), strict=True))
                fc = _condition_with(self.condition, values)
                dyns.append(LateralDynamics.from_condition(fc))
                x0s.append([values.get(s, 0.0) for s in STATE_PARAMS])
                biases.append([values.get(f"bias_{o}", 0.0) for o in self.outputs])
            y = simulate_outputs(dyns, np.array(x0s).T, t, u, self.hold)[:, idx, :]
            self.simulations_ += len(thetas)
            return y + np.array(biases)[:, :, None]

        steps = 1e-6 * np.maximum(np.abs(theta), 1e-3)
        lam = 1e-3
        y0 = predict([theta])[0]
        v = z - y0
        R = np.diag(np.mean(v**2, axis=1))
        cost = float(np.sum(v**2 / np.diag(R)[:, None]))
        from tqdm import tqdm

        bar = tqdm(total=self.max_iter, desc="output error", unit="it", leave=False,
                   disable=not self.progress)
        for iteration in range(1, self.max_iter + 1):
            bar.update(1)
            perturbed = [theta + steps[j] * np.eye(len(theta))[j] for j in range(len(theta))]
            ys = predict([theta, *perturbed])
            y0 = ys[0]
            S = (ys[1:] - y0[None]) / steps[:, None, None]  # (n_par, n_out, N)
            v = z - y0
            R = np.diag(np.mean(v**2, axis=1))
            Rinv = 1.0 / np.diag(R)
            M = np.einsum("iok,o,jok->ij", S, Rinv, S)
            g = np.einsum("iok,o,ok->i", S, Rinv, v)
            cost = float(np.sum(v**2 * Rinv[:, None]))
            self.history_.append(cost)
            improved = False
            for _ in range(12):
                A = M + lam * np.diag(np.diag(M))
                step = np.linalg.solve(A, g)
                trial = np.clip(theta + step, lo, hi)
                try:
                    y_trial = predict([trial])[0]
                except ParameterError:
                    lam *= 10
                    continue
                trial_cost = float(np.sum((z - y_trial) ** 2 * Rinv[:, None]))
                if trial_cost < cost:
                    improved = True
                    rel = (cost - trial_cost) / cost
                    theta, lam = trial, max(lam / 10, 1e-9)
                    break
                lam *= 10
            self.iterations_ = iteration
            if not improved:
                self.converged_ = True
                break
            sd = np.sqrt(np.clip(np.diag(np.linalg.inv(M)), 1e-300, None))
            if rel < 1e-6 or np.max(np.abs(step) / sd) < 1e-2:
                self.converged_ = True
                break
        bar.close()
        ys = predict([theta, *[theta + steps[j] * np.eye(len(theta))[j]
                               for j in range(len(theta))]])
        S = (ys[1:] - ys[0][None]) / steps[:, None, None]
        v = z - ys[0]
        R = np.diag(np.mean(v**2, axis=1))
        M = np.einsum("iok,o,jok->ij", S, 1.0 / np.diag(R), S)
        if np.linalg.cond(M) > 1e14:
            _, vectors = np.linalg.eigh(M)
            weak = names[int(np.argmax(np.abs(vectors[:, 0])))]
            raise ParameterError(f"output error: information matrix singular (parameters "
                                 f"not identifiable from this record; {weak} is the least "
                                 "determined)")
        cov = np.linalg.inv(M)
        self.params_ = dict(zip(names, theta.tolist(), strict=True))
        self.stderr_ = dict(zip(names, np.sqrt(np.diag(cov)).tolist(), strict=True))
        self.cov_ = pd.DataFrame(cov, index=names, columns=names)
        self.noise_cov_ = R
        self.residuals_ = v
        return self

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (se = Cramer-Rao bound; no coloured correction
        yet, so se_corrected repeats it)."""
        params = {n: {"value": self.params_[n], "se": self.stderr_[n],
                      "se_corrected": self.stderr_[n]} for n in self.params_}
        fit = {o: {"rms": float(np.sqrt(np.mean(self.residuals_[i] ** 2))), "r2": math.nan}
               for i, o in enumerate(self.outputs)}
        return EstimationResult("oe", params, fit, self.cov_, self.converged_,
                                self.iterations_, {"simulations": self.simulations_})
