"""The processed forms: :class:`TimeHistory` (uniform time base) and :class:`StaticTable`.

Both are SI with radians, carry their provenance, and write themselves as a CSV (units in the
header) plus a JSON sidecar, atomically and byte-reproducibly (no timestamps, sorted keys).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from hp115id.io import write_many_atomic
from hp115id.results import Result, figure_of, json_default


def _write(frame: pd.DataFrame, units: dict[str, str], meta: dict[str, Any],
           path: str | Path) -> Path:
    csv_path = Path(path)
    json_path = csv_path.with_suffix(".json")
    table = frame.rename(columns={c: f"{c}[{units[c]}]" for c in frame.columns})

    def write_csv(handle: IO[str]) -> None:
        table.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")

    def write_json(handle: IO[str]) -> None:
        handle.write(json.dumps(meta, indent=2, sort_keys=True, default=json_default) + "\n")

    write_many_atomic({csv_path: write_csv, json_path: write_json})
    return json_path


@dataclass(frozen=True, repr=False)
class TimeHistory(Result):
    """A record on a uniform time base, SI units and radians.

    Attributes
    ----------
    frame : pandas.DataFrame
        ``time`` (s) and one column per standard channel.
    units : dict
        SI unit of each column.
    provenance : dict
        Source path, sha256 of the raw file, reader, options, package version.
    resampling : dict
        Empty when the raw time base was already uniform; otherwise the largest gap (s) and the
        estimated interpolation error per channel.
    """

    frame: pd.DataFrame
    units: dict[str, str]
    provenance: dict[str, Any]
    resampling: dict[str, Any] = field(default_factory=dict)

    @property
    def dt_s(self) -> float:
        """Sample interval (s)."""
        t = self.frame["time"].to_numpy()
        return float(t[1] - t[0])

    @property
    def channels(self) -> list[str]:
        """Channel names (without time)."""
        return [c for c in self.frame.columns if c != "time"]

    def to_frame(self) -> pd.DataFrame:
        """``time`` (s) and the channels (SI, rad), a copy."""
        return self.frame.copy()

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's metadata (units, provenance, resampling, samples, dt_s)."""
        return self.metadata()

    def __repr__(self) -> str:
        source = Path(str(self.provenance.get("source", "?"))).name
        return (f"TimeHistory({source}: {len(self.frame)} samples at {self.dt_s:g} s, "
                f"channels {', '.join(self.channels)})")

    def metadata(self) -> dict[str, Any]:
        return {"kind": "time_history", "units": self.units, "provenance": self.provenance,
                "resampling": self.resampling, "samples": len(self.frame),
                "dt_s": self.dt_s}

    def write(self, path: str | Path) -> Path:
        """CSV + JSON sidecar; returns the sidecar path."""
        return _write(self.frame, self.units, self.metadata(), path)

    def plot(self, ax: Any = None, channels: list[str] | None = None) -> Any:
        """Channels against time (angles and rates in degrees)."""
        import matplotlib.pyplot as plt

        names = channels or self.channels[:4]
        if ax is None:
            _, ax = plt.subplots(len(names), 1, sharex=True, figsize=(7, 1.8 * len(names)))
        for a, name in zip(np.atleast_1d(ax), names, strict=False):
            unit = self.units[name]
            scale = 180 / math.pi if unit.startswith("rad") else 1.0
            a.plot(self.frame["time"], self.frame[name] * scale, label=name)
            a.set_ylabel(f"{name} [{unit.replace('rad', 'deg')}]")
            a.grid(True, alpha=0.3)
        np.atleast_1d(ax)[-1].set_xlabel("time [s]")
        return figure_of(np.atleast_1d(ax)[0])


@dataclass(frozen=True, repr=False)
class StaticTable(Result):
    """Static tunnel data: one row per (alpha, beta) point, body-axis standard coefficients.

    ``frame`` has ``alpha`` and ``beta`` (rad) and any of ``CY, Cl, Cn``; ``reference`` holds
    the reference span and area when known.
    """

    frame: pd.DataFrame
    reference: dict[str, float]
    provenance: dict[str, Any]

    def to_frame(self) -> pd.DataFrame:
        """``alpha``, ``beta`` (rad) and the coefficients, a copy."""
        return self.frame.copy()

    def alphas_rad(self) -> np.ndarray:
        """The distinct alphas of the table (rad)."""
        return np.unique(self.frame["alpha"].to_numpy())

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's metadata (units, reference, provenance, points)."""
        units = {c: ("rad" if c in ("alpha", "beta") else "1") for c in self.frame.columns}
        return {"kind": "static_table", "units": units, "reference": self.reference,
                "provenance": self.provenance, "points": len(self.frame)}

    def write(self, path: str | Path) -> Path:
        """CSV + JSON sidecar; returns the sidecar path."""
        meta = self.to_dict()
        return _write(self.frame, meta["units"], meta, path)

    def plot(self, ax: Any = None, coefficient: str | None = None) -> Any:
        """A coefficient against sideslip (deg), one line per alpha (cf. the paper's Fig. 6)."""
        import matplotlib.pyplot as plt

        name = coefficient or next(c for c in ("Cn", "Cl", "CY") if c in self.frame)
        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        for alpha, group in self.frame.groupby("alpha"):
            g = group.sort_values("beta")
            alpha_deg = math.degrees(float(alpha))  # type: ignore[arg-type]
            ax.plot(np.degrees(g["beta"]), g[name], ".-", label=f"alpha {alpha_deg:.1f} deg")
        ax.set_xlabel("sideslip beta [deg]")
        ax.set_ylabel(f"{name} [-]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        return figure_of(ax)

    def __repr__(self) -> str:
        coeffs = [c for c in ("CY", "Cl", "Cn") if c in self.frame]
        return (f"StaticTable({len(self.frame)} points at {len(self.alphas_rad())} alphas, "
                f"{', '.join(coeffs)})")
