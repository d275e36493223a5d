"""Figures of the limit-cycle analysis, drawn from the result objects the stages wrote
(read back with ``ClassName.read``); nothing here computes.

- :func:`amplitude_figure`: amplitude and frequency against alpha, averaging against exact
  (paper Fig. 10), with continuation branches and sqrt(3)-extrapolated records (Fig. 13);
- :func:`branch_figure`: the bifurcation diagram, stable and unstable parts, folds;
- :func:`envelope_figure`: a growing record's envelope against Eqs. (13) and (14) (Fig. 11);
- :func:`table2`: amplitudes and phases of p, r, phi, psi in the limit cycle (Table 2).
"""

from __future__ import annotations

import math
from pathlib import PurePath
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from hp115id.errors import InputFileError

if TYPE_CHECKING:
    from hp115id.limitcycle.continuation import Branch
    from hp115id.limitcycle.envelope import Extrapolation
    from hp115id.limitcycle.lateral import LimitCycles
    from hp115id.limitcycle.over_alpha import AlphaSweep
    from hp115id.records.timehistory import TimeHistory


def amplitude_figure(sweeps: dict[str, AlphaSweep], branches: dict[str, Branch] | None = None,
                     extrapolations: list[Extrapolation] | None = None, title: str = "",
                     predictions: dict[str, dict[str, Any]] | None = None) -> Figure:
    """Limit-cycle sideslip amplitude (deg) and frequency (Hz) against alpha.

    Parameters
    ----------
    sweeps : dict
        Label -> limit cycles against alpha (solid: stable; dashed: unstable).
    branches : dict, optional
        Label -> continuation branch (drawn as thin lines).
    extrapolations : list of Extrapolation, optional
        Growth records' extrapolations; each point is placed at its record's alpha (from the
        record's sidecar): sqrt(3) rule (with 2-sd bars), refined.
    predictions : dict, optional
        Label -> the JSON object of ``hp115id predict-from-fits`` (amplitude from fitted
        polynomials, e.g. tunnel tables), drawn as diamonds.
    """
    frames = {label: sweep.frame for label, sweep in sweeps.items()}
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
    for j, (label, branch) in enumerate((branches or {}).items()):
        b = branch.frame
        ax[0].plot(b["alpha_deg"], np.degrees(b["sigma_s_rad"]), ":", color=f"C{j + 5}",
                   label=f"{label} (continuation)")
    for j, (label, prediction) in enumerate((predictions or {}).items()):
        rows = [r for r in prediction["predictions"] if r["exists"]]
        ax[0].plot([r["alpha_deg"] for r in rows], [math.degrees(r["sigma_s_rad"]) for r in rows],
                   "D", color=f"C{j + 3}", mfc="none", label=label)
        ax[1].plot([r["alpha_deg"] for r in rows],
                   [r["omega_s"] / (2 * math.pi) for r in rows], "D", color=f"C{j + 3}",
                   mfc="none", label=label)
    first, first_coupled = True, True
    for extrapolation in extrapolations or []:
        e = extrapolation.to_dict()
        alpha = e.get("alpha_deg")
        if alpha is None:
            continue
        if e.get("equations", "paper") != "paper":
            _coupled_point(ax, e, first_coupled)
            first_coupled = False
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


def _coupled_point(ax: Any, e: dict[str, Any], first: bool) -> None:
    """A record flown with the coupled equations: its sqrt(3) extrapolation (2-sd bar), the
    steady amplitude it reached at its end and that oscillation's frequency (``ax``: the
    amplitude and frequency panels)."""
    alpha = e["alpha_deg"]
    ax[0].errorbar([alpha], [math.degrees(e["sigma_s_sqrt3"])],
                   yerr=[2 * math.degrees(e["sigma_s_sqrt3_sd"])], fmt="^", color="C4",
                   mfc="none", label="coupled record, sqrt(3) x inflection" if first else None)
    if e.get("sigma_end"):
        ax[0].plot([alpha], [math.degrees(e["sigma_end"])], "v", color="C4", ms=5,
                   label="coupled record, steady end amplitude" if first else None)
    if e.get("frequency_end_hz"):
        ax[1].plot([alpha], [e["frequency_end_hz"]], "v", color="C4", ms=5,
                   label="coupled record, steady end frequency" if first else None)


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


