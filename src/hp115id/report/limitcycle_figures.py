"""Figures of the limit-cycle analysis, built from files the pipeline stages wrote.

- :func:`amplitude_figure`: amplitude and frequency against alpha, averaging against exact
  (paper Fig. 10), with continuation branches and sqrt(3)-extrapolated records (Fig. 13);
- :func:`branch_figure`: the bifurcation diagram, stable and unstable parts, folds;
- :func:`envelope_figure`: a growing record's envelope against Eqs. (13) and (14) (Fig. 11);
- :func:`table2`: amplitudes and phases of p, r, phi, psi in the limit cycle (Table 2).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from hp115id.errors import InputFileError


def _read_csv(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise InputFileError(f"{path}: result file not found (run its stage first)")
    return pd.read_csv(path)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise InputFileError(f"{path}: result file not found (run its stage first)")
    return dict(json.loads(path.read_text(encoding="utf-8")))


def amplitude_figure(sweeps: dict[str, Path], branches: dict[str, Path] | None = None,
                     extrapolations: list[Path] | None = None, title: str = "",
                     predictions: dict[str, Path] | None = None) -> Figure:
    """Limit-cycle sideslip amplitude (deg) and frequency (Hz) against alpha.

    Parameters
    ----------
    sweeps : dict
        Label -> CSV of ``hp115id sweep`` (solid: stable; dashed: unstable).
    branches : dict, optional
        Label -> CSV of ``hp115id branch`` (drawn as thin lines).
    extrapolations : list of paths, optional
        JSON of ``hp115id extrapolate --json`` for growth records; each point is placed at its
        record's alpha (from the record's sidecar): sqrt(3) rule (with 2-sd bars), refined.
    predictions : dict, optional
        Label -> JSON of ``hp115id predict-from-fits --json`` (amplitude from fitted
        polynomials, e.g. tunnel tables), drawn as diamonds.
    """
    frames = {label: _read_csv(path) for label, path in sweeps.items()}
    methods = {str(f["method"].iloc[0]) for f in frames.values() if len(f)}
    compare = {"approx", "exact"} <= methods
    fig, axes = plt.subplots(3 if compare else 2, 1, sharex=True,
                             figsize=(7, 8 if compare else 6))
    ax = axes
    for i, (label, f) in enumerate(frames.items()):
        f = f[f["exists"].astype(bool)]
        exact = len(f) > 0 and f["method"].iloc[0] == "exact"
        for stable, style in ((True, "-"), (False, "--")):
            g = f[f["stable"].astype(bool) == stable]
            if len(g):
                tag = label if stable else f"{label}, unstable"
                kw: dict[str, Any] = ({"marker": "o", "ls": "none", "mfc": "none", "ms": 4}
                                      if exact else {"ls": style, "lw": 1.5})
                ax[0].plot(g["alpha_deg"], np.degrees(g["sigma_s_rad"]), color=f"C{i}",
                           label=tag, **kw)
                ax[1].plot(g["alpha_deg"], g["omega_s"] / (2 * math.pi), color=f"C{i}",
                           label=tag, **kw)
    if compare:
        _difference_panel(ax[2], frames)
    for j, (label, path) in enumerate((branches or {}).items()):
        b = _read_csv(path)
        ax[0].plot(b["alpha_deg"], np.degrees(b["sigma_s_rad"]), ":", color=f"C{j + 5}",
                   label=f"{label} (continuation)")
    for j, (label, path) in enumerate((predictions or {}).items()):
        rows = [r for r in _read_json(path)["predictions"] if r["exists"]]
        ax[0].plot([r["alpha_deg"] for r in rows], [math.degrees(r["sigma_s_rad"]) for r in rows],
                   "D", color=f"C{j + 3}", mfc="none", label=label)
        ax[1].plot([r["alpha_deg"] for r in rows],
                   [r["omega_s"] / (2 * math.pi) for r in rows], "D", color=f"C{j + 3}",
                   mfc="none", label=label)
    first = True
    for path in extrapolations or []:
        e = _read_json(path)
        alpha = e.get("alpha_deg")
        if alpha is None:
            continue
        ax[0].errorbar([alpha], [math.degrees(e["sigma_s_sqrt3"])],
                       yerr=[2 * math.degrees(e["sigma_s_sqrt3_sd"])], fmt="ks", mfc="none",
                       label="record, sqrt(3) x inflection" if first else None)
        ax[0].plot([alpha], [math.degrees(e["sigma_s_refined"])], "k+", ms=9,
                   label="record, refined growth law" if first else None)
        if e.get("sigma_s_true"):
            ax[0].plot([alpha], [math.degrees(e["sigma_s_true"])], "rx", ms=6,
                       label="record, true terminal amplitude (exact orbit)" if first else None)
        first = False
    ax[0].set_ylabel("sideslip amplitude [deg]\n(first harmonic)")
    ax[1].set_ylabel("frequency [Hz]")
    ax[-1].set_xlabel("trimmed angle of attack [deg]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(title or "Sustained oscillation against alpha (cf. paper Figs. 10 and 13)")
    return fig


def _difference_panel(ax: Any, frames: dict[str, pd.DataFrame]) -> None:
    """Relative difference averaging - exact (%) of amplitude and frequency, per variant."""
    by_variant: dict[str, dict[str, pd.DataFrame]] = {}
    for label, f in frames.items():
        variant = label.split(",")[0]
        by_variant.setdefault(variant, {})[str(f["method"].iloc[0])] = f
    for i, (variant, pair) in enumerate(by_variant.items()):
        if {"approx", "exact"} - set(pair):
            continue
        keys = ["alpha_deg", "cycle"]
        merged = pair["approx"].merge(pair["exact"], on=keys, suffixes=("_a", "_e"))
        merged = merged[merged["exists_a"].astype(bool) & merged["exists_e"].astype(bool)]
        amp = 100 * (merged["sigma_s_rad_a"] / merged["sigma_s_rad_e"] - 1)
        freq = 100 * (merged["omega_s_a"] / merged["omega_s_e"] - 1)
        ax.plot(merged["alpha_deg"], amp, "-", color=f"C{2 * i}", label=f"{variant}: amplitude")
        ax.plot(merged["alpha_deg"], freq, ":", color=f"C{2 * i}", label=f"{variant}: frequency")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("averaging - exact [%]")


def branch_figure(branches: dict[str, Path]) -> Figure:
    """Bifurcation diagram: first-harmonic sideslip amplitude against alpha from continuation,
    stable solid and unstable dashed, folds as dotted verticals."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, (label, path) in enumerate(branches.items()):
        b = _read_csv(path)
        amp, alpha = np.degrees(b["sigma_s_rad"].to_numpy()), b["alpha_deg"].to_numpy()
        stable = b["stable"].astype(bool).to_numpy()
        ax.plot(np.where(stable, alpha, np.nan), np.where(stable, amp, np.nan), "-",
                color=f"C{i}", label=f"{label}: stable")
        if (~stable).any():
            ax.plot(np.where(~stable, alpha, np.nan), np.where(~stable, amp, np.nan), "--",
                    color=f"C{i}", label=f"{label}: unstable")
        if "hopf_alpha_deg" in b:
            hopf = float(b["hopf_alpha_deg"].iloc[0])
            ax.plot([hopf, alpha[0]], [0.0, amp[0]], ":", color=f"C{i}")
            ax.plot([hopf], [0.0], "o", color=f"C{i}", label=f"{label}: Hopf point "
                    f"{hopf:.2f} deg (linear divergence)")
    ax.set_xlabel("trimmed angle of attack [deg]")
    ax.set_ylabel("sideslip amplitude [deg] (first harmonic)")
    ax.set_title("Bifurcation diagram: limit cycles born at the Hopf point (exact orbits)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def envelope_figure(record: Path, extrapolation: Path) -> Figure:
    """A growing record's sideslip envelope against Eq. (13) and Eq. (14) (paper Fig. 11)."""
    from hp115id.aircraft import Aircraft
    from hp115id.dynamics import LateralDynamics
    from hp115id.limitcycle.averaging import average, envelope
    from hp115id.limitcycle.envelope import extrema_envelope, richards
    from hp115id.limitcycle.operator import OddOperator
    from hp115id.limitcycle.record import read_channel

    t, beta = read_channel(record, "beta")
    e = _read_json(extrapolation)
    meta = _read_json(record.with_suffix(".json"))
    samples = extrema_envelope(t, beta, e["lowpass_hz"])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(t, np.degrees(beta), color="0.8", lw=0.5, label="record: sideslip")
    ax.plot(samples.time_s, np.degrees(samples.amplitude), ".", ms=3, color="C0",
            label="record: envelope")
    ax.plot(samples.time_s, np.degrees(richards(samples.time_s, *e["growth_law"])), "-",
            color="C1", label="fitted growth law (Richards)")
    aircraft = Aircraft.from_toml(meta["aircraft_file"])
    dyn = LateralDynamics.from_condition(aircraft.at(math.radians(meta["alpha_deg"]),
                                                     meta["variant"]))
    result = average(OddOperator.from_quartic(dyn.quartic()))
    stable = [c.sigma_s for c in result.cycles if c.stable]
    if stable:
        start = int(np.argmax(samples.time_s > 0.1 * t[-1]))
        sigma_1, t_1 = float(samples.amplitude[start]), float(samples.time_s[start])
        env = envelope(result, sigma_1, 0.985 * stable[0])
        ax.plot(t_1 + env.time_eq13_s, np.degrees(env.sigma), "--", color="C2",
                label="theory: Eq. (13)")
        ax.plot(t_1 + env.time_eq14_s, np.degrees(env.sigma), ":", color="C3",
                label="theory: Eq. (14)")
    ax.plot([e["t_i"]], [math.degrees(e["sigma_i"])], "ko", label="inflection")
    ax.axhline(math.degrees(e["sigma_s_sqrt3"]), color="k", ls="-.", lw=0.8,
               label="sqrt(3) x inflection")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("sideslip [deg]")
    ax.set_title(f"Envelope of a growing oscillation, {meta['variant']} at "
                 f"{meta['alpha_deg']:g} deg (cf. paper Fig. 11)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def extrapolation_table(extrapolations: list[Path]) -> pd.DataFrame:
    """One row per growth record: sqrt(3) rule and refined estimate (deg, with 1 sd) against
    the true terminal amplitude, and their errors in per cent."""
    rows = []
    for path in extrapolations:
        e = _read_json(path)
        true = e.get("sigma_s_true")
        row = {
            "record": Path(e["record"]).stem, "alpha_deg": e.get("alpha_deg"),
            "sqrt3_deg": math.degrees(e["sigma_s_sqrt3"]),
            "sqrt3_sd_deg": math.degrees(e["sigma_s_sqrt3_sd"]),
            "refined_deg": math.degrees(e["sigma_s_refined"]),
            "refined_sd_deg": math.degrees(e["sigma_s_refined_sd"]),
            "true_deg": math.degrees(true) if true else float("nan"),
            "nu": e["growth_law"][2],
        }
        row["sqrt3_error_pct"] = 100 * (row["sqrt3_deg"] / row["true_deg"] - 1)
        row["refined_error_pct"] = 100 * (row["refined_deg"] / row["true_deg"] - 1)
        rows.append(row)
    return pd.DataFrame(rows)


def table2(approx: Path, exact: Path) -> pd.DataFrame:
    """Amplitudes (rad/s, deg) and phases (deg, relative to beta) of the stable cycle, from the
    JSON of ``hp115id limit-cycle --json`` by both methods (the paper's Table 2)."""
    a, e = _read_json(approx), _read_json(exact)
    if not (a["cycles"] and e["cycles"]):
        raise InputFileError(f"{approx}: no limit cycle to tabulate")
    ca = next(c for c in a["cycles"] if c["stable"])
    ce = next(c for c in e["cycles"] if c["stable"])
    rows = [
        ("amplitude in sideslip [deg]", math.degrees(ca["sigma_s_rad"]),
         math.degrees(ce["sigma_s_rad"])),
        ("amplitude in roll rate [rad/s]", ca["p_amp"], ce["p_amp"]),
        ("amplitude in yaw rate [rad/s]", ca["r_amp"], ce["r_amp"]),
        ("amplitude in bank [deg]", math.degrees(ca["phi_amp"]), math.degrees(ce["phi_amp"])),
        ("phase of roll rate [deg]", ca["p_phase_deg"], ce["p_phase_deg"]),
        ("phase of yaw rate [deg]", ca["r_phase_deg"], ce["r_phase_deg"]),
        ("frequency [Hz]", ca["omega_s"] / (2 * math.pi), ce["omega_s"] / (2 * math.pi)),
    ]
    return pd.DataFrame(rows, columns=["quantity", "approximate (averaging)", "exact orbit"])
