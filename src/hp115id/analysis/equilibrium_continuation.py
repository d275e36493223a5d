"""Pseudo-arclength continuation of a model's equilibria in any constant, parameter or held
input (the quantity varied is made a parameter of the model,
:meth:`hp115id.Model.with_parameter`, so its derivatives are exact).

Unknowns ``(x, lambda)``, ``f(x, lambda) = 0`` and the arclength condition; the stability
from the eigenvalues of ``f_x``, Hopf points where a complex pair crosses the imaginary axis
(located by the secant method on its real part), folds where the tangent's component in
``lambda`` changes sign (located by regula falsi on it).
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.analysis.branches import ContinuationError, EquilibriumBranch, Hopf
from hp115id.analysis.setting import Setting, named_values
from hp115id.errors import ParameterError
from hp115id.model import Model

FloatArray = NDArray[np.float64]


def varied(model: Model, vary: str, start: float, inputs: Mapping[str, float] | None,
            theta: Any, constants: Mapping[str, float] | None, record: Any
            ) -> Setting:
    """The model with ``vary`` a parameter, at ``start``."""
    held = dict(inputs or {})
    held.pop(vary, None)
    made = model.with_parameter(vary, start)
    values = dict(named_values(theta, model))
    values[vary] = start
    return Setting.of(made, {k: v for k, v in values.items() if k in made.parameters}, held,
                      {k: v for k, v in (constants or {}).items() if k != vary}, record)


def parse_range(value: Sequence[float], vary: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"range of {vary}: give (FROM, TO), not {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        raise ParameterError(f"range of {vary}: FROM and TO must be finite and differ, got "
                             f"({a}, {b})")
    return a, b


def _equilibrium_at(setting: Setting, guess: FloatArray) -> FloatArray:
    """Newton on ``f(x) = 0`` at a fixed setting."""
    x = guess.copy()
    for _ in range(50):
        f, fx, _, _ = setting.jacobians(x)
        if float(np.max(np.abs(f))) < 1e-11 * (1 + float(np.max(np.abs(x)))):
            return x
        delta = np.linalg.lstsq(fx, -f, rcond=None)[0]
        x = x + delta
        if not np.all(np.isfinite(x)):
            break
    raise ContinuationError("no equilibrium found from the guess at the range's start: give "
                            "guess= states nearer one")


def _eigen_summary(fx: FloatArray) -> tuple[Any, float, float]:
    values = np.linalg.eigvals(fx) if len(fx) else np.zeros(0, complex)
    largest = float(np.max(values.real)) if len(values) else -math.inf
    pairs = values[values.imag > 1e-9]
    freq = float(pairs[np.argmax(pairs.real)].imag / (2 * math.pi)) if len(pairs) else math.nan
    return values, largest, freq


def _pair_real(fx: FloatArray) -> float:
    """The largest real part among the oscillatory eigenvalues (the Hopf test function)."""
    values = np.linalg.eigvals(fx)
    pairs = values[np.abs(values.imag) > 1e-9]
    return float(np.max(pairs.real)) if len(pairs) else -math.inf


def continue_equilibria(model: Model, theta: Any = None, vary: str = "", range: Sequence[float]
                        = (0.0, 1.0), points: int = 100,
                        guess: Mapping[str, float] | None = None,
                        inputs: Mapping[str, float] | None = None,
                        constants: Mapping[str, float] | None = None, record: Any = None,
                        progress: bool = False) -> EquilibriumBranch:
    """Follow an equilibrium in ``vary`` over ``range`` (see the module docstring).

    Parameters
    ----------
    model : Model
        The model.
    theta : mapping, vector or EstimationResult, optional
        The other parameters' values.
    vary : str
        A parameter, constant or held input of the model.
    range : (float, float)
        Where to follow it, from the first value (which may be the larger).
    points : int
        About how many points (the step adapts).
    guess : mapping
        States near the equilibrium at the range's start (default 0).
    """
    a, b = parse_range(range, vary)
    setting = varied(model, vary, a, inputs, theta, constants, record)
    x = _equilibrium_at(setting, np.array([float((guess or {}).get(s, 0.0))
                                           for s in model.states]))
    index = setting.model.parameters.index(vary)
    direction = math.copysign(1.0, b - a)
    ds = abs(b - a) / max(points, 2)
    y = np.concatenate([x, [a]])
    tangent = np.zeros_like(y)
    tangent[-1] = direction
    rows, folds, hopf_points = [], [], []
    previous_pair: float | None = None
    previous: tuple[FloatArray, FloatArray] | None = None  # the last point and its tangent
    bar = tqdm(total=points * 3, desc="equilibria", leave=False, disable=not progress)
    for _ in builtins.range(points * 3):  # ``range`` is the argument here
        bar.update(1)
        here = setting.with_theta(vary, y[-1])
        _, fx, _, fp = here.jacobians(y[:-1])
        _, largest, freq = _eigen_summary(fx)
        rows.append({vary: float(y[-1]), **dict(zip(model.states, y[:-1].tolist(),
                                                     strict=True)),
                     "max_real_1_s": largest, "frequency_hz": freq,
                     "stable": bool(largest < 0)})
        pair = _pair_real(fx)
        if previous_pair is not None and np.sign(pair) != np.sign(previous_pair) and \
                math.isfinite(pair) and math.isfinite(previous_pair):
            hopf_points.append(_locate_hopf(setting, vary, rows[-2], rows[-1], model))
        previous_pair = pair
        J = np.hstack([fx, fp[:, [index]]])
        tangent = _tangent(J, tangent)
        if previous is not None and np.sign(tangent[-1]) != np.sign(previous[1][-1]):
            folds.append(_equilibrium_fold(setting, vary, index, previous[0], previous[1],
                                           float(previous[1] @ (y - previous[0]))))
        previous = (y.copy(), tangent.copy())
        if (y[-1] - b) * direction >= 0 or len(rows) >= points + 1:
            break
        y, ds = _corrector(setting, vary, index, y, tangent, min(ds, 2 * abs(b - a) / points))
        if (y[-1] - a) * direction < -abs(b - a) * 1e-9 and len(rows) > 2:
            break
    bar.close()
    frame = pd.DataFrame(rows)
    return EquilibriumBranch(model.name, vary, frame, folds, [h.value for h in hopf_points],
                             hopf_points)


def _equilibrium_fold(setting: Setting, vary: str, index: int, y: FloatArray,
                      tangent: FloatArray, span: float) -> float:
    """The fold between the point ``y`` (its tangent ``tangent``) and the next one, ``span``
    along the tangent: where the branch's tangent has no component in the varied quantity,
    by regula falsi (Illinois) on that component against the arclength."""
    def component(s: float) -> tuple[float, float]:
        z = _on_branch(setting, vary, index, y, tangent, s)
        if z is None:
            raise ContinuationError("the equilibrium branch's fold could not be located")
        here = setting.with_theta(vary, z[-1])
        _, fx, _, fp = here.jacobians(z[:-1])
        return float(_tangent(np.hstack([fx, fp[:, [index]]]), tangent)[-1]), float(z[-1])

    a, (ga, value) = 0.0, (float(tangent[-1]), float(y[-1]))
    b, (gb, _) = span, component(span)
    side = 0
    for _ in range(60):
        c = (a * gb - b * ga) / (gb - ga) if gb != ga else 0.5 * (a + b)
        gc, value = component(c)
        if abs(gc) < 1e-13 or abs(b - a) < 1e-13 * (1 + abs(span)):
            break
        if np.sign(gc) == np.sign(gb):
            b, gb = c, gc
            if side == -1:
                ga /= 2
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb /= 2
            side = 1
    return value


def _tangent(J: FloatArray, previous: FloatArray) -> FloatArray:
    """The null vector of ``J`` (n x n+1), oriented along the previous tangent."""
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    t = t / np.linalg.norm(t)
    return t if float(t @ previous) >= 0 else -t


def _on_branch(setting: Setting, vary: str, index: int, y: FloatArray, tangent: FloatArray,
               ds: float) -> FloatArray | None:
    """The branch's point ``ds`` along ``tangent`` from ``y`` (Newton with the arclength
    condition), or None when Newton fails."""
    z = y + ds * tangent
    for _ in range(20):
        here = setting.with_theta(vary, z[-1])
        f, fx, _, fp = here.jacobians(z[:-1])
        J = np.vstack([np.hstack([fx, fp[:, [index]]]), tangent[None]])
        r = np.concatenate([f, [tangent @ (z - y) - ds]])
        if not np.all(np.isfinite(r)):
            return None
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        z = z + step
        if float(np.max(np.abs(step))) < 1e-12 * (1 + float(np.max(np.abs(z)))):
            return z
    return None


def _corrector(setting: Setting, vary: str, index: int, y: FloatArray, tangent: FloatArray,
               ds: float) -> tuple[FloatArray, float]:
    """The next point of the branch (:func:`_on_branch`); the step halved when Newton fails,
    lengthened when it converges."""
    for _ in range(12):
        z = _on_branch(setting, vary, index, y, tangent, ds)
        if z is not None:
            return z, ds * 1.3
        ds /= 2
    raise ContinuationError("the equilibrium branch could not be followed (Newton failed on "
                            "twelve halvings of the step)")


def _locate_hopf(setting: Setting, vary: str, left: dict[str, Any], right: dict[str, Any],
                 model: Model) -> Hopf:
    """The Hopf point between two points of the branch, by the secant method on the
    crossing pair's real part (the equilibrium re-solved at each trial value)."""
    def at(value: float, x: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        here = setting.with_theta(vary, value)
        x = _equilibrium_at(here, x)
        _, fx, _, _ = here.jacobians(x)
        return _pair_real(fx), x, fx

    x_left = np.array([left[s] for s in model.states])
    x_right = np.array([right[s] for s in model.states])
    a, b = left[vary], right[vary]
    fa, _, _ = at(a, x_left)
    fb, x, fx = at(b, x_right)
    for _ in range(60):
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        fc, x, fx = at(c, x)
        a, fa, b, fb = b, fb, c, fc
        if abs(fc) < 1e-12 or abs(b - a) < 1e-14 * (1 + abs(b)):
            break
    values, vectors = np.linalg.eig(fx)
    k = int(np.argmin(np.abs(values.real) + 1e6 * (values.imag <= 0)))
    v = vectors[:, k]
    return Hopf(float(b), x, float(abs(values[k].imag)), np.concatenate([v.real, v.imag]))
