"""Limit cycles over a range of alpha (approximate or exact), for Figs. 10 and 13."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.io import atomic_write
from hp115id.limitcycle.lateral import predict_approx, predict_exact
from hp115id.results import Result, figure_of

COLUMNS = ("alpha_deg", "method", "exists", "cycle", "sigma_s_rad", "omega_s", "stable",
           "p_amp", "r_amp", "phi_amp", "psi_amp", "p_phase_deg", "r_phase_deg",
           "phi_phase_deg", "psi_phase_deg", "beta_peak_rad", "period_s", "R0", "lambda0",
           # the same with their units in the name (aliases of omega_s, p_amp, ...)
           "omega_s_rad_s", "p_amp_rad_s", "r_amp_rad_s", "phi_amp_rad", "psi_amp_rad")


@dataclass(frozen=True, repr=False)
class AlphaSweep(Result):
    """Limit cycles against trimmed alpha: one row per (alpha, cycle); alphas without a cycle
    have one row with ``exists`` False.

    Attributes
    ----------
    variant : str
        Model variant.
    method : {"approx", "exact"}
        Averaging or exact periodic orbits.
    frame : pandas.DataFrame
        Columns ``COLUMNS``: ``alpha_deg``, ``sigma_s_rad``, ``omega_s`` (rad/s), ``stable``, the
        other channels' amplitudes and phases, ``R0`` and ``lambda0``.
    """

    variant: str
    method: str
    frame: pd.DataFrame

    def to_frame(self) -> pd.DataFrame:
        """The table (a copy)."""
        return self.frame.copy()

    def to_dict(self) -> dict[str, Any]:
        """``{"variant", "method", "rows"}`` (rows as in the CSV)."""
        rows = self.frame.astype(object).where(self.frame.notna(), None)
        return {"variant": self.variant, "method": self.method,
                "rows": rows.to_dict(orient="records")}

    def stable_cycles(self) -> pd.DataFrame:
        """The rows of stable cycles."""
        return self.frame[self.frame["exists"] & self.frame["stable"]]

    def __repr__(self) -> str:
        f = self.stable_cycles()
        span = (f"stable cycles at {f['alpha_deg'].min():.4g}-{f['alpha_deg'].max():.4g} deg"
                if len(f) else "no stable cycle")
        return (f"AlphaSweep({self.variant}, {self.method}, {self.frame['alpha_deg'].nunique()}"
                f" alphas, {span})")

    def write(self, path: str | Path) -> None:
        """CSV, atomically."""
        with atomic_write(path) as handle:
            self.frame.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """First-harmonic sideslip amplitude (deg) against alpha, stable cycles."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        f = self.stable_cycles()
        ax.plot(f["alpha_deg"], np.degrees(f["sigma_s_rad"]), label=label or self.method)
        ax.set_xlabel("trimmed angle of attack [deg]")
        ax.set_ylabel("sideslip amplitude [deg]")
        ax.legend()
        return figure_of(ax)


def alpha_sweep(aircraft: Aircraft, variant: str, alphas_rad: NDArray[np.float64],
                method: str = "approx", progress: bool = False) -> AlphaSweep:
    """Predict the limit cycles at each alpha with ``approx`` (averaging) or ``exact``."""
    predict = predict_exact if method == "exact" else predict_approx
    rows: list[dict[str, Any]] = []
    for alpha in tqdm(alphas_rad, desc=f"limit cycles ({variant}, {method})",
                      disable=not progress, leave=False):
        dyn = LateralDynamics.from_condition(aircraft.at(float(alpha), variant))
        result = predict(dyn).to_dict()
        base = {"alpha_deg": math.degrees(float(alpha)), "method": method,
                "R0": result["R0"], "lambda0": result["lambda0"]}
        if not result["cycles"]:
            rows.append({**base, "exists": False, "cycle": 0, "stable": False})
        for i, cycle in enumerate(result["cycles"]):
            cycle = {k: v for k, v in cycle.items() if k != "floquet_multipliers"}
            rows.append({**base, "exists": True, "cycle": i, **cycle})
    frame = pd.DataFrame(rows).reindex(columns=list(COLUMNS))
    frame["exists"] = frame["exists"].astype(bool)
    frame["stable"] = frame["stable"].astype(bool)
    return AlphaSweep(variant, method, frame)
