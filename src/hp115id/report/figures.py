"""Figures for people: labelled axes with units, legends, the paper figure they match.

Each function takes result objects (read back from the files the stages wrote) and returns
a matplotlib ``Figure``; :func:`save_figure` writes it as PNG and SVG atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from hp115id.io import atomic_write

if TYPE_CHECKING:
    from hp115id.modes_over_alpha import ModeSweep


#: matplotlib settings of the SVG files: text as text, and lines simplified to half a point
#: (0.18 mm; matplotlib's default is a ninth): a figure of noisy 1500-sample lines came out a
#: third smaller, and WeasyPrint, which draws the SVGs into the PDF reports, 30 % quicker.
SVG_STYLE: dict[Any, Any] = {"svg.fonttype": "none", "path.simplify_threshold": 0.5}
#: Resolution of the PNG files (dots per inch).
DPI = 130
#: zlib level of the PNG files: 3 wrote the report's figures in 0.71 s against 1.21 s at
#: PIL's default 6, for files 4 % larger (3.68 against 3.55 MB together).
PNG_LEVEL = 3
#: matplotlib settings of both files: text unhinted, so that it measures the same at the
#: PNG's 130 dpi as at the SVG's 72 (hinted, a 10-point title of 100 characters measured 9 pt
#: narrower at 130 dpi, one of 12 points 13 pt wider) and both files can share one box.
FIGURE_STYLE: dict[Any, Any] = {"text.hinting": "none"}


def save_figure(fig: Figure, stem: str | Path) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.svg`` (written to temp files, renamed),
    both cut to the figure's tight bounding box, found once (``bbox_inches="tight"`` lays
    the figure out again for each file to find its box: a third of the saving's time)."""
    stem = Path(stem)
    written = []
    with plt.rc_context(FIGURE_STYLE):
        fig.set_dpi(DPI)
        fig.draw_without_rendering()
        tight = fig.get_tightbbox().padded(plt.rcParams["savefig.pad_inches"])
        for ext in ("png", "svg"):
            target = stem.with_suffix(f".{ext}")
            style: dict[Any, Any] | None = SVG_STYLE if ext == "svg" else None
            options: dict[str, Any] = ({"metadata": {"Date": None}} if ext == "svg"
                                       else {"pil_kwargs": {"compress_level": PNG_LEVEL}})
            with atomic_write(target, "wb") as handle, plt.rc_context(style):
                fig.savefig(handle, format=ext, dpi=DPI, bbox_inches=tight, **options)
            written.append(target)
    plt.close(fig)
    return written


def mode_sweep_figure(sweeps: dict[str, ModeSweep],
                      points: list[dict[str, Any]] | None = None) -> Figure:
    """Dutch-roll frequency and real part against alpha, one line per variant (paper Fig. 12).

    Parameters
    ----------
    sweeps : dict
        Label -> the modes against alpha (``hp115id modes``).
    points : list of dict, optional
        Roots of analysed records (``alpha_deg, variant, method, frequency_hz,
        frequency_hz_sd, real_part, real_part_sd``), drawn with 2-sd error bars in their
        variant's colour, a marker per method (``timevector``, ``oe``), side by side.
    """
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6.5, 5.5))
    # the variants' frequencies differ by well under 1 %: wide solid under narrow dashed lines
    # keep every curve visible where they overlap
    styles: list[dict[str, Any]] = [{"lw": 3.0, "alpha": 0.6}, {"lw": 1.3, "ls": "--"},
                                    {"lw": 1.3, "ls": ":"}]
    for i, (label, sweep) in enumerate(sweeps.items()):
        sweep.plot(ax=ax, label=label, **styles[i % len(styles)])
    colours = {label: f"C{i}" for i, label in enumerate(sweeps)}
    shown: set[str] = set()
    kinds = {"timevector": ("time-vector fit", "o", -0.12), "oe": ("output error", "s", 0.12)}
    for point in points or []:
        variant = str(point.get("variant", ""))
        name, marker, offset = kinds.get(str(point.get("method", "timevector")),
                                         kinds["timevector"])
        tag = f"{variant} records, {name} (±2 sd)"
        for axis, key in ((ax[0], "frequency_hz"), (ax[1], "real_part")):
            axis.errorbar(point["alpha_deg"] + offset, point[key], yerr=2 * point[f"{key}_sd"],
                          fmt=marker, ms=4, capsize=3, color=colours.get(variant, "k"),
                          mfc="none" if marker == "s" else None,
                          label=tag if tag not in shown else None)
        shown.add(tag)
    ax[0].set_ylabel("frequency [Hz]")
    ax[1].set_ylabel("real part of root [1/s]\n(> 0: divergent)")
    ax[1].set_xlabel("trimmed angle of attack [deg]")
    # one legend, where neither the curves nor the record points are (both panels share it)
    legend = ax[0].get_legend()
    if legend is not None:
        legend.remove()
    ax[1].legend(title="model variant", loc="lower right", fontsize=8)
    fig.suptitle("Dutch roll at small amplitude: frequency and damping (cf. paper Fig. 12)")
    return fig
