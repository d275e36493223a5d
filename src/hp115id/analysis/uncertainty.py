"""An identified model's uncertainty carried to its limit cycle: the estimate's covariance
through exact periodic orbits, by the delta method (each quantity's gradient in the
parameters by central differences of the orbit, warm-started) and by Monte Carlo (draws of
the parameters from the estimate's normal distribution, each draw's orbit by shooting from
the nominal one), with the probability that a stable cycle exists.

Monte Carlo runs in this process, or on worker processes or a dask cluster
(:mod:`hp115id.parallel`, ``jobs``/``scheduler``) for a model written as equations (its
section travels to the workers, which compile it once per chunk).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.stats import norm

from hp115id.analysis.orbit import (
    STEPS,
    PeriodicOrbit,
    ShootingError,
    orbit_result,
    periodic_orbit,
    shoot,
)
from hp115id.analysis.setting import Setting, named_values
from hp115id.errors import HP115Error, ParameterError
from hp115id.model import Model
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, repr=False)
class OrbitUncertainty(Result):
    """The uncertainty of a model's limit cycle (:func:`propagate_orbit_uncertainty`).

    Attributes
    ----------
    model : str
        The model's name.
    parameters : list of str
        The parameters drawn (the estimate's, that the model has).
    nominal : dict
        The nominal orbit's row (``period_s``, ``amp_<state>``, ...).
    delta_sd : dict
        Each quantity's standard deviation by the delta method.
    draws : pandas.DataFrame
        One row per draw: the parameters, ``found`` (an orbit converged), ``stable``,
        ``period_s`` and ``amp_<state>`` (NaN where none was found).
    level : float
        The intervals' probability.
    """

    model: str
    parameters: list[str]
    nominal: dict[str, Any]
    delta_sd: dict[str, float]
    draws: pd.DataFrame
    level: float = 0.95

    @property
    def probability_stable(self) -> float:
        """The fraction of draws with a stable cycle."""
        if not len(self.draws):
            return math.nan
        return float(np.mean(self.draws["found"] & self.draws["stable"]))

    def interval(self, quantity: str, method: str = "delta") -> tuple[float, float]:
        """The ``level`` interval of a quantity: ``"delta"`` (nominal +- z sd) or
        ``"montecarlo"`` (the draws' quantiles)."""
        if method == "delta":
            z = float(norm.ppf(0.5 + self.level / 2))
            value, sd = float(self.nominal[quantity]), self.delta_sd[quantity]
            return value - z * sd, value + z * sd
        found = self.draws.loc[self.draws["found"], quantity].to_numpy(dtype=float)
        if not len(found):
            return math.nan, math.nan
        tail = (1 - self.level) / 2
        return float(np.quantile(found, tail)), float(np.quantile(found, 1 - tail))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: the summary table and the probability of a stable cycle."""
        return {"model": self.model, "parameters": self.parameters, "level": self.level,
                "probability_stable": self.probability_stable, "draws": len(self.draws),
                "summary": self.to_frame().to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """One row per quantity: the nominal value, the delta method's sd and interval, the
        Monte Carlo mean, sd and interval."""
        rows = []
        for quantity, sd in self.delta_sd.items():
            found = self.draws.loc[self.draws["found"], quantity].to_numpy(dtype=float) \
                if len(self.draws) else np.zeros(0)
            low, high = self.interval(quantity, "delta")
            mc_low, mc_high = self.interval(quantity, "montecarlo") if len(found) \
                else (math.nan, math.nan)
            rows.append({"quantity": quantity, "nominal": float(self.nominal[quantity]),
                         "delta_sd": sd, "delta_low": low, "delta_high": high,
                         "mc_mean": float(np.mean(found)) if len(found) else math.nan,
                         "mc_sd": float(np.std(found, ddof=1)) if len(found) > 1 else math.nan,
                         "mc_low": mc_low, "mc_high": mc_high})
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None, quantity: str | None = None) -> Any:
        """A quantity's Monte Carlo histogram with the delta method's normal density and both
        intervals."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3.6))
        quantity = quantity or max((q for q in self.delta_sd if q.startswith("amp_")),
                                   key=lambda q: abs(self.nominal[q]))
        found = self.draws.loc[self.draws["found"], quantity].to_numpy(dtype=float)
        if len(found):
            ax.hist(found, bins=40, density=True, color="C0", alpha=0.5,
                    label=f"Monte Carlo, {len(found)} orbits")
        value, sd = float(self.nominal[quantity]), self.delta_sd[quantity]
        if sd > 0:
            x = np.linspace(value - 4 * sd, value + 4 * sd, 200)
            ax.plot(x, norm.pdf(x, value, sd), color="C3", label="delta method")
        ax.axvline(value, color="k", lw=0.8, label="nominal orbit")
        ax.set_xlabel(f"{quantity} [state units]")
        ax.set_ylabel("probability density")
        ax.set_title(f"Model {self.model}: the estimate's uncertainty on the cycle; P(stable "
                     f"cycle) = {self.probability_stable:.3f} (not in the paper)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        shown = ", ".join(f"{q} {self.nominal[q]:.4g} +- {sd:.2g}"
                          for q, sd in self.delta_sd.items())
        return (f"OrbitUncertainty({self.model}: {shown}; P(stable) "
                f"{self.probability_stable:.3f} over {len(self.draws)} draws)")


def _estimate_parts(model: Model, estimate: Any, parameters: Sequence[str] | None
                    ) -> tuple[list[str], FloatArray, FloatArray]:
    """The parameters drawn, their estimates and covariance."""
    from hp115id.estimation.result import EstimationResult

    if not isinstance(estimate, EstimationResult):
        estimate = EstimationResult.read(estimate)
    names = list(parameters) if parameters is not None else \
        [n for n in estimate.estimates if n in model.parameters]
    missing = [n for n in names if n not in estimate.estimates or n not in model.parameters]
    if missing:
        raise ParameterError(f"parameters: {missing[0]!r} is not both a parameter of model "
                             f"{model.name} and estimated (the estimate has "
                             f"{sorted(estimate.estimates)})")
    if not names:
        raise ParameterError(f"the estimate shares no parameter with model {model.name}")
    values = np.array([estimate.estimates[n]["value"] for n in names])
    cov = estimate.covariance.loc[names, names].to_numpy(dtype=float)
    return names, values, 0.5 * (cov + cov.T)


def _quantities(orbit: PeriodicOrbit) -> dict[str, float]:
    return {"period_s": orbit.period_s, **orbit.amplitudes()}


def propagate_orbit_uncertainty(model: Model, estimate: Any, guess: Any = None,
                                parameters: Sequence[str] | None = None, draws: int = 1000,
                                seed: int = 0, level: float = 0.95, theta: Any = None,
                                inputs: Mapping[str, float] | None = None,
                                constants: Mapping[str, float] | None = None,
                                record: Any = None, steps: int = STEPS,
                                jobs: int | None = None, scheduler: str | None = None,
                                progress: bool = False) -> OrbitUncertainty:
    """Carry an estimate's covariance to a model's limit cycle (see the module docstring).

    Parameters
    ----------
    model : Model
        The model.
    estimate : EstimationResult or path
        The estimates and their covariance (conventional Cramer-Rao bounds).
    guess : any
        A guess of the nominal orbit (:func:`~hp115id.analysis.orbit.periodic_orbit`'s).
    parameters : sequence of str, optional
        The parameters drawn (default: every estimated parameter the model has).
    draws : int
        Monte Carlo draws (0: the delta method only).
    theta : mapping, optional
        Values of the model's other parameters (default: their start values).
    """
    if not 0 < level < 1:
        raise ParameterError(f"level must be in (0, 1), got {level!r}")
    if draws < 0:
        raise ParameterError(f"draws must be >= 0, got {draws!r}")
    names, values, cov = _estimate_parts(model, estimate, parameters)
    base = {**named_values(theta, model), **dict(zip(names, values.tolist(), strict=True))}
    nominal = periodic_orbit(model, base, guess, inputs=inputs, constants=constants,
                             record=record, steps=steps)
    setting = Setting.of(model, base, inputs, constants, record)
    x0 = np.array([nominal.x0[s] for s in model.states])
    delta = _delta_method(setting, names, values, cov, x0, nominal.period_s, steps, nominal)
    rng = np.random.default_rng(seed)
    drawn = rng.multivariate_normal(values, cov, size=draws, method="eigh") if draws else \
        np.zeros((0, len(names)))
    start = _Start(x0, nominal.period_s, values, float(np.max(np.ptp(nominal.samples, 0))))
    rows = _montecarlo(model, setting, names, drawn, start, steps, jobs, scheduler, progress)
    return OrbitUncertainty(model.name, names, nominal.row(), delta, pd.DataFrame(rows),
                            float(level))


@dataclass(frozen=True)
class _Start:
    """Where every draw's orbit is followed from: the nominal orbit's point, period,
    parameters and spread."""

    x0: FloatArray
    period: float
    values: FloatArray
    spread: float


def _at(setting: Setting, names: Sequence[str], vector: FloatArray) -> Setting:
    here = setting
    for name, value in zip(names, vector, strict=True):
        here = here.with_theta(name, float(value))
    return here


def _orbit_at(setting: Setting, names: Sequence[str], vector: FloatArray, x0: FloatArray,
              period: float, steps: int) -> PeriodicOrbit:
    """The orbit at ``vector`` of the one at ``setting``'s parameters through ``x0``."""
    return orbit_result(_at(setting, names, vector), shoot(_at(setting, names, vector), x0,
                                                           period, steps))


#: The largest factor by which the orbit's spread may change in one step of
#: :func:`_followed_orbit` (more is another cycle or the equilibrium, not the same one).
SPREAD_CHANGE = 2.0


def _followed_orbit(setting: Setting, names: Sequence[str], start: FloatArray,
                    end: FloatArray, x0: FloatArray, period: float, spread: float,
                    steps: int) -> PeriodicOrbit:
    """The same cycle followed from the parameters ``start`` (its orbit through ``x0``) to
    ``end`` along the straight line between them: one step when it can, halved while the
    shooting fails or lands on another solution (the largest max - min of a state,
    ``spread`` at the start, changing by more than :data:`SPREAD_CHANGE`: the equilibrium
    inside the cycle, another cycle). A cycle that vanishes on the way (through a Hopf point
    or a fold) raises ShootingError."""
    x, T = np.asarray(x0, dtype=float), float(period)
    done, step = 0.0, 1.0
    while done < 1.0:
        trial = min(1.0, done + step)
        here = _at(setting, names, start + trial * (end - start))
        try:
            shot = shoot(here, x, T, steps)
            new = float(np.max(np.ptp(shot.flow.samples, axis=0)))
            ok = spread / SPREAD_CHANGE <= new <= spread * SPREAD_CHANGE
        except HP115Error:
            ok = False
        if ok:
            done, x, T, spread, step = trial, shot.x0, shot.period_s, new, 2 * step
            last = shot
        else:
            step /= 2
            if step < 1.0 / 512:
                raise ShootingError("the cycle vanishes between the nominal parameters and "
                                    "the draw's (a Hopf point or a fold on the way)")
    return orbit_result(_at(setting, names, end), last)


def _delta_method(setting: Setting, names: Sequence[str], values: FloatArray, cov: FloatArray,
                  x0: FloatArray, period: float, steps: int, nominal: PeriodicOrbit
                  ) -> dict[str, float]:
    """Each quantity's sd from its gradient (central differences of 0.01 sd)."""
    base = _quantities(nominal)
    gradients = np.zeros((len(base), len(names)))
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for j in range(len(names)):
        h = 0.01 * sd[j] if sd[j] > 0 else 1e-6 * max(abs(values[j]), 1.0)
        sides = []
        for sign in (1.0, -1.0):
            moved = values.copy()
            moved[j] += sign * h
            sides.append(_quantities(_orbit_at(setting, names, moved, x0, period, steps)))
        gradients[:, j] = [(sides[0][q] - sides[1][q]) / (2 * h) for q in base]
    variance = np.einsum("qi,ij,qj->q", gradients, cov, gradients)
    return {q: float(math.sqrt(max(v, 0.0))) for q, v in zip(base, variance, strict=True)}


def _draw_row(setting: Setting, names: Sequence[str], vector: FloatArray, start: _Start,
              steps: int) -> dict[str, Any]:
    try:  # (a cycle that collapses onto the equilibrium is a ShootingError)
        orbit = _followed_orbit(setting, names, start.values, vector, start.x0, start.period,
                                start.spread, steps)
    except HP115Error:
        return _missing_row(names, vector, setting.states)
    return {**dict(zip(names, vector.tolist(), strict=True)), "found": True,
            "stable": bool(orbit.stable), **_quantities(orbit)}


def _missing_row(names: Sequence[str], vector: FloatArray, states: Sequence[str]
                 ) -> dict[str, Any]:
    """A draw without a cycle (or whose worker failed)."""
    return {**dict(zip(names, vector.tolist(), strict=True)), "found": False,
            "stable": False, "period_s": math.nan, **{f"amp_{s}": math.nan for s in states}}


def _montecarlo(model: Model, setting: Setting, names: Sequence[str], drawn: FloatArray,
                start: _Start, steps: int, jobs: int | None, scheduler: str | None,
                progress: bool) -> list[dict[str, Any]]:
    """Every draw's orbit, in this process or on workers (a model written as equations)."""
    from tqdm import tqdm

    if ((jobs is None or jobs <= 1) and scheduler is None) or model.spec is None:
        return [_draw_row(setting, names, d, start, steps)
                for d in tqdm(drawn, desc="orbit draws", leave=False, disable=not progress)]
    from hp115id.parallel import backend_for, run_tasks

    common = {"spec": model.spec.model_dump(), "name": model.name, "names": list(names),
              "theta": setting.theta.tolist(), "constants": setting.constants.tolist(),
              "inputs": setting.inputs.tolist(), "x0": start.x0.tolist(),
              "period": start.period, "values": start.values.tolist(),
              "spread": start.spread, "steps": steps, "hold": model.hold,
              "substeps": model.substeps}
    tasks = [{**common, "draw": d.tolist()} for d in drawn]
    backend = backend_for(jobs, scheduler)
    with backend if hasattr(backend, "__enter__") else _nothing(backend) as running:
        done = run_tasks(orbit_task, tasks, running, chunk_size=max(1, len(tasks) // 50),
                         progress=progress, desc="orbit draws", name="orbit-uncertainty")
    return [r if r is not None else _missing_row(names, d, setting.states)
            for r, d in zip(done.results, drawn, strict=True)]


class _nothing:
    def __init__(self, value: Any) -> None:
        self.value = value

    def __enter__(self) -> Any:
        return self.value

    def __exit__(self, *args: object) -> None:
        return None


def orbit_task(task: dict[str, Any]) -> dict[str, Any]:
    """One Monte Carlo draw on a worker (a module-level function of JSON-ready arguments)."""
    from hp115id.model.spec import NonlinearModelSpec

    model = Model.from_spec(NonlinearModelSpec.model_validate(task["spec"]), task["name"]
                            ).with_integration(task["hold"], task["substeps"])
    setting = Setting(model, np.array(task["theta"]), np.array(task["constants"]),
                      np.array(task["inputs"]))
    start = _Start(np.array(task["x0"]), float(task["period"]), np.array(task["values"]),
                   float(task["spread"]))
    return _draw_row(setting, task["names"], np.array(task["draw"]), start, int(task["steps"]))
