"""Exact periodic orbits of any model by shooting: Newton's method on ``x(T; x0) - x0 = 0``
with a phase condition, the monodromy matrix ``dx(T)/dx0`` from the variational equations of
the model's exact Jacobian (integrated with the orbit by the compiled RK4), the Floquet
multipliers its eigenvalues.

The phase condition fixes where on the orbit ``x0`` lies: ``f(x_ref) . (x0 - x_ref) = 0``,
the plane through the last iterate across the flow. One multiplier is always 1 (a shift
along the orbit); the orbit is stable when every other lies inside the unit circle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.analysis.setting import Flow, Setting
from hp115id.errors import ComputationError, ParameterError
from hp115id.model import Model
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]

#: RK4 steps per period (the error of an orbit's period and amplitudes about 1e-8 relative for
#: a smooth cycle; see tests/test_orbits.py).
STEPS = 400


class ShootingError(ComputationError):
    """Newton's method on the orbit did not converge (a computation that failed)."""


@dataclass(frozen=True)
class Shot:
    """A converged orbit: the point ``x0`` on the phase plane, the period, the flow over it,
    the Newton steps and the residual."""

    x0: FloatArray
    period_s: float
    flow: Flow
    iterations: int
    residual: float


def shoot(setting: Setting, x0: FloatArray, period_s: float, steps: int = STEPS,
          tol: float = 1e-10, max_iter: int = 40) -> Shot:
    """Newton's method on the orbit from a guess (see the module docstring); a step that
    does not reduce the closing error is halved, and the accepted step's flow (with its
    monodromy) is the next iteration's."""
    x, T = np.asarray(x0, dtype=float).copy(), float(period_s)
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"the period's guess must be > 0 s, got {period_s!r}")
    n = len(x)
    flow = _flow(setting, x, T, steps)
    residual = _closing(flow, x)
    spread0 = _spread(flow)
    for iteration in range(1, max_iter + 1):
        if residual < tol:
            if _spread(flow) < COLLAPSE * spread0:
                raise ShootingError("the shooting converged to an equilibrium, not a cycle "
                                    f"(the orbit shrank from {spread0:.3g} to "
                                    f"{_spread(flow):.3g}): give a guess on the cycle, or "
                                    "there is none here")
            return Shot(x, T, flow, iteration, residual)
        reference = setting.field(x)
        across = neutral_directions(flow.monodromy, reference)
        J = np.zeros((n + 1 + len(across), n + 1))
        J[:n, :n] = flow.monodromy - np.eye(n)
        J[:n, n] = setting.field(flow.end)
        J[n, :n] = reference
        J[n + 1:, :n] = across
        rhs = np.concatenate([x - flow.end, np.zeros(1 + len(across))])
        delta = np.linalg.lstsq(J, rhs, rcond=1e-12)[0]  # minimum norm: no drift along a
        # neutral direction (a symmetry: the paper's phi and psi enter only as one combination)
        largest, size = float(np.max(np.abs(delta[:n]))), MAX_STEP * _spread(flow)
        if size > 0 and largest > size:  # a step of at most a third of the orbit's size:
            delta *= size / largest      # never a leap onto the equilibrium inside it
        x, T, flow, residual = _halved(setting, x, T, delta, residual, steps)
    raise ShootingError(f"the periodic orbit did not converge in {max_iter} Newton steps "
                        f"(closing error {residual:.3g} of the state): give a guess nearer the "
                        "cycle (a simulated or recorded cycle, guess=TimeHistory)")


#: The largest Newton step on the orbit's point, as a fraction of the orbit's spread (the
#: largest max - min of a state over the period): an equilibrium inside a cycle also closes
#: the shooting equations, and an unlimited step can land on it.
MAX_STEP = 1.0 / 3.0
#: An orbit whose spread fell below this fraction of its guess's converged to an equilibrium.
COLLAPSE = 1e-6


def _spread(flow: Flow) -> float:
    return float(np.max(np.ptp(flow.samples, axis=0)))


def neutral_directions(monodromy: FloatArray, along: FloatArray) -> FloatArray:
    """Directions (rows, orthonormal) in which the orbit is neutral besides the flow itself:
    the null space of ``M - I`` with the flow's direction ``along`` taken out. A symmetry or
    a conserved quantity makes a family of orbits; a condition across each of these picks
    one (the paper's Eqs. 1a-1e: phi and psi enter only as one combination)."""
    n = len(monodromy)
    _, singular, vt = np.linalg.svd(monodromy - np.eye(n))
    null = vt[singular < NEUTRAL * (1.0 + float(np.max(np.abs(monodromy))))]
    if not len(null):  # (the trivial direction is in it only when the integration keeps
        return np.zeros((0, n))  # its multiplier 1 to rounding as well)
    f = along / (np.linalg.norm(along) or 1.0)
    rest = null - np.outer(null @ f, f)
    _, s, wt = np.linalg.svd(rest, full_matrices=False)
    return wt[s > 0.1]


def _closing(flow: Flow, x: FloatArray) -> float:
    return float(np.max(np.abs(flow.end - x)) / (1.0 + np.max(np.abs(x))))


def _flow(setting: Setting, x: FloatArray, T: float, steps: int) -> Flow:
    try:
        return setting.flow(x, T, steps)
    except ParameterError as exc:
        raise ShootingError(f"the orbit's integration failed: {exc}") from None


def _halved(setting: Setting, x: FloatArray, T: float, delta: FloatArray, residual: float,
            steps: int) -> tuple[FloatArray, float, Flow, float]:
    """The Newton step, halved while the closing error grows (or the period goes negative):
    the new point, its period, its flow and its closing error."""
    scale, n = 1.0, len(x)
    best: tuple[FloatArray, float, Flow, float] | None = None
    for _ in range(12):
        nx, nT = x + scale * delta[:n], T + scale * delta[n]
        if nT > 0 and np.all(np.isfinite(nx)):
            try:
                flow = setting.flow(nx, nT, steps)
            except ParameterError:
                flow = None
            if flow is not None and np.all(np.isfinite(flow.end)):
                trial = _closing(flow, nx)
                best = (nx, nT, flow, trial)
                if trial < residual:
                    return best
        scale /= 2
    if best is None:
        raise ShootingError("the orbit's integration failed at every step of Newton's method: "
                            "give a guess nearer the cycle")
    return best


#: Multipliers this near 1 (relative) are neutral: those of a symmetry or a conserved
#: quantity (a family of orbits), which the discrete flow keeps to rounding; no instability.
#: The trivial multiplier (a shift along the orbit, 1 only to the integration's error) is the
#: one whose eigenvector lies along the flow.
NEUTRAL = 1e-9


def floquet(monodromy: FloatArray, along: FloatArray | None = None
            ) -> tuple[Any, float, bool, int]:
    """The multipliers (sorted by modulus, largest first), the largest modulus of those
    neither trivial nor neutral (0 when none), whether the orbit is stable (every one of them
    inside the unit circle) and how many neutral ones there are besides the trivial one."""
    values, vectors = np.linalg.eig(monodromy)
    near = np.abs(values - 1.0) < 1e-3
    if along is not None and near.any() and np.linalg.norm(along) > 0:
        f = along / np.linalg.norm(along)
        alignment = np.abs(f @ vectors) / np.linalg.norm(vectors, axis=0)
        trivial = int(np.argmax(np.where(near, alignment, -1.0)))
    else:
        trivial = int(np.argmin(np.abs(values - 1.0)))
    neutral = np.abs(values - 1.0) < NEUTRAL * (1.0 + float(np.max(np.abs(monodromy))))
    neutral[trivial] = False
    keep = ~neutral
    keep[trivial] = False
    others = values[keep]
    largest = float(np.max(np.abs(others))) if len(others) else 0.0
    return (values[np.argsort(-np.abs(values))], largest, largest < 1.0, int(neutral.sum()))


@dataclass(frozen=True, repr=False)
class PeriodicOrbit(Result):
    """An exact periodic orbit of a model (:func:`periodic_orbit`).

    Attributes
    ----------
    model : str
        The model's name.
    states : list of str
        State names.
    period_s : float
        The period.
    x0 : dict
        The orbit's point on the phase plane.
    time_s, samples : ndarray
        The orbit over one period: times (steps + 1,) and states (steps + 1, n).
    multipliers : ndarray
        Floquet multipliers (complex), largest modulus first.
    multiplier_max : float
        The largest modulus but for the trivial multiplier and the neutral ones (those of a
        symmetry, 1 to rounding: :data:`NEUTRAL`).
    stable : bool
        Whether every multiplier but the neutral ones lies inside the unit circle.
    iterations : int
        Newton steps.
    parameters : dict
        The parameter values the orbit is of.
    """

    model: str
    states: list[str]
    period_s: float
    x0: dict[str, float]
    time_s: FloatArray
    samples: FloatArray
    multipliers: Any
    multiplier_max: float
    stable: bool
    iterations: int
    parameters: dict[str, float] = field(default_factory=dict)
    neutral: int = 0

    def amplitudes(self) -> dict[str, float]:
        """``amp_<state>``: half of (max - min) over the orbit, the extremes refined by a
        parabola through the three samples about each."""
        return {f"amp_{s}": 0.5 * (_extreme(self.samples[:, i], max)
                                   - _extreme(self.samples[:, i], min))
                for i, s in enumerate(self.states)}

    def peaks(self) -> dict[str, float]:
        """``peak_<state>``: the largest ``|x|`` over the orbit."""
        return {f"peak_{s}": max(abs(_extreme(self.samples[:, i], max)),
                                 abs(_extreme(self.samples[:, i], min)))
                for i, s in enumerate(self.states)}

    def harmonic(self, state: str) -> float:
        """The first-harmonic amplitude of a state over the orbit (the averaging method's and
        the paper's measure of amplitude)."""
        x = self.samples[:-1, self.states.index(state)]
        return float(2.0 * abs(np.fft.rfft(x)[1]) / len(x))

    def harmonics(self) -> dict[str, float]:
        """``harmonic_<state>``: every state's first-harmonic amplitude."""
        return {f"harmonic_{s}": self.harmonic(s) for s in self.states}

    def row(self) -> dict[str, Any]:
        """The orbit as one row of a branch's table."""
        return {"period_s": self.period_s, **self.amplitudes(), **self.peaks(),
                **self.harmonics(), "multiplier_max": self.multiplier_max,
                "stable": self.stable}

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"model": self.model, **self.row(), "frequency_hz": 1.0 / self.period_s,
                "x0": self.x0, "multipliers": [[float(m.real), float(m.imag)]
                                               for m in np.asarray(self.multipliers)],
                "neutral_multipliers": self.neutral, "iterations": self.iterations,
                "parameters": self.parameters}

    def to_frame(self) -> pd.DataFrame:
        """One row: ``period_s``, ``amp_<state>``, ``peak_<state>``, ``harmonic_<state>``,
        ``multiplier_max``, ``stable`` (the columns of a branch's rows)."""
        return pd.DataFrame([self.row()])

    def plot(self, ax: Any = None) -> Any:
        """The states over one period."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 3.5))
        for i, s in enumerate(self.states):
            ax.plot(self.time_s, self.samples[:, i], label=s)
        ax.set_xlabel("time over one period [s]")
        ax.set_ylabel("state [SI units, rad]")
        kind = "stable" if self.stable else "unstable"
        ax.set_title(f"Periodic orbit of model {self.model}: {self.period_s:.4g} s, {kind} "
                     "(not in the paper)", fontsize=9)
        ax.legend(fontsize=7, ncol=2)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        amps = ", ".join(f"{k} = {v:.4g}" for k, v in self.amplitudes().items())
        return (f"PeriodicOrbit({self.model}: period {self.period_s:.5g} s, "
                f"{'stable' if self.stable else 'unstable'} (largest multiplier "
                f"{self.multiplier_max:.4g}); {amps})")


def _extreme(x: FloatArray, which: Any) -> float:
    """The extreme of a periodic sequence, refined by a parabola through its neighbours."""
    y = x[:-1] if len(x) > 2 and abs(x[0] - x[-1]) <= 1e-9 * (1 + abs(x[0])) else x
    k = int(np.argmax(y) if which is max else np.argmin(y))
    a, b, c = y[k - 1], y[k], y[(k + 1) % len(y)]
    curvature = a - 2 * b + c
    if curvature == 0:
        return float(b)
    return float(b - (c - a) ** 2 / (8 * curvature))


def orbit_result(setting: Setting, shot: Shot) -> PeriodicOrbit:
    """A converged shot as a :class:`PeriodicOrbit`."""
    values, largest, stable, neutral = floquet(shot.flow.monodromy, setting.field(shot.x0))
    n_steps = len(shot.flow.samples) - 1
    model = setting.model
    return PeriodicOrbit(model.name, list(model.states), shot.period_s,
                         dict(zip(model.states, shot.x0.tolist(), strict=True)),
                         np.linspace(0.0, shot.period_s, n_steps + 1), shot.flow.samples,
                         values, largest, stable, shot.iterations,
                         dict(zip(model.parameters, setting.theta.tolist(), strict=True)),
                         neutral)


def guess_from_motion(model: Model, motion: Any) -> tuple[FloatArray, float]:
    """A point and a period from a simulated or recorded cycle (a TimeHistory or a frame with
    ``time`` and the states, as such or as ``state_<name>``): the last full cycles of the
    state that moves most, between its upward crossings of its mean."""
    frame = motion.frame if hasattr(motion, "frame") else motion
    if not isinstance(frame, pd.DataFrame) or "time" not in frame:
        raise ParameterError("guess: a TimeHistory or a frame with 'time' and the states")
    columns = []
    for s in model.states:
        name = f"state_{s}" if f"state_{s}" in frame else s
        if name not in frame:
            raise ParameterError(f"guess: the motion has no channel {s!r} (or state_{s})")
        columns.append(frame[name].to_numpy(dtype=float))
    X, t = np.column_stack(columns), frame["time"].to_numpy(dtype=float)
    tail = X[len(X) // 2:]
    j = int(np.argmax(np.std(tail, axis=0)))
    signal = X[:, j] - np.mean(tail[:, j])
    up = np.flatnonzero((signal[:-1] < 0) & (signal[1:] >= 0))
    up = up[up >= len(X) // 2]
    if len(up) < 3:
        raise ParameterError("guess: the motion holds fewer than two cycles in its second half "
                             "(simulate it longer, or give guess= states and period_s=)")
    period = float(np.mean(np.diff(t[up])))
    return X[up[-2]].copy(), period


def periodic_orbit(model: Model, theta: Any = None, guess: Any = None,
                   period_s: float | None = None, inputs: Mapping[str, float] | None = None,
                   constants: Mapping[str, float] | None = None, record: Any = None,
                   steps: int = STEPS, tol: float = 1e-10) -> PeriodicOrbit:
    """An exact periodic orbit by shooting (see the module docstring).

    Parameters
    ----------
    model : Model
        The model.
    theta : mapping, vector or EstimationResult, optional
        Parameter values (default: the model's start values).
    guess : mapping, PeriodicOrbit or TimeHistory
        A point near the cycle (states by name, and ``period_s`` there or as the argument),
        an orbit found before, or a simulated or recorded motion that has settled into the
        cycle.
    period_s : float, optional
        The period's guess (with a mapping ``guess``).
    inputs, constants, record
        Inputs held, constants, or a record the constants read.
    steps : int
        RK4 steps per period.

    Raises
    ------
    hp115id.errors.ParameterError
        A guess that is not one (exit code 2 from the command line).
    ShootingError
        Newton's method did not converge (a computation that failed: exit code 1).
    """
    setting = Setting.of(model, theta, inputs, constants, record)
    x0, T = _initial(model, guess, period_s)
    shot = shoot(setting, x0, T, steps, tol)
    if _spread(shot.flow) <= 1e-12 * (1.0 + float(np.max(np.abs(shot.x0)))):
        raise ShootingError("the shooting converged to an equilibrium, not a cycle: give a "
                            "guess on the cycle")
    return orbit_result(setting, shot)


def _initial(model: Model, guess: Any, period_s: float | None) -> tuple[FloatArray, float]:
    if isinstance(guess, PeriodicOrbit):
        return np.array([guess.x0[s] for s in model.states]), float(period_s or guess.period_s)
    if isinstance(guess, Mapping):
        guess = dict(guess)
        given = guess.pop("period_s", None)
        period_s = period_s if period_s is not None else given
        unknown = [k for k in guess if k not in model.states]
        if unknown:
            raise ParameterError(f"guess: {unknown[0]!r} is not a state of model {model.name} "
                                 f"(states: {list(model.states)})")
        if period_s is None:
            raise ParameterError("guess: with states by name, give the period's guess "
                                 "(period_s=)")
        return np.array([float(guess.get(s, 0.0)) for s in model.states]), float(period_s)
    if guess is None:
        raise ParameterError("guess: give a point near the cycle (states and period_s), an "
                             "orbit, or a simulated motion that has settled into it")
    x0, T = guess_from_motion(model, guess)
    return x0, float(period_s or T)
