"""Linear Dutch-roll frequency and damping against alpha (the paper's Fig. 12)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from hp115id.aircraft import Aircraft, scaled_copies
from hp115id.dynamics import LateralDynamics
from hp115id.io import atomic_write
from hp115id.lateral_modes import lateral_modes
from hp115id.results import Result, figure_of


@dataclass(frozen=True, repr=False)
class ModeSweep(Result):
    """Dutch-roll, roll and spiral roots over a range of alpha for one variant (Fig. 12)."""

    variant: str
    frame: pd.DataFrame

    def to_frame(self) -> pd.DataFrame:
        """Columns ``alpha_deg, V_mps, dr_re, dr_im, dr_frequency_hz, dr_damping_ratio,
        roll_re, spiral_re`` and the model's derivatives by name (``n1, n3, lp, ...``)."""
        return self.frame.copy()

    def to_dict(self) -> dict[str, Any]:
        """``{"variant", "divergence_alpha_deg", "rows"}``."""
        return {"variant": self.variant, "divergence_alpha_deg": self.divergence_alpha_deg(),
                "rows": self.frame.to_dict(orient="records")}

    def __repr__(self) -> str:
        zero = self.divergence_alpha_deg()
        where = f"{zero:.2f} deg" if zero is not None else "not in range"
        return f"ModeSweep({self.variant}, {len(self.frame)} alphas, divergence {where})"

    def divergence_alpha_deg(self) -> float | None:
        """Alpha (deg) where the Dutch-roll real part first crosses zero upwards
        (linear interpolation); ``None`` if it does not in the range."""
        a = self.frame["alpha_deg"].to_numpy()
        re = self.frame["dr_re"].to_numpy()
        up = np.nonzero((re[:-1] < 0) & (re[1:] >= 0))[0]
        if len(up) == 0:
            return None
        i = int(up[0])
        return float(a[i] - re[i] * (a[i + 1] - a[i]) / (re[i + 1] - re[i]))

    def write(self, path: str | Path) -> None:
        """Write the table as CSV atomically."""
        with atomic_write(path) as handle:
            self.frame.to_csv(handle, index=False, float_format="%.8g", lineterminator="\n")

    def plot(self, ax: Any = None, label: str | None = None, **line: Any) -> Any:
        """Frequency (Hz) and real part (1/s) against alpha on two axes (Fig. 12); ``line``
        goes to matplotlib's ``plot`` (``ls="--"``, ``lw=2``)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
        name = label or self.variant
        ax[0].plot(self.frame["alpha_deg"], self.frame["dr_frequency_hz"], label=name, **line)
        ax[1].plot(self.frame["alpha_deg"], self.frame["dr_re"], label=name, **line)
        ax[0].set_ylabel("Dutch-roll frequency [Hz]")
        ax[1].set_ylabel("Dutch-roll real part [1/s]")
        if not any(line.get_label() == "_zero" for line in ax[1].lines):
            ax[1].axhline(0.0, color="k", lw=0.6, label="_zero")
        ax[1].set_xlabel("trimmed angle of attack alpha [deg]")
        for a in ax:
            a.grid(True, alpha=0.3)
            a.legend()
        return figure_of(ax[0])


def divergence_alpha_rad(aircraft: Aircraft, variant: str, lo_rad: float | None = None,
                         hi_rad: float | None = None) -> float | None:
    """Alpha (rad) where the linear Dutch-roll damping is zero, by Brent's method.

    Searches ``[lo, hi]`` (default: the model's alpha range) on a 1-deg grid for the first
    upward crossing of the Dutch-roll real part, then refines it; ``None`` if none.
    """
    from scipy.optimize import brentq

    lo = math.radians(aircraft.alpha_range.min_deg) if lo_rad is None else lo_rad
    hi = math.radians(aircraft.alpha_range.max_deg) if hi_rad is None else hi_rad

    def real_part(alpha: float) -> float:
        dyn = LateralDynamics.from_condition(aircraft.at(alpha, variant))
        return lateral_modes(dyn).dutch_roll.eigenvalue.real

    grid = np.linspace(lo, hi, max(2, int(math.degrees(hi - lo)) + 1))
    i = first_upward_crossing(grid, np.array([real_part(float(a)) for a in grid]))
    return None if i is None else float(brentq(real_part, float(grid[i]), float(grid[i + 1]),
                                               xtol=1e-12))


def dutch_roll_real_parts(aircraft: Aircraft, variant: str, alphas_rad: NDArray[np.float64]
                          ) -> NDArray[np.float64]:
    """Real part of the Dutch-roll eigenvalue (the complex pair of largest frequency) at
    every alpha, from one batched eigenvalue computation."""
    return _dutch_roll_real(LateralDynamics.from_condition(aircraft.at_many(alphas_rad,
                                                                            variant)))


def _dutch_roll_real(d: LateralDynamics) -> NDArray[np.float64]:
    """:func:`dutch_roll_real_parts` of a batch of conditions."""
    M = len(np.atleast_1d(d.Yp))
    A = np.zeros((M, 5, 5))
    A[:, 0, :] = np.stack([d.Yb[0], d.Yp, d.Yr, d.Gphi * np.ones(M), d.Gpsi * np.ones(M)], 1)
    A[:, 1, :3] = np.stack([d.Lb[0], d.Lp, d.Lr], 1)
    A[:, 2, :3] = np.stack([d.Nb[0], d.Np, d.Nr], 1)
    A[:, 3, 1] = 1.0
    A[:, 4, 2] = 1.0
    eig = np.linalg.eigvals(A)
    pick = np.argmax(eig.imag, axis=1)
    return np.asarray(eig[np.arange(M), pick].real)


def divergence_alpha_fast(aircraft: Aircraft, variant: str, step_deg: float = 0.05
                          ) -> float | None:
    """:func:`divergence_alpha_rad` from batched eigenvalues: a 1-deg grid brackets the first
    upward crossing, a ``step_deg`` grid inside the bracket locates it by linear
    interpolation (for Monte Carlo: hundreds per second; agrees with Brent's method to about
    1e-4 deg, tested). :func:`divergence_alpha_many` of the one aircraft."""
    value = float(divergence_alpha_many(aircraft, variant, {}, step_deg)[0])
    return None if math.isnan(value) else value


def divergence_alpha_many(aircraft: Aircraft, variant: str,
                          factors: Mapping[str, NDArray[np.float64]], step_deg: float = 0.05
                          ) -> NDArray[np.float64]:
    """:func:`divergence_alpha_fast` of every copy :meth:`Aircraft.at_many_scaled` makes
    with ``factors`` (name -> (D,); none: the aircraft itself), in two batched eigenvalue
    computations: the divergence alpha (rad) of each copy, NaN where there is none."""
    copies = scaled_copies(factors)
    lo = math.radians(aircraft.alpha_range.min_deg)
    hi = math.radians(aircraft.alpha_range.max_deg)
    coarse = np.linspace(lo, hi, max(2, int(math.degrees(hi - lo)) + 1))
    real = _dutch_roll_real(LateralDynamics.from_condition(aircraft.at_many_scaled(
        np.tile(coarse, (copies, 1)), factors, variant))).reshape(copies, -1)
    up = (real[:, :-1] < 0) & (real[:, 1:] >= 0)
    found = np.nonzero(up.any(axis=1))[0]
    result = np.full(copies, np.nan)
    if not len(found):
        return result
    bracket = np.argmax(up[found], axis=1)
    points = max(2, int(math.degrees(coarse[1] - coarse[0]) / step_deg) + 1)
    fine = np.linspace(coarse[bracket], coarse[bracket + 1], points, axis=1)  # (F, points)
    fine_real = _dutch_roll_real(LateralDynamics.from_condition(aircraft.at_many_scaled(
        fine, {k: np.asarray(v)[found] for k, v in factors.items()}, variant))
        ).reshape(len(found), -1)
    for row, copy in enumerate(found):
        grid, values = fine[row], fine_real[row]
        i = first_upward_crossing(grid, values)
        if i is None:  # the coarse bracket was at a grid node
            result[copy] = grid[-1] if values[-1] >= 0 else grid[0]
        else:
            result[copy] = grid[i] + (grid[i + 1] - grid[i]) * (-values[i]) / (
                values[i + 1] - values[i])
    return result


def first_upward_crossing(grid: NDArray[np.float64], values: NDArray[np.float64]
                          ) -> int | None:
    """The index ``i`` of the first interval ``[grid[i], grid[i + 1]]`` where ``values``
    go from negative to zero or above; None when they never do."""
    up = np.nonzero((values[:-1] < 0) & (values[1:] >= 0))[0]
    return int(up[0]) if len(up) else None


def mode_sweep(aircraft: Aircraft, variant: str, alphas_rad: NDArray[np.float64],
               progress: bool = False) -> ModeSweep:
    """Linear modes at each alpha, beside the model's derivatives there (``y1, l1, n1, n3,
    ..., yp, ..., nr`` and the controls, by name)."""
    rows = []
    for alpha in tqdm(alphas_rad, desc=f"modes ({variant})", disable=not progress, leave=False):
        fc = aircraft.at(float(alpha), variant)
        modes = lateral_modes(LateralDynamics.from_condition(fc))
        dr = modes.dutch_roll
        rows.append({
            "alpha_deg": math.degrees(float(alpha)),
            "V_mps": fc.V,
            "dr_re": dr.eigenvalue.real,
            "dr_im": dr.eigenvalue.imag,
            "dr_frequency_hz": dr.frequency_hz,
            "dr_damping_ratio": dr.damping_ratio,
            "roll_re": _real_or_nan(modes, "roll"),
            "spiral_re": _real_or_nan(modes, "spiral"),
            **fc.derivatives(),
        })
    return ModeSweep(variant, pd.DataFrame(rows))


def _real_or_nan(modes: Any, name: str) -> float:
    try:
        return float(modes[name].eigenvalue.real)
    except KeyError:
        return float("nan")
