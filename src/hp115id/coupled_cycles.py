"""The coupled equations' own limit cycle: exact periodic orbits of the HP 115 flown with
finite attitude, speed, alpha and q and the inertial coupling (``hp115id.coupled``), written as
a model file (``pipelines/hp115_coupled_model.toml``) and found by the general analysis
(:func:`hp115id.periodic_orbit`), against what the records made with those equations show.

For every record of the coupled equations (the bundled ``coupled_*``; their sidecars give the
trimmed alpha and the variant), at the aircraft's true n1, n3, l1 there:

- the orbit by shooting on all ten states (the quaternion's four among them), guessed from
  the model flown from 0.05 rad of sideslip for ``settle_s``; its first-harmonic sideslip,
  period, Floquet multipliers (one neutral besides the trivial: the heading);
- the same simulation's last ``tail_s`` seconds: the steady amplitude reached by
  integration, the independent check on the shooting;
- the record's final amplitude by the paper's sqrt(3) rule and by the growth-law fit
  (:func:`hp115id.extrapolate`'s; the records end still growing);
- the paper's equations' exact orbit at the same alpha (what the averaging theory is
  measured against in Fig. 13).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.records.sidecars import simulated_record_meta
from hp115id.results import Result, figure_of

#: Columns of :meth:`CoupledCycles.to_frame`.
COLUMNS = ("record", "alpha_deg", "variant", "orbit_beta_rad", "orbit_peak_beta_rad",
           "orbit_period_s", "multiplier_max", "stable", "neutral_multipliers",
           "simulated_beta_rad", "record_end_beta_rad", "sqrt3_beta_rad", "refined_beta_rad",
           "paper_beta_rad", "paper_period_s")


@dataclass(frozen=True, repr=False)
class CoupledCycles(Result):
    """The coupled equations' limit cycles against their records (:func:`coupled_cycles`).

    Attributes
    ----------
    table : pandas.DataFrame
        One row per record, the columns of :data:`COLUMNS`: the orbit's first-harmonic and
        peak sideslip (rad), period and largest non-trivial multiplier; the simulation's
        steady first-harmonic sideslip; the record's amplitude at its end, by the sqrt(3)
        rule and by the growth-law fit; the paper's equations' exact orbit.
    settle_s : float
        How long the model was flown to steady state.
    """

    table: pd.DataFrame
    settle_s: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: the table as a list of rows."""
        return {"settle_s": self.settle_s, "cycles": self.table.to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """One row per record (:data:`COLUMNS`)."""
        return self.table.copy()

    def plot(self, ax: Any = None) -> Any:
        """Sideslip amplitude against alpha: the coupled equations' orbits, their simulation
        to steady state, the records extrapolated, the paper's equations' orbits."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        t = self.table.sort_values("alpha_deg")
        for variant, marker in (("flight", "o"), ("simulator", "s")):
            rows = t[t["variant"] == variant]
            if not len(rows):
                continue
            deg = np.degrees
            ax.plot(rows["alpha_deg"], deg(rows["orbit_beta_rad"]), marker, color="C3", ms=7,
                    mfc="none", label=f"coupled equations, exact orbit ({variant})")
            ax.plot(rows["alpha_deg"], deg(rows["simulated_beta_rad"]), "+", color="k", ms=9,
                    label=f"coupled equations flown {self.settle_s:.0f} s ({variant})")
            ax.errorbar(rows["alpha_deg"], deg(rows["refined_beta_rad"]), fmt="x",
                        color="C0", ms=7, label=f"records, growth law extrapolated ({variant})")
            ax.plot(rows["alpha_deg"], deg(rows["paper_beta_rad"]), marker, color="C2", ms=5,
                    label=f"paper's equations, exact orbit ({variant})")
        ax.set_xlabel("trimmed angle of attack alpha [deg]")
        ax.set_ylabel("first-harmonic sideslip amplitude [deg]")
        ax.set_title("The coupled equations' own limit cycle against their records "
                     "(cf. paper Fig. 13)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        return figure_of(ax)

    def __repr__(self) -> str:
        gap = (self.table["orbit_beta_rad"] / self.table["refined_beta_rad"] - 1).abs().max()
        return (f"CoupledCycles({len(self.table)} records; orbit against the records' "
                f"extrapolation within {100 * gap:.2f} %)")


def _flown(model: Any, theta: Mapping[str, float], first: pd.Series, settle_s: float,
           dt_s: float) -> pd.DataFrame:
    """The model flown from 0.05 rad of sideslip at the record's trim, without inputs."""
    t = np.arange(0.0, settle_s + dt_s / 2, dt_s)
    frame = pd.DataFrame({"time": t, **{u: 0.0 * t for u in model.inputs}})
    for channel in model.outputs:
        frame[channel] = float(first.get(channel, 0.0))
    for channel in ("alpha", "V"):
        frame[channel] = float(first[channel])
    frame["beta"] = 0.05
    return model.simulate(dict(theta), frame).frame


def coupled_cycles(aircraft: Aircraft, records: Sequence[str | Path],
                   model_file: str | Path, model_name: str = "hp115_coupled",
                   extrapolations: Mapping[str, str | Path] | None = None,
                   settle_s: float = 1500.0, tail_s: float = 200.0,
                   progress: bool = False) -> CoupledCycles:
    """Each record's limit cycle of the coupled equations (see the module docstring).

    Parameters
    ----------
    aircraft : Aircraft
        The model the records were made with (n1, n3, l1 at their alpha; the paper's model).
    records : sequence of path
        Records of the coupled equations (CSV with JSON sidecars).
    model_file, model_name : path, str
        The coupled equations as a ``[models.NAME]`` section.
    extrapolations : mapping, optional
        Record name (file stem) -> an extrapolation result file (``hp115id extrapolate
        --out``) to use instead of extrapolating the record again.
    settle_s, tail_s : float
        How long the model is flown, and the window at its end whose first-harmonic sideslip
        is the simulation's steady amplitude (s).
    progress : bool
        A tqdm bar over the records.
    """
    from tqdm import tqdm

    from hp115id.analysis.orbit import periodic_orbit
    from hp115id.limitcycle.envelope import Extrapolation
    from hp115id.limitcycle.lateral import predict_exact
    from hp115id.limitcycle.record import extrapolate_record, steady_amplitude
    from hp115id.model import Model
    from hp115id.records.ingest import ingest_time_history

    if not records:
        raise ParameterError("records: give at least one record of the coupled equations")
    if not (settle_s > tail_s > 0):
        raise ParameterError(f"settle_s ({settle_s}) must exceed tail_s ({tail_s}) > 0")
    model = Model.from_file(model_file, model_name)
    rows = []
    for path in tqdm([Path(r) for r in records], desc="coupled cycles", disable=not progress,
                     leave=False):
        meta = simulated_record_meta(path)
        variant = str(meta["variant"])
        fc = aircraft.at(math.radians(float(meta["alpha_deg"])), variant)
        theta = {"n1": float(fc.n[0]), "n3": float(fc.n[1]), "l1": float(fc.l[0]),
                 "side_scale": aircraft.variant(variant).side_force_scale}
        record = ingest_time_history(path)
        flown = _flown(model, theta, record.frame.iloc[0], settle_s,
                       float(np.median(np.diff(record.frame["time"]))))
        tail = flown[flown["time"] >= settle_s - tail_s]
        simulated = steady_amplitude(tail["time"].to_numpy(), tail["beta"].to_numpy())
        orbit = periodic_orbit(model, theta, flown, record=record)
        done = (extrapolations or {}).get(path.stem)
        grown = Extrapolation.read(done) if done is not None else \
            extrapolate_record(path, "beta", None)
        paper = predict_exact(fc.dynamics()).stable
        rows.append({"record": path.stem, "alpha_deg": float(meta["alpha_deg"]),
                     "variant": variant, "orbit_beta_rad": orbit.harmonic("beta"),
                     "orbit_peak_beta_rad": orbit.peaks()["peak_beta"],
                     "orbit_period_s": orbit.period_s, "multiplier_max": orbit.multiplier_max,
                     "stable": orbit.stable, "neutral_multipliers": orbit.neutral,
                     "simulated_beta_rad": float(simulated.amplitude),
                     "record_end_beta_rad": float(grown.meta.get("sigma_end", math.nan)),
                     "sqrt3_beta_rad": float(grown.sigma_s_sqrt3),
                     "refined_beta_rad": float(grown.sigma_s_refined),
                     "paper_beta_rad": float(paper.sigma_s_rad) if paper else math.nan,
                     "paper_period_s": float(paper.period_s or math.nan) if paper
                     else math.nan})
    return CoupledCycles(pd.DataFrame(rows, columns=list(COLUMNS)), float(settle_s))
