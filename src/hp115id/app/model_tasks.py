"""Tasks on the linear model: ``model`` (one alpha), ``modes`` (against alpha), ``plot-modes``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.app import DEG, Outcome, aircraft_from, labelled, write_json
from hp115id.errors import ParameterError


def model_summary(aircraft: Any, alpha_rad: float, variant: str) -> dict[str, Any]:
    """The JSON object of ``hp115id model --json`` (keys are a contract)."""
    fc = aircraft.at(alpha_rad, variant)
    dyn = fc.dynamics()
    eig = sorted(dyn.eigenvalues(), key=lambda e: (-abs(e.imag), e.real))
    return {
        "aircraft": aircraft.name, "variant": variant, "alpha_deg": math.degrees(alpha_rad),
        "alpha_rad": alpha_rad,
        "V": fc.V, "rho": fc.rho, "m": fc.m, "Ix": fc.Ix, "Iz": fc.Iz, "Ixz": fc.Ixz,
        "S": fc.S, "s": fc.s, "g1": fc.g1, "g2": fc.g2,
        "y": fc.y.tolist(), "l": fc.l.tolist(), "n": fc.n.tolist(),
        "yp": fc.yp, "yr": fc.yr, "lp": fc.lp, "lr": fc.lr, "np": fc.np, "nr": fc.nr,
        "controls": fc.controls,
        "quartic": dyn.quartic().tolist(),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
        "modes": [m.to_dict() for m in fc.modes().modes],
    }


def format_summary(summary: dict[str, Any]) -> list[str]:
    """Readable lines of :func:`model_summary`."""
    lines = [
        f"{summary['aircraft']} ({summary['variant']}) at alpha = {summary['alpha_deg']:g} deg:"
        f" V = {summary['V']:.2f} m/s, rho = {summary['rho']:g} kg/m3",
        f"  y(beta) = {_odd(summary['y'])}   l(beta) = {_odd(summary['l'])}"
        f"   n(beta) = {_odd(summary['n'])}",
        "  yp = {yp:.4f}  yr = {yr:.4f}  lp = {lp:.4f}  lr = {lr:.4f}  np = {np:.4f}"
        "  nr = {nr:.4f}".format(**summary),
        "  quartic rows [a, b, c, d] per odd power of beta:",
    ]
    for k, row in enumerate(summary["quartic"]):
        lines.append(f"    beta^{2 * k + 1}: " + "  ".join(f"{v + 0.0: .6g}" for v in row))
    lines.append("  modes:")
    lines.append("    mode          eigenvalue [1/s]          f [Hz]   zeta"
                 "     t_half/t_double [s]")
    for m in summary["modes"]:
        t_hd = m["time_to_half_s"] if m["re"] < 0 else m["time_to_double_s"]
        tag = "half" if m["re"] < 0 else ("double" if m["re"] > 0 else "neutral")
        lines.append(
            f"    {m['mode']:<12}  {m['re']: .4f} {m['im']:+.4f}j    {m['frequency_hz']:6.3f}"
            f"   {m['damping_ratio']: .4f}   {t_hd:8.2f} ({tag})")
    return lines


def _odd(coeffs: list[float]) -> str:
    return " + ".join(f"{c:.4g} b^{2 * k + 1}" for k, c in enumerate(coeffs))


def model(aircraft: str | Path | None = None, alpha_deg: float = 19.0,
          variant: str = "flight", out: str | Path | None = None) -> Outcome:
    """The model at one alpha: the numbers of Eqs. (1a)-(1e), the quartic, the modes."""
    summary = model_summary(aircraft_from(aircraft), alpha_deg * DEG, variant)
    return Outcome(summary, write_json(summary, out), format_summary(summary), json=summary)


def modes(out: str | Path, aircraft: str | Path | None = None, variant: str = "flight",
          alpha_deg_from: float = 2.0, alpha_deg_to: float = 32.0, points: int = 61,
          quiet: bool = False) -> Outcome:
    """Linear modes against alpha (the paper's Fig. 12), written as CSV."""
    from hp115id.linear_sweep import mode_sweep

    if points < 2:
        raise ParameterError(f"--points must be >= 2, got {points}")
    sweep = mode_sweep(aircraft_from(aircraft), variant,
                       np.linspace(alpha_deg_from, alpha_deg_to, points) * DEG,
                       progress=not quiet)
    sweep.write(out)
    zero = sweep.divergence_alpha_deg()
    where = f"{zero:.2f} deg" if zero is not None else "not in range"
    return Outcome(sweep, [Path(out)],
                   [f"wrote {out}; Dutch-roll damping crosses zero at {where}"])


def plot_modes(sweeps: list[str], out: str | Path) -> Outcome:
    """Dutch-roll frequency and damping against alpha from ``modes`` CSVs (Fig. 12)."""
    from hp115id.report.figures import figure_from_files, save_figure

    files = labelled(sweeps)
    for path in files.values():
        if not path.is_file():
            raise ParameterError(f"{path}: sweep file not found")
    written = save_figure(figure_from_files("modes", files), out)
    return Outcome(None, written, [f"wrote {w}" for w in written])
