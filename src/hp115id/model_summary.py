"""Every number of the model at one alpha, with where it comes from (the report's model
table), and the JSON summary of ``hp115id model``."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from hp115id.aircraft import ROTARY_NAMES, SIDESLIP_KEYS, Aircraft, sideslip_name

#: Which sections of the aircraft file are the paper's (its Table 1) and which are ours (the
#: header of data/raw/hp115/aircraft.toml says why).
PAPER_SECTIONS = ("inertia", "geometry", "rotary")


def model_table(aircraft: Aircraft, alpha_deg: float, variant: str = "flight") -> pd.DataFrame:
    """Every number of the model at one alpha, with where it comes from."""
    fc = aircraft.at(alpha_deg=alpha_deg, variant=variant)
    rows: list[dict[str, object]] = []

    def add(section: str, name: str, value: float, unit: str) -> None:
        source = "paper, Table 1" if section in PAPER_SECTIONS else "ours (fitted to the " \
            "paper's stated facts)" if section == "sideslip" else "ours"
        rows.append({"quantity": name, "value": f"{value:.4g}", "unit": unit,
                     "file section": section, "source": source})

    add("inertia", "mass", fc.m, "kg")
    add("inertia", "Ix", fc.Ix, "kg m^2")
    add("inertia", "Iz", fc.Iz, "kg m^2")
    add("inertia", "Ixz", fc.Ixz, "kg m^2")
    add("geometry", "S", fc.S, "m^2")
    add("geometry", "semispan s", fc.s, "m")
    add("lift", "trim speed V", fc.V, "m/s")
    add("atmosphere", "rho", fc.rho, "kg/m^3")
    for name in ROTARY_NAMES:
        add("rotary", name, float(getattr(fc, name)), "per rad")
    for key in SIDESLIP_KEYS:
        for k, value in enumerate(getattr(fc, key)):
            add("sideslip", sideslip_name(key, k), float(value), f"per rad^{2 * k + 1}")
    for name, value in fc.controls.items():
        add("controls", name, float(value), "per rad")
    return pd.DataFrame(rows)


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