def branch_figure(branches: dict[str, Branch], general: dict[str, Any] | None = None
                  ) -> Figure:
    """Bifurcation diagram: first-harmonic sideslip amplitude against alpha from continuation,
    stable solid and unstable dashed, folds as dotted verticals; ``general``: branches of the
    same equations by the analysis of any model (:class:`hp115id.OrbitBranch`, alpha varied
    in rad) drawn over them as circles (filled stable, open unstable), each in the colour of
    the specialised branch whose label its label starts with."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, (label, branch) in enumerate(branches.items()):
        b = branch.frame
        amp, alpha = np.degrees(b["sigma_s_rad"].to_numpy()), b["alpha_deg"].to_numpy()
        stable = b["stable"].astype(bool).to_numpy()
        ax.plot(np.where(stable, alpha, np.nan), np.where(stable, amp, np.nan), "-",
                color=f"C{i}", label=f"{label}: stable")
        if (~stable).any():
            ax.plot(np.where(~stable, alpha, np.nan), np.where(~stable, amp, np.nan), "--",
                    color=f"C{i}", label=f"{label}: unstable")
        if len(b):
            hopf = branch.hopf_alpha_deg
            ax.plot([hopf, alpha[0]], [0.0, amp[0]], ":", color=f"C{i}")
            ax.plot([hopf], [0.0], "o", color=f"C{i}", label=f"{label}: Hopf point "
                    f"{hopf:.2f} deg (linear divergence)")
    _general_branches(ax, list(branches), general or {})
    ax.set_xlabel("trimmed angle of attack [deg]")
    ax.set_ylabel("sideslip amplitude [deg] (first harmonic)")
    ax.set_title("Bifurcation diagram: limit cycles born at the Hopf point (exact orbits)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _general_branches(ax: Any, labels: list[str], general: dict[str, Any]) -> None:
    for j, (label, branch) in enumerate(general.items()):
        i = next((k for k, name in enumerate(labels) if label.startswith(name)),
                 len(labels) + j)
        f = branch.frame
        alpha = np.degrees(f[branch.vary].to_numpy(dtype=float))
        amp = np.degrees(f["harmonic_beta"].to_numpy(dtype=float))
        stable = f["stable"].astype(bool).to_numpy()
        ax.plot(alpha[stable], amp[stable], "o", ms=3.5, color=f"C{i}", alpha=0.8,
                label=f"{label}: stable")
        if (~stable).any():
            ax.plot(alpha[~stable], amp[~stable], "o", ms=3.5, mfc="none", color=f"C{i}",
                    alpha=0.8, label=f"{label}: unstable")


def envelope_figure(record: TimeHistory, extrapolation: Extrapolation) -> Figure:
    """A growing record's sideslip envelope against the averaging theory's Eqs. (13) and
    (14) (paper Fig. 11): the theory is the extrapolation's ``theory`` (computed by the
    extrapolate stage for the record's model)."""
    t = record.frame["time"].to_numpy()
    beta = record.frame["beta"].to_numpy()
    e = extrapolation
    meta = e.meta
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(t, np.degrees(beta), color="0.8", lw=0.5, label="record: sideslip")
    ax.plot(e.samples.time_s, np.degrees(e.samples.amplitude), ".", ms=3, color="C0",
            label="record: envelope")
    ax.plot(e.smooth_time_s, np.degrees(e.smooth_amplitude), "-", color="C1",
            label="fitted growth law (Richards)")
    if e.theory:
        t_1 = e.theory["t_1_s"]
        sigma = np.asarray(e.theory["sigma_rad"])
        ax.plot(t_1 + np.asarray(e.theory["time_eq13_s"]), np.degrees(sigma), "--",
                color="C2", label="theory: Eq. (13)")
        ax.plot(t_1 + np.asarray(e.theory["time_eq14_s"]), np.degrees(sigma), ":",
                color="C3", label="theory: Eq. (14)")
    ax.plot([e.t_i], [math.degrees(e.sigma_i)], "ko", label="inflection")
    ax.axhline(math.degrees(e.sigma_s_sqrt3), color="k", ls="-.", lw=0.8,
               label="sqrt(3) x inflection")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("sideslip [deg]")
    where = (f", {meta.get('variant')} at {meta['alpha_deg']:g} deg"
             if meta.get("alpha_deg") is not None else "")
    ax.set_title(f"Envelope of a growing oscillation{where} (cf. paper Fig. 11)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def extrapolation_table(extrapolations: list[Extrapolation]) -> pd.DataFrame:
    """One row per growth record: sqrt(3) rule and refined estimate (deg, with 1 sd) against
    the true terminal amplitude, and their errors in per cent."""
    rows = []
    for extrapolation in extrapolations:
        e = extrapolation.to_dict()
        true = e.get("sigma_s_true")
        row = {
            "record": PurePath(str(e["record"])).stem, "alpha_deg": e.get("alpha_deg"),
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


def coupling_table(extrapolations: list[Extrapolation]) -> pd.DataFrame:
    """Theory against records flown with and without what it leaves out (paper Fig. 13): per
    variant and alpha, the exact orbit of the paper's equations, the sqrt(3) extrapolation of
    the record of those equations, and the extrapolation and steady end amplitude of the
    record of the coupled equations (:mod:`hp115id.coupled`), all sideslip amplitudes (deg),
    and the coupled record's end amplitude over the theory's."""
    rows: dict[tuple[str, float], dict[str, Any]] = {}
    for extrapolation in extrapolations:
        e = extrapolation.to_dict()
        if e.get("alpha_deg") is None:
            continue
        key = (str(e.get("variant")), round(float(e["alpha_deg"]), 6))
        row = rows.setdefault(key, {"variant": key[0], "alpha_deg": key[1]})
        if e.get("equations", "paper") == "paper":
            true = e.get("sigma_s_true")
            row["theory_exact_orbit_deg"] = math.degrees(true) if true else math.nan
            row["paper_record_sqrt3_deg"] = math.degrees(e["sigma_s_sqrt3"])
        else:
            row["coupled_record_sqrt3_deg"] = math.degrees(e["sigma_s_sqrt3"])
            row["coupled_record_end_deg"] = (math.degrees(e["sigma_end"]) if e.get("sigma_end")
                                             else math.nan)
    frame = pd.DataFrame(list(rows.values()))
    columns = ["variant", "alpha_deg", "theory_exact_orbit_deg", "paper_record_sqrt3_deg",
               "coupled_record_sqrt3_deg", "coupled_record_end_deg"]
    frame = frame.reindex(columns=columns).sort_values(["variant", "alpha_deg"])
    frame["coupled_over_theory"] = (frame["coupled_record_end_deg"]
                                    / frame["theory_exact_orbit_deg"])
    return frame.reset_index(drop=True)


def prediction_table(predictions: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """Sideslip and bank amplitudes (deg) of the limit cycles that fitted polynomials predict
    (``hp115id predict-from-fits``), a row per alpha and a pair of columns per label; NaN
    where a fit predicts none."""
    rows: dict[float, dict[str, float]] = {}
    for label, result in predictions.items():
        for r in result["predictions"]:
            row = rows.setdefault(round(float(r["alpha_deg"]), 6), {})
            found = bool(r["exists"])
            row[f"{label}: sideslip [deg]"] = (math.degrees(r["sigma_s_rad"]) if found
                                               else math.nan)
            row[f"{label}: bank [deg]"] = math.degrees(r["phi_amp"]) if found else math.nan
    frame = pd.DataFrame.from_dict(rows, orient="index").sort_index()
    frame.insert(0, "alpha [deg]", frame.index.to_numpy(dtype=float))
    return frame.reset_index(drop=True)


#: The paper's Table 2 (alpha = 12.9 deg, simulator) as printed: (approximate, numerical
#: integration). Its phase convention is not stated; see :func:`table2`.
PAPER_TABLE2 = {
    "amplitude in roll rate [rad/s]": (2.5, 2.5),
    "amplitude in yaw rate [rad/s]": (0.11, 0.12),
    "phase of roll rate [deg]": (-68.7, -69.0),
    "phase of yaw rate [deg]": (47.2, 42.0),
}


def table2(approx: LimitCycles, exact: LimitCycles) -> pd.DataFrame:
    """Amplitudes (rad/s, deg) and phases (deg, relative to beta) of the stable cycle by both
    methods beside the paper's Table 2.

    Our phases are of first harmonics, ``x ~ |X| cos(omega t + phase)`` with sideslip's phase
    zero (a lead is positive). The paper does not state its convention, so its phases are
    printed as they are; the difference between the yaw- and the roll-rate phase does not
    depend on the reference channel or on rates against angles and is added as its own row,
    with the yaw/roll amplitude ratio, which does not depend on how the paper's amplitudes are
    read (single or peak to peak: the roll-rate row peak to peak is added too).
    """
    if approx.stable is None or exact.stable is None:
        raise InputFileError("table2: no stable limit cycle to tabulate (approx: "
                             f"{approx.reason}; exact: {exact.reason})")
    ca, ce = approx.stable.to_dict(), exact.stable.to_dict()
    rows = [
        ("amplitude in sideslip [deg]", math.degrees(ca["sigma_s_rad"]),
         math.degrees(ce["sigma_s_rad"])),
        ("amplitude in roll rate [rad/s]", ca["p_amp"], ce["p_amp"]),
        ("amplitude in yaw rate [rad/s]", ca["r_amp"], ce["r_amp"]),
        ("amplitude in bank [deg]", math.degrees(ca["phi_amp"]), math.degrees(ce["phi_amp"])),
        ("phase of roll rate [deg]", ca["p_phase_deg"], ce["p_phase_deg"]),
        ("phase of yaw rate [deg]", ca["r_phase_deg"], ce["r_phase_deg"]),
        ("frequency [Hz]", ca["omega_s"] / (2 * math.pi), ce["omega_s"] / (2 * math.pi)),
        ("roll rate, peak to peak [rad/s]", 2 * ca["p_amp"], 2 * ce["p_amp"]),
        ("yaw/roll rate amplitude ratio", ca["r_amp"] / ca["p_amp"], ce["r_amp"] / ce["p_amp"]),
        ("phase of yaw rate less phase of roll rate [deg]",
         _wrap_deg(ca["r_phase_deg"] - ca["p_phase_deg"]),
         _wrap_deg(ce["r_phase_deg"] - ce["p_phase_deg"])),
    ]
    frame = pd.DataFrame(rows, columns=["quantity", "approximate (averaging)", "exact orbit"])
    paper = dict(PAPER_TABLE2)
    (ra, rn), (ya, yn) = paper["amplitude in roll rate [rad/s]"], \
        paper["amplitude in yaw rate [rad/s]"]
    (pa, pn), (qa, qn) = paper["phase of roll rate [deg]"], paper["phase of yaw rate [deg]"]
    paper.update({"yaw/roll rate amplitude ratio": (ya / ra, yn / rn),
                  "phase of yaw rate less phase of roll rate [deg]":
                      (_wrap_deg(qa - pa), _wrap_deg(qn - pn))})
    nan = (math.nan, math.nan)
    frame["paper: approximate"] = [paper.get(q, nan)[0] for q in frame.quantity]
    frame["paper: numerical integration"] = [paper.get(q, nan)[1] for q in frame.quantity]
    return frame


def _wrap_deg(angle: float) -> float:
    """An angle in (-180, 180] degrees."""
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped
