"""The results of continuation (:mod:`~hp115id.analysis.equilibrium_continuation`,
:mod:`~hp115id.analysis.orbit_continuation`): branches of equilibria and of periodic orbits,
their tables, bifurcation diagrams and why a branch ends, and the Hopf points between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ComputationError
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
        stability_lines(ax, self.frame[self.vary], self.frame[name], self.frame["stable"],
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
        stability_lines(ax, self.frame[self.vary], self.frame[column], self.frame["stable"],
                         "C3", "periodic orbits")
        if self.equilibria is not None:
            eq = self.equilibria.frame
            stability_lines(ax, eq[self.vary], 0.0 * eq[self.vary], eq["stable"], "C0",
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


def stability_lines(ax: Any, x: Any, y: Any, stable: Any, colour: str, label: str) -> None:
    x, y, stable = np.asarray(x, float), np.asarray(y, float), np.asarray(stable, bool)
    for flag, style in ((True, "-"), (False, "--")):
        masked = np.where(stable == flag, y, np.nan)
        # join each run to its neighbour so the line has no gaps where stability changes
        for k in range(1, len(y)):
            if stable[k] != stable[k - 1] and stable[k] == flag:
                masked[k - 1] = y[k - 1]
        ax.plot(x, masked, style, color=colour,
                label=f"{label}, {'stable' if flag else 'unstable'}")
