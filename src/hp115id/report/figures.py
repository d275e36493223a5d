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


def save_figure(fig: Figure, stem: str | Path) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.svg`` (written to temp files, renamed)."""
    stem = Path(stem)
    written = []
    for ext in ("png", "svg"):
        target = stem.with_suffix(f".{ext}")
        with atomic_write(target, "wb") as handle:
            fig.savefig(handle, format=ext, dpi=130, bbox_inches="tight",
                        metadata={"Date": None} if ext == "svg" else None)
        written.append(target)
    plt.close(fig)
    return written


def mode_sweep_figure(sweeps: dict[str, ModeSweep]) -> Figure:
    """Dutch-roll frequency and real part against alpha, one line per variant (paper Fig. 12).

    Parameters
    ----------
    sweeps : dict
        Label -> the modes against alpha (``hp115id modes``).
    """
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(6.5, 5.5))
    # the variants' frequencies differ by well under 1 %: wide solid under narrow dashed lines
    # keep every curve visible where they overlap
    styles: list[dict[str, Any]] = [{"lw": 3.0, "alpha": 0.6}, {"lw": 1.3, "ls": "--"},
                                    {"lw": 1.3, "ls": ":"}]
    for i, (label, sweep) in enumerate(sweeps.items()):
        sweep.plot(ax=ax, label=label, **styles[i % len(styles)])
    ax[0].set_ylabel("frequency [Hz]")
    ax[1].set_ylabel("real part of root [1/s]\n(> 0: divergent)")
    ax[1].set_xlabel("trimmed angle of attack [deg]")
    for a in ax:
        a.legend(title="model variant")
    fig.suptitle("Dutch roll at small amplitude: frequency and damping (cf. paper Fig. 12)")
    return fig
