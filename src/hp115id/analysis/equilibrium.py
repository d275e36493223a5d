"""Equilibria of any model and their modes: :func:`trim` (states, and the inputs named free,
where the state equations vanish) and :func:`modes` (the linearisation at a point, its
eigenvalues by mode, and python-control's ``StateSpace``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.analysis.setting import Setting
from hp115id.errors import ComputationError, ParameterError
from hp115id.model import Model
from hp115id.model.expressions import nearest
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]


class TrimError(ComputationError):
    """Newton's method found no equilibrium from the guess (a computation that failed)."""


@dataclass(frozen=True, repr=False)
class Equilibrium(Result):
    """An equilibrium of a model (:func:`trim`).

    Attributes
    ----------
    model : str
        The model's name.
    states, inputs : dict
        State and input values at the equilibrium (SI, rad).
    free : list of str
        The inputs that were solved for.
    residual : float
        The largest ``|f|`` left (the state equations' units per second).
    iterations : int
        Newton steps taken.
    """

    model: str
    states: dict[str, float]
    inputs: dict[str, float]
    free: list[str]
    residual: float
    iterations: int

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"model": self.model, "states": self.states, "inputs": self.inputs,
                "free": self.free, "residual": self.residual, "iterations": self.iterations}

    def to_frame(self) -> pd.DataFrame:
        """One row per state and input: ``name``, ``kind``, ``value``, ``solved``."""
        rows = [{"name": k, "kind": "state", "value": v, "solved": True}
                for k, v in self.states.items()]
        rows += [{"name": k, "kind": "input", "value": v, "solved": k in self.free}
                 for k, v in self.inputs.items()]
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None) -> Any:
        """The equilibrium's values as bars (angles in degrees)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3))
        frame = self.to_frame()
        ax.barh(frame["name"], frame["value"], color=["C0" if s else "0.6"
                                                     for s in frame["solved"]])
        ax.set_xlabel("value at the equilibrium [SI units, rad]")
        ax.set_title(f"Equilibrium of model {self.model} (not in the paper)", fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        shown = ", ".join(f"{k} = {v:.4g}" for k, v in {**self.states, **{
            k: self.inputs[k] for k in self.free}}.items())
        return f"Equilibrium({self.model}: {shown}; |f| {self.residual:.1e})"


def _check_names(names: Sequence[str], known: Sequence[str], what: str, model: Model) -> None:
    for name in names:
        if name not in known:
            raise ParameterError(f"{what}: {name!r} is not one of the {what.split('=')[0]} of "
                                 f"model {model.name}" + nearest(name, known)
                                 + f" ({list(known)})")


def trim(model: Model, theta: Any = None, inputs: Mapping[str, float] | None = None,
         free: Sequence[str] = (), fix: Mapping[str, float] | None = None,
         guess: Mapping[str, float] | None = None,
         constants: Mapping[str, float] | None = None, record: Any = None,
         tol: float = 1e-10, max_iter: int = 60) -> Equilibrium:
    """An equilibrium: the states (those not in ``fix``) and the ``free`` inputs at which every
    state equation is zero, by Newton's method with the model's exact Jacobian.

    Parameters
    ----------
    model : Model
        The model.
    theta : mapping, vector or EstimationResult, optional
        Parameter values (default: the model's start values).
    inputs : mapping
        Input values by name (the free ones' starting guesses); others 0.
    free : sequence of str
        Inputs to solve for (trim elevator, thrust, ...); as many as the states in ``fix``.
    fix : mapping
        States held at these values (a trim speed, a flight-path angle's attitude).
    guess : mapping
        Starting values of the states (default 0, or ``fix``).
    constants, record
        Constants by name, or a record that the constants read (see
        :class:`~hp115id.analysis.setting.Setting`).

    Raises
    ------
    hp115id.errors.ParameterError
        For a name the model does not have, a count of unknowns that does not match the
        equations, or no equilibrium found from the guess (one line naming what to change).
    """
    setting = Setting.of(model, theta, inputs, constants, record)
    fix, guess = dict(fix or {}), dict(guess or {})
    _check_names(list(free), model.inputs, "free=inputs", model)
    _check_names(list(fix), model.states, "fix=states", model)
    _check_names(list(guess), model.states, "guess=states", model)
    if not model.states:
        raise ParameterError(f"model {model.name} has no states: it has no equilibrium to trim")
    unknown_states = [s for s in model.states if s not in fix]
    if len(unknown_states) + len(free) != len(model.states):
        raise ParameterError(f"trim: {len(unknown_states) + len(free)} unknowns for "
                             f"{len(model.states)} state equations: fix as many states as "
                             f"inputs are free (fix has {len(fix)}, free has {len(free)})")
    x = np.array([fix.get(s, guess.get(s, 0.0)) for s in model.states])
    u = setting.inputs.copy()
    xi = [model.states.index(s) for s in unknown_states]
    ui = [model.inputs.index(name) for name in free]
    residual, step, done = math.inf, 0, False
    while step < max_iter and not done:
        step += 1
        trial = Setting(model, setting.theta, setting.constants, u)
        f, fx, fu, _ = trial.jacobians(x)
        residual = float(np.max(np.abs(f))) if len(f) else 0.0
        if not np.all(np.isfinite(f)):
            raise ParameterError(f"trim: model {model.name}'s equations are not finite at the "
                                 "guess: give another guess=")
        done = residual <= tol * (1.0 + float(np.max(np.abs(x))))
        if done:
            break
        J = np.hstack([fx[:, xi], fu[:, ui]])
        try:
            delta = np.linalg.lstsq(J, -f, rcond=None)[0]
        except np.linalg.LinAlgError:
            delta = np.full(len(xi) + len(ui), np.nan)
        if not np.all(np.isfinite(delta)):
            break
        x, u = _damped(trial, x, u, xi, ui, np.asarray(delta, dtype=float), residual)
    if not done and not residual <= 1e3 * tol * (1.0 + float(np.max(np.abs(x)))):
        raise TrimError(f"trim: no equilibrium of model {model.name} found from the guess "
                             f"(largest |f| {residual:.3g} after {step} "
                             "steps): give another guess=, fix other states or free other "
                             "inputs")
    return Equilibrium(model.name, dict(zip(model.states, x.tolist(), strict=True)),
                       dict(zip(model.inputs, u.tolist(), strict=True)), list(free),
                       residual, step)


def _damped(setting: Setting, x: FloatArray, u: FloatArray, xi: list[int], ui: list[int],
            delta: FloatArray, residual: float) -> tuple[FloatArray, FloatArray]:
    """The Newton step, halved until the largest ``|f|`` falls (at most 20 halvings)."""
    scale = 1.0
    for _ in range(20):
        nx, nu = x.copy(), u.copy()
        nx[xi] += scale * delta[:len(xi)]
        nu[ui] += scale * delta[len(xi):]
        f = Setting(setting.model, setting.theta, setting.constants, nu).field(nx)
        if np.all(np.isfinite(f)) and float(np.max(np.abs(f))) < residual:
            return nx, nu
        scale /= 2
    return nx, nu


@dataclass(frozen=True, repr=False)
class Modes(Result):
    """A model linearised at a point, and its modes (:func:`modes`).

    Attributes
    ----------
    model : str
        The model's name.
    states, inputs, outputs : list of str
        Names of the rows and columns of ``A, B, C, D``.
    A, B, C, D : ndarray
        ``x' = A x + B u``, ``y = C x + D u`` (perturbations).
    eigenvalues : ndarray
        Of ``A`` (complex, 1/s), sorted by real part, largest first.
    at : dict
        The point (states and inputs).
    """

    model: str
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    eigenvalues: Any
    at: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: the modes' table and the matrices."""
        return {"model": self.model, "modes": self.to_frame().to_dict(orient="records"),
                "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "at": self.at}

    def to_frame(self) -> pd.DataFrame:
        """One row per mode (a complex pair once): ``mode``, ``real_1_s``, ``imag_1_s``,
        ``frequency_hz`` (damped), ``natural_frequency_hz``, ``damping_ratio``,
        ``time_to_double_s`` / ``time_to_half_s``, ``dominant`` (the states that carry it)."""
        _, vectors = np.linalg.eig(self.A) if len(self.A) else (None, np.zeros((0, 0)))
        values = np.linalg.eigvals(self.A) if len(self.A) else np.zeros(0, complex)
        rows = []
        for k, lam in enumerate(values):
            if lam.imag < -1e-12:
                continue  # one row per complex pair
            magnitude = abs(lam)
            weight = np.abs(vectors[:, k])
            order = np.argsort(-weight)
            dominant = [self.states[i] for i in order[:2] if weight[i] > 0.3 * weight[order[0]]]
            rows.append({
                "mode": "oscillatory" if lam.imag > 1e-12 else "real",
                "real_1_s": float(lam.real), "imag_1_s": float(lam.imag),
                "frequency_hz": float(lam.imag) / (2 * math.pi),
                "natural_frequency_hz": magnitude / (2 * math.pi),
                "damping_ratio": float(-lam.real / magnitude) if magnitude > 0 else math.nan,
                "time_to_double_s": math.log(2) / lam.real if lam.real > 0 else math.nan,
                "time_to_half_s": math.log(2) / -lam.real if lam.real < 0 else math.nan,
                "dominant": ", ".join(dominant)})
        frame = pd.DataFrame(rows)
        return frame.sort_values("real_1_s", ascending=False, ignore_index=True) \
            if len(frame) else frame

    def to_control(self) -> Any:
        """The linearisation as a python-control ``StateSpace`` (names kept)."""
        import control

        if self.inputs:
            return control.ss(self.A, self.B, self.C, self.D, states=self.states,
                              inputs=self.inputs, outputs=self.outputs, name=self.model)
        # python-control takes no system without inputs: one that nothing drives
        return control.ss(self.A, np.zeros((len(self.states), 1)), self.C,
                          np.zeros((len(self.outputs), 1)), states=self.states,
                          inputs=["(none)"], outputs=self.outputs, name=self.model)

    def plot(self, ax: Any = None) -> Any:
        """The eigenvalues in the complex plane (1/s)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 4))
        values = np.asarray(self.eigenvalues, dtype=complex)
        ax.plot(values.real, values.imag, "x", ms=8, color="C3", label="eigenvalues of A")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("real part [1/s]")
        ax.set_ylabel("imaginary part [rad/s]")
        ax.set_title(f"Modes of model {self.model} (not in the paper)", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        shown = ", ".join(f"{v.real:.3g}{v.imag:+.3g}j" for v in np.asarray(self.eigenvalues))
        return f"Modes({self.model}: {shown})"


def modes(model: Model, theta: Any = None, at: Equilibrium | Mapping[str, float] | None = None,
          inputs: Mapping[str, float] | None = None,
          constants: Mapping[str, float] | None = None, record: Any = None) -> Modes:
    """The linearisation at a point (an :class:`Equilibrium`, or states by name with
    ``inputs``) and its modes."""
    if isinstance(at, Equilibrium):
        point_states, point_inputs = at.states, {**at.inputs, **(inputs or {})}
    else:
        point_states, point_inputs = dict(at or {}), dict(inputs or {})
    setting = Setting.of(model, theta, point_inputs, constants, record)
    _check_names(list(point_states), model.states, "at=states", model)
    x = np.array([point_states.get(s, 0.0) for s in model.states])
    p = model.backend.point(x, setting.inputs, 0.0, setting.theta, setting.constants,
                            jacobians=True)
    assert p.fx is not None and p.fu is not None and p.hx is not None and p.hu is not None
    values = np.linalg.eigvals(p.fx) if len(p.fx) else np.zeros(0, complex)
    values = values[np.lexsort((values.imag, -values.real))]
    return Modes(model.name, list(model.states), list(model.inputs), list(model.outputs),
                 p.fx, p.fu, p.hx, p.hu, values,
                 {**dict(zip(model.states, x.tolist(), strict=True)),
                  **dict(zip(model.inputs, setting.inputs.tolist(), strict=True))})
