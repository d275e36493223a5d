"""Figures of the frequency-domain and recursive estimators: the Fourier-domain fit
(measured and model transforms over the band, as SIDPAC plots them) and the parameter
histories of the recursive estimators with their 2-sd bands, beside the batch estimates."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from hp115id.errors import InputFileError
from hp115id.estimation.result import EstimationResult

UNITS = {"dbeta/dt": "rad", "dp/dt": "rad/s", "dr/dt": "rad/s", "dphi/dt": "rad",
         "dpsi/dt": "rad", "ay": "m/s", "beta": "rad s", "p": "rad", "r": "rad", "phi": "rad s"}


def spectra_figure(results: dict[str, EstimationResult]) -> Figure:
    """For each frequency-domain result (label -> result), the magnitude of every fitted
    equation's (``ftr``) or output's (``fdoe``) transform over the band: measured and model.

    Raises
    ------
    InputFileError
        A result without spectra (not a frequency-domain method).
    """
    for label, res in results.items():
        if "spectra" not in res.extra:
            raise InputFileError(f"{label}: a {res.method} result has no spectra (use ftr, "
                                 "fdoe or rftr)")
    columns = len(results)
    rows = max(len(r.extra["spectra"]) for r in results.values())
    fig, axes = plt.subplots(rows, columns, figsize=(4.8 * columns, 1.7 * rows + 0.8),
                             sharex=True, squeeze=False)
    for col, (label, res) in enumerate(results.items()):
        f = np.asarray(res.extra["frequency_hz"])
        for row, (name, spectrum) in enumerate(res.extra["spectra"].items()):
            ax = axes[row, col]
            ax.plot(f, spectrum["measured"], "k-", lw=0.9, label="measured")
            ax.plot(f, spectrum["model"], "C3--", lw=0.9, label="model")
            ax.set_ylabel(f"|{name}| [{UNITS.get(name, '')}]", fontsize=8)
            ax.grid(True, alpha=0.3)
        for row in range(len(res.extra["spectra"]), rows):
            axes[row, col].set_visible(False)
        axes[0, col].set_title(f"{label} ({res.method})", fontsize=9)
        axes[len(res.extra["spectra"]) - 1, col].set_xlabel("frequency [Hz]")
        axes[len(res.extra["spectra"]) - 1, col].xaxis.set_tick_params(labelbottom=True)
    axes[0, 0].legend(fontsize=7)
    band = next(iter(results.values())).extra.get("band_hz", {})
    fig.suptitle("Fourier-domain fit: magnitudes of the transformed equations (regression) and "
                 f"outputs (output error) over {band.get('low', '')}-{band.get('high', '')} Hz "
                 "(cf. SIDPAC example 7.1)", fontsize=10)
    fig.tight_layout()
    return fig


def histories_figure(results: dict[str, EstimationResult],
                     parameters: Sequence[str] | None = None,
                     batch: EstimationResult | None = None) -> Figure:
    """Parameter histories (label -> a recursive result with ``extra["history"]``) with their
    2-sd bands, one panel per parameter (default: the first six of the first result), and
    the batch estimate (``batch``, e.g. output error) as a line with its 2-se band."""
    frames = {}
    for label, res in results.items():
        if "history" not in res.extra:
            raise InputFileError(f"{label}: a {res.method} result has no parameter history "
                                 "(use rls, rftr, ekf or ukf)")
        frames[label] = pd.DataFrame(res.extra["history"])
    names = list(parameters or [n for n in next(iter(results.values())).estimates][:6])
    cols = 2
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(10, 2.2 * rows + 0.8), sharex=True,
                             squeeze=False)
    start = min(float(frame["time"].iloc[0]) for frame in frames.values())
    for ax, name in zip(axes.flat, names, strict=False):
        for k, (label, frame) in enumerate(frames.items()):
            if name not in frame:
                continue
            every = max(1, len(frame) // 400)  # smooth curves: 400 points draw them
            shown = frame.iloc[::every]
            t = shown["time"] - start
            value, sd = shown[name], shown[f"{name}_sd"]
            ax.plot(t, value, color=f"C{k}", lw=1.0, label=label)
            ax.fill_between(t, value - 2 * sd, value + 2 * sd, color=f"C{k}", alpha=0.15)
        if batch is not None and name in batch.estimates:
            p = batch.estimates[name]
            ax.axhline(p["value"], color="k", lw=0.9, label=f"{batch.method} (batch)")
            ax.axhspan(p["value"] - 2 * p["se_corrected"], p["value"] + 2 * p["se_corrected"],
                       color="k", alpha=0.08)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("estimate [-]")
        ax.grid(True, alpha=0.3)
        _clip_to_the_end(ax, frames, name, batch)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time from the start of the record [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Recursive estimates over the record with 2-sd bands, beside the batch "
                 "estimate (cf. FVSysID ch. 7)", fontsize=10)
    fig.tight_layout()
    return fig


def _clip_to_the_end(ax: plt.Axes, frames: dict[str, pd.DataFrame], name: str,
                     batch: EstimationResult | None) -> None:
    """y limits from the last 70 % of the record (the first seconds of a recursion wander
    far before the data say anything)."""
    values = []
    for frame in frames.values():
        if name in frame:
            tail = frame.iloc[int(0.3 * len(frame)):]
            values += [tail[name] - 2 * tail[f"{name}_sd"], tail[name] + 2 * tail[f"{name}_sd"]]
    if batch is not None and name in batch.estimates:
        p = batch.estimates[name]
        values.append(pd.Series([p["value"] - 2 * p["se_corrected"],
                                 p["value"] + 2 * p["se_corrected"]]))
    finite = pd.concat(values).replace([np.inf, -np.inf], np.nan).dropna() if values else None
    if finite is not None and len(finite):
        lo, hi = float(finite.min()), float(finite.max())
        pad = 0.1 * (hi - lo) or 0.1 * abs(hi) or 1.0
        ax.set_ylim(lo - pad, hi + pad)
