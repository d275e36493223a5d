"""Pseudo-arclength continuation of a model's periodic orbits in any constant, parameter or
held input, from a Hopf point on the equilibrium branch
(:func:`~hp115id.analysis.equilibrium_continuation.continue_equilibria`) or from an orbit.

Unknowns ``(x0, T, lambda)``, the orbit closes (``x(T) - x0 = 0``), the phase condition
``f(x0_prev) . (x0 - x0_prev) = 0`` and the arclength condition, with the monodromy matrix
and ``dx(T)/dlambda`` from the variational equations. A branch starts at a Hopf point: the
first orbit has a small amplitude ``eps`` along the critical eigenvector (``e . (x0 - x_hopf)
= eps`` replaces the arclength condition), the second twice it, and the arclength takes over.
Folds are where ``d lambda / ds`` changes sign; the Floquet multipliers give each orbit's
stability; :attr:`~hp115id.analysis.branches.OrbitBranch.ended` says why a branch stops.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.analysis.branches import ContinuationError, EquilibriumBranch, Hopf, OrbitBranch
from hp115id.analysis.equilibrium_continuation import continue_equilibria, parse_range, varied
from hp115id.analysis.orbit import (
    STEPS,
    PeriodicOrbit,
    Shot,
    neutral_directions,
    orbit_result,
    shoot,
)
from hp115id.analysis.setting import Flow, Setting
from hp115id.errors import ParameterError
from hp115id.model import Model

FloatArray = NDArray[np.float64]


def _scales(shot_samples: FloatArray) -> FloatArray:
    amplitude = 0.5 * np.ptp(shot_samples, axis=0)
    return np.maximum(amplitude, 1e-3 * (1.0 + float(np.max(amplitude))))


def continue_orbits(model: Model, theta: Any = None, vary: str = "",
                    range: Sequence[float] = (0.0, 1.0), points: int = 100,
                    start: PeriodicOrbit | None = None,
                    guess: Mapping[str, float] | None = None,
                    inputs: Mapping[str, float] | None = None,
                    constants: Mapping[str, float] | None = None, record: Any = None,
                    steps: int = STEPS, progress: bool = False) -> OrbitBranch:
    """Follow periodic orbits in ``vary`` over ``range`` (see the module docstring): from
    ``start`` (an orbit at the range's first value) or from the first Hopf point on the
    equilibrium branch over the range (its equilibrium found from ``guess``).

    Raises
    ------
    hp115id.errors.ParameterError
        A name the model does not have, a range that crosses no Hopf point (and no start).
    ContinuationError
        No orbit next to the Hopf point (a branch that fails later ends there, with
        ``ended`` ``"failed"``).
    """
    a, b = parse_range(range, vary)
    equilibria = None
    if start is None:
        equilibria = continue_equilibria(model, theta, vary, (a, b), points, guess, inputs,
                                         constants, record, progress)
        if not equilibria.hopf_points:
            raise ParameterError(f"no Hopf point of model {model.name} for {vary} in "
                                 f"[{min(a, b):g}, {max(a, b):g}]: the equilibrium's stability "
                                 "does not change there (give another range, or start= an "
                                 "orbit)")
        hopf = equilibria.hopf_points[0]
        setting = varied(model, vary, hopf.value, inputs, theta, constants, record)
        first: _Point | tuple[_Point, _Point] = _from_hopf(setting, vary, hopf, steps)
    else:
        setting = varied(model, vary, a, inputs, theta, constants, record)
        first = _shot_with(setting, vary, a, np.array([start.x0[s] for s in model.states]),
                           start.period_s, steps)
    return _follow(setting, model, vary, (a, b), points, first, steps, equilibria, progress)


@dataclass
class _Point:
    x0: FloatArray
    period: float
    value: float
    monodromy: FloatArray
    samples: FloatArray

    def vector(self) -> FloatArray:
        return np.concatenate([self.x0, [self.period, self.value]])


def _shot_with(setting: Setting, vary: str, value: float, x0: FloatArray, period: float,
               steps: int) -> _Point:
    shot = shoot(setting.with_theta(vary, value), x0, period, steps)
    return _Point(shot.x0, shot.period_s, value, shot.flow.monodromy, shot.flow.samples)


def _orbit_newton(setting: Setting, vary: str, z: FloatArray, extra: Any, steps: int,
                  reference: FloatArray) -> _Point | None:
    """Newton on (x0, T, lambda) with the closing, phase and one extra condition
    (``extra(z) -> (residual, gradient)``); None when it fails."""
    n = len(reference)
    for _ in range(25):
        x0, T, value = z[:n], z[n], z[n + 1]
        if not (T > 0 and np.all(np.isfinite(z))):
            return None
        here = setting.with_theta(vary, value)
        try:
            flow = here.flow(x0, T, steps, parameter=vary)
        except ParameterError:
            return None
        assert flow.d_parameter is not None
        phase = here.field(reference)
        extra_r, extra_g = extra(z)
        across = neutral_directions(flow.monodromy, here.field(x0))  # (the flow's own
        # direction at this point: the trivial multiplier's, left out)
        r = np.concatenate([flow.end - x0, [phase @ (x0 - reference), extra_r],
                            across @ (x0 - reference)])
        J = np.zeros((n + 2 + len(across), n + 2))
        J[:n, :n] = flow.monodromy - np.eye(n)
        J[:n, n] = here.field(flow.end)
        J[:n, n + 1] = flow.d_parameter
        J[n, :n] = phase
        J[n + 1] = extra_g
        J[n + 2:, :n] = across
        if float(np.max(np.abs(r[:n]))) < 1e-10 * (1 + float(np.max(np.abs(x0)))) and \
                abs(r[n + 1]) < 1e-10:
            return _Point(x0.copy(), float(T), float(value), flow.monodromy, flow.samples)
        step = np.linalg.lstsq(J, -r, rcond=1e-12)[0]
        z = z + step
    return None


def _from_hopf(setting: Setting, vary: str, hopf: Hopf, steps: int) -> tuple[_Point, _Point]:
    """The branch's first two orbits, of small amplitudes along the critical eigenvector."""
    n = len(hopf.states)
    e = hopf.vector[:n] / np.linalg.norm(hopf.vector[:n])
    scale = 1e-3 * (1.0 + float(np.max(np.abs(hopf.states))))
    found = []
    for eps in (scale, 2 * scale):
        z = np.concatenate([hopf.states + eps * e, [2 * math.pi / hopf.omega, hopf.value]])

        def extra(zz: FloatArray, eps: float = eps) -> tuple[float, FloatArray]:
            return float(e @ (zz[:n] - hopf.states) - eps), np.concatenate([e, [0.0, 0.0]])

        point = _orbit_newton(setting, vary, z, extra, steps, hopf.states + eps * e)
        if point is None:
            raise ContinuationError(f"no orbit found next to the Hopf point at {vary} = "
                                    f"{hopf.value:g}")
        found.append(point)
    return found[0], found[1]


def _secant(setting: Setting, vary: str, a: _Point, b: _Point, scale: FloatArray
            ) -> FloatArray:
    """The unit direction from orbit ``a`` to ``b`` in scaled units, with what moves the
    point only along its orbit (the flow's direction) or along a neutral family taken out of
    its state part: the branch's direction, not the point's sliding."""
    n = len(b.x0)
    d = (b.vector() - a.vector()) / scale
    here = setting.with_theta(vary, b.value)
    f = here.field(b.x0)
    drop = np.vstack([f[None], neutral_directions(b.monodromy, f)]) / scale[:n]
    q, _ = np.linalg.qr(drop.T)
    d[:n] -= q @ (q.T @ d[:n])
    norm = float(np.linalg.norm(d))
    return d / norm if norm > 0 else d


def _scale(point: _Point, span: float) -> FloatArray:
    """The units the arclength is measured in: each state's amplitude on the orbit (at least
    a thousandth of its size), the period, the range of the varied quantity."""
    return np.concatenate([_scales(point.samples), [point.period, span]])


def _follow(setting: Setting, model: Model, vary: str, bounds: tuple[float, float],
            points: int, first: _Point | tuple[_Point, _Point], steps: int,
            equilibria: EquilibriumBranch | None, progress: bool) -> OrbitBranch:
    """Arclength steps from the first orbit(s) until the range is left or ``points`` orbits
    are found. The step grows by 1.3 while Newton converges, at most 30 % of the states'
    amplitudes and two ``points``-th of the range in the varied quantity."""
    a, b = bounds
    span = abs(b - a)
    n = len(model.states)
    orbits = list(first) if isinstance(first, tuple) else [first]
    if len(orbits) == 1:  # a first step in the varied quantity alone
        tangent = np.zeros(n + 2)
        tangent[-1] = math.copysign(1.0, b - a)
    else:
        tangent = _secant(setting, vary, orbits[0], orbits[1], _scale(orbits[1], span))
    ds = 0.1
    folds: list[float] = []
    bar = tqdm(total=points, desc="orbits", leave=False, disable=not progress)
    while len(orbits) < points:
        bar.update(1)
        last = orbits[-1]
        scale = _scale(last, span)
        limit = 2.0 / max(points, 2) / max(abs(tangent[-1]), 1e-12)
        ds = min(ds, 0.3, limit)
        try:
            point, ds = _next_orbit(setting, vary, last, tangent, scale, ds, steps)
        except ContinuationError:
            ended = "failed"
            break
        new_tangent = _secant(setting, vary, last, point, scale)
        if np.sign(new_tangent[-1]) != np.sign(tangent[-1]) and len(orbits) > 2:
            folds.append(_refined_fold(setting, vary, orbits[-2], last, tangent, scale,
                                       float(np.linalg.norm((point.vector() - last.vector())
                                                            / scale)), steps))
        tangent = new_tangent
        orbits.append(point)
        ended = _end_of(orbits, a, b, span)
        if ended:
            break
    else:
        ended = "points"
    bar.close()
    rows = []
    for point in orbits:
        result = orbit_result(setting.with_theta(vary, point.value),
                              Shot(point.x0, point.period, _as_flow(point), 0, 0.0))
        rows.append({vary: point.value, **result.row()})
    frame = pd.DataFrame(rows)
    hopf = [] if equilibria is None else [equilibria.hopf[0]]
    return OrbitBranch(model.name, vary, frame, folds, hopf, equilibria, ended)


def _end_of(orbits: list[_Point], a: float, b: float, span: float) -> str:
    """Why the branch ends after its last orbit (:attr:`OrbitBranch.ended`), or ``""``."""
    last = orbits[-1]
    if (last.value - max(a, b)) > 1e-12 or (min(a, b) - last.value) > 1e-12:
        return "range"
    if last.period > 20 * orbits[0].period:
        return "period"
    if len(orbits) > 10:  # creeping: neither the quantity nor the orbit's size moves
        tail = orbits[-10:]
        values = [o.value for o in tail]
        spreads = np.array([np.ptp(o.samples, axis=0) for o in tail])
        size = np.max(spreads, axis=0)
        if max(values) - min(values) < 1e-4 * span and \
                np.all(np.ptp(spreads, axis=0) <= 1e-2 * np.maximum(size, 1e-300)):
            return "stalled"
    return ""


def _refined_fold(setting: Setting, vary: str, before: _Point, last: _Point,
                  tangent: FloatArray, scale: FloatArray, ds: float, steps: int) -> float:
    """The fold between ``last`` and the step after it: small steps across it (a tenth of
    the step that found it), the vertex of the parabola through the three nearest."""
    points, t = [before, last], tangent
    small = ds / 10
    for _ in range(30):
        try:
            nxt, _ = _next_orbit(setting, vary, points[-1], t, scale, small, steps)
        except ContinuationError:
            break
        t_new = (nxt.vector() - points[-1].vector()) / scale
        t_new /= np.linalg.norm(t_new)
        points.append(nxt)
        if np.sign(t_new[-1]) != np.sign(t[-1]):
            return _turning_value(points[-3], points[-2], points[-1], scale)
        t = t_new
    return _turning_value(before, last, points[-1], scale)


def _turning_value(a: _Point, b: _Point, c: _Point, scale: FloatArray) -> float:
    """The fold's value of the varied quantity: the vertex of the parabola through three
    orbits about the turn, against their arclength."""
    s1 = float(np.linalg.norm((b.vector() - a.vector()) / scale))
    s2 = s1 + float(np.linalg.norm((c.vector() - b.vector()) / scale))
    coefficients = np.polyfit([0.0, s1, s2], [a.value, b.value, c.value], 2)
    if coefficients[0] == 0:
        return b.value
    vertex = -coefficients[1] / (2 * coefficients[0])
    return float(np.polyval(coefficients, min(max(vertex, 0.0), s2)))


def _as_flow(point: _Point) -> Flow:
    return Flow(point.samples[-1], point.monodromy, None, point.samples)


def _next_orbit(setting: Setting, vary: str, last: _Point, tangent: FloatArray,
                scale: FloatArray, ds: float, steps: int) -> tuple[_Point, float]:
    """Predictor along the tangent (in scaled units), Newton with the arclength condition;
    the step halved when Newton fails, lengthened when it converges."""
    base = last.vector()
    for _ in range(10):
        predicted = base + ds * tangent * scale

        def extra(z: FloatArray, predicted: FloatArray = predicted) -> tuple[float, FloatArray]:
            return float(tangent @ ((z - predicted) / scale)), tangent / scale

        point = _orbit_newton(setting, vary, predicted, extra, steps, last.x0)
        if point is not None:
            return point, 1.3 * ds
        ds /= 2
    raise ContinuationError(f"the orbit branch could not be followed past {vary} = "
                            f"{last.value:g} (Newton failed on ten halvings of the step)")
