"""Pseudo-arclength continuation of equilibria and periodic orbits of any model in any
constant, parameter or held input (the quantity varied is made a parameter of the model,
:meth:`hp115id.Model.with_parameter`, so its derivatives are exact).

Equilibria: unknowns ``(x, lambda)``, ``f(x, lambda) = 0`` and the arclength condition;
the stability from the eigenvalues of ``f_x``, Hopf points where a complex pair crosses the
imaginary axis (located by the secant method on its real part), folds where ``d lambda / ds``
changes sign.

Orbits: unknowns ``(x0, T, lambda)``, the orbit closes (``x(T) - x0 = 0``), the phase
condition ``f(x0_prev) . (x0 - x0_prev) = 0`` and the arclength condition, with the
monodromy matrix and ``dx(T)/dlambda`` from the variational equations. A branch starts at a
Hopf point: the first orbit has a small amplitude ``eps`` along the critical eigenvector
(``e . (x0 - x_hopf) = eps`` replaces the arclength condition), the second twice it, and the
arclength takes over. Folds are where ``d lambda / ds`` changes sign; the Floquet
multipliers give each orbit's stability.
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.analysis.orbit import (
    STEPS,
    PeriodicOrbit,
    Shot,
    neutral_directions,
    orbit_result,
    shoot,
)
from hp115id.analysis.setting import Flow, Setting
from hp115id.errors import ComputationError, ParameterError
from hp115id.model import Model
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]


class ContinuationError(ComputationError):
    """A branch could not be followed (a computation that failed)."""


@dataclass(frozen=True)
class Hopf:
    """A Hopf point: the varied quantity's value, the equilibrium, the crossing pair's
    frequency and its critical eigenvector (real and imaginary parts)."""

    value: float
    states: FloatArray
    omega: float
    vector: FloatArray


@dataclass(frozen=True, repr=False)
class EquilibriumBranch(Result):
    """A branch of equilibria (:func:`continue_equilibria`).

    Attributes
    ----------
    model, vary : str
        The model's name and the quantity varied.
    frame : pandas.DataFrame
        One row per point: the varied quantity (its name), every state, ``max_real_1_s``
        (the largest real part of the eigenvalues), ``frequency_hz`` of the least damped
        oscillatory pair, ``stable``.
    folds : list of float
        Values of the varied quantity at folds.
    hopf : list of float
        Values at Hopf points.
    """

    model: str
    vary: str
    frame: pd.DataFrame
    folds: list[float]
    hopf: list[float]
    hopf_points: list[Hopf] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"model": self.model, "vary": self.vary, "folds": self.folds,
                "hopf": self.hopf, "points": self.frame.to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """The branch's points."""
        return self.frame.copy()

    def plot(self, ax: Any = None, state: str | None = None) -> Any:
        """A state against the varied quantity, stable solid, unstable dashed, Hopf points
        marked."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        name = state or next(c for c in self.frame.columns
                             if c not in (self.vary, "max_real_1_s", "frequency_hz", "stable"))
        _stability_lines(ax, self.frame[self.vary], self.frame[name], self.frame["stable"],
                         "C0", "equilibria")
        for value in self.hopf:
            ax.axvline(value, color="C3", lw=0.8, ls=":")
        ax.set_xlabel(f"{self.vary} [model units]")
        ax.set_ylabel(f"{name} at the equilibrium [SI units, rad]")
        ax.set_title(f"Equilibria of model {self.model} (stable solid, unstable dashed; Hopf "
                     "dotted)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)


@dataclass(frozen=True, repr=False)
class OrbitBranch(Result):
    """A branch of periodic orbits (:func:`continue_orbits`): the bifurcation diagram.

    Attributes
    ----------
    model, vary : str
        The model's name and the quantity varied.
    frame : pandas.DataFrame
        One row per orbit: the varied quantity (its name), ``period_s``, ``amp_<state>``
        (half of max - min), ``peak_<state>`` (largest ``|x|``), ``harmonic_<state>`` (the
        first-harmonic amplitude, the paper's measure), ``multiplier_max``, ``stable``.
    folds : list of float
        Values of the varied quantity at folds (where two cycles meet).
    hopf : list of float
        Values at the Hopf points the branch started from.
    equilibria : EquilibriumBranch or None
        The equilibrium branch the Hopf points were found on.
    ended : str
        Why the branch ends: ``"range"`` (it left the range), ``"points"`` (``points``
        orbits found), ``"period"`` (the period grew past 20 times the first's),
        ``"stalled"`` (ten orbits moved the varied quantity by under 1e-4 of the range and
        no state's max - min by a per cent: the period growing without bound as the cycle
        meets a saddle, a homoclinic orbit, is the usual reason; :attr:`ended_note` says
        what the last orbits did) or ``"failed"`` (Newton's method failed on ten halvings
        of the step; what was found is kept).
    """

    model: str
    vary: str
    frame: pd.DataFrame
    folds: list[float]
    hopf: list[float]
    equilibria: EquilibriumBranch | None = None
    ended: str = "range"

    @property
    def ended_note(self) -> str:
        """One line on how the branch ends."""
        f = self.frame
        last = f"{self.vary} = {f[self.vary].iloc[-1]:.6g}, period {f['period_s'].iloc[-1]:.4g} s"
        if self.ended == "stalled":
            tail = f.iloc[-10:]
            return (f"stalled at {last}: over its last {len(tail)} orbits the period rose "
                    f"{tail['period_s'].iloc[-1] / tail['period_s'].iloc[0]:.4f}-fold while "
                    f"{self.vary} moved {tail[self.vary].max() - tail[self.vary].min():.2g} "
                    "(a cycle meeting a saddle: a homoclinic orbit, where the period grows "
                    "without bound)")
        return {"range": f"left the range at {last}",
                "failed": f"could not be followed past {last} (Newton's method failed on "
                          "ten halvings of the step)",
                "points": f"all the orbits asked for found, the last at {last}",
                "period": f"the period grew past 20 times the first's, at {last}"
                }.get(self.ended, last)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (``hp115id orbits --out FILE.json``)."""
        return {"model": self.model, "vary": self.vary, "folds": self.folds,
                "hopf": self.hopf, "ended": self.ended, "ended_note": self.ended_note,
                "orbits": self.frame.to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """The branch's orbits."""
        return self.frame.copy()

    def plot(self, ax: Any = None, state: str | None = None) -> Any:
        """The bifurcation diagram: a state's amplitude against the varied quantity, stable
        orbits solid, unstable dashed, the equilibria at zero amplitude, folds and Hopf
        points marked."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        amps = [c for c in self.frame.columns if c.startswith("amp_")]
        column = f"amp_{state}" if state else max(amps, key=lambda c: self.frame[c].max())
        _stability_lines(ax, self.frame[self.vary], self.frame[column], self.frame["stable"],
                         "C3", "periodic orbits")
        if self.equilibria is not None:
            eq = self.equilibria.frame
            _stability_lines(ax, eq[self.vary], 0.0 * eq[self.vary], eq["stable"], "C0",
                             "equilibria")
        for value in self.hopf:
            ax.plot(value, 0.0, "o", color="k", ms=5)
        for value in self.folds:
            ax.axvline(value, color="0.5", lw=0.8, ls=":")
        ax.set_xlabel(f"{self.vary} [model units]")
        ax.set_ylabel(f"{column.removeprefix('amp_')} amplitude, half of max - min")
        ax.set_title(f"Bifurcation diagram of model {self.model} (stable solid, unstable "
                     "dashed; Hopf points dots, folds dotted)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        return (f"OrbitBranch({self.model}, {len(self.frame)} orbits in {self.vary}; Hopf "
                f"{[round(h, 6) for h in self.hopf]}, folds {[round(f, 6) for f in self.folds]}"
                f"; ended: {self.ended})")


def _stability_lines(ax: Any, x: Any, y: Any, stable: Any, colour: str, label: str) -> None:
    x, y, stable = np.asarray(x, float), np.asarray(y, float), np.asarray(stable, bool)
    for flag, style in ((True, "-"), (False, "--")):
        masked = np.where(stable == flag, y, np.nan)
        # join each run to its neighbour so the line has no gaps where stability changes
        for k in range(1, len(y)):
            if stable[k] != stable[k - 1] and stable[k] == flag:
                masked[k - 1] = y[k - 1]
        ax.plot(x, masked, style, color=colour,
                label=f"{label}, {'stable' if flag else 'unstable'}")


# ------------------------------------------------------------------------ equilibria
def _varied(model: Model, vary: str, start: float, inputs: Mapping[str, float] | None,
            theta: Any, constants: Mapping[str, float] | None, record: Any
            ) -> Setting:
    """The model with ``vary`` a parameter, at ``start``."""
    held = dict(inputs or {})
    held.pop(vary, None)
    made = model.with_parameter(vary, start)
    values = dict(_named(theta, model))
    values[vary] = start
    return Setting.of(made, {k: v for k, v in values.items() if k in made.parameters}, held,
                      {k: v for k, v in (constants or {}).items() if k != vary}, record)


def _named(theta: Any, model: Model) -> dict[str, float]:
    if theta is None:
        return {}
    estimates = getattr(theta, "estimates", None)
    if isinstance(estimates, Mapping):
        return {k: p["value"] for k, p in estimates.items() if k in model.parameters}
    if isinstance(theta, Mapping):
        return dict(theta)
    return dict(zip(model.parameters, np.asarray(theta, dtype=float).tolist(), strict=True))


def _range(value: Sequence[float], vary: str) -> tuple[float, float]:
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
    a, b = _range(range, vary)
    setting = _varied(model, vary, a, inputs, theta, constants, record)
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


# ------------------------------------------------------------------------ orbits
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
    a, b = _range(range, vary)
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
        setting = _varied(model, vary, hopf.value, inputs, theta, constants, record)
        first: _Point | tuple[_Point, _Point] = _from_hopf(setting, vary, hopf, steps)
    else:
        setting = _varied(model, vary, a, inputs, theta, constants, record)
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
