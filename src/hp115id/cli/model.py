"""Commands on the linear model: ``model``, ``modes``, ``plot-modes``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import model_tasks as tasks
from hp115id.cli.common import (
    AircraftOpt,
    AlphaFromOpt,
    AlphaOpt,
    AlphaToOpt,
    JsonOpt,
    JsonOutOpt,
    PointsOpt,
    QuietOpt,
    VariantOpt,
    app,
    emit,
)


@app.command()
def model(aircraft: AircraftOpt = None, alpha_deg: AlphaOpt = 19.0,
          variant: VariantOpt = "flight", as_json: JsonOpt = False,
          out: JsonOutOpt = None) -> None:
    """The model at one alpha: numbers of Eqs. (1a)-(1e), the quartic of Eq. (2), the modes."""
    emit(tasks.model(aircraft, alpha_deg, variant, out), as_json=as_json,
         wrote_json=out is not None)


@app.command()
def modes(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per alpha.")],
    aircraft: AircraftOpt = None,
    variant: VariantOpt = "flight",
    alpha_deg_from: AlphaFromOpt = 2.0,
    alpha_deg_to: AlphaToOpt = 32.0,
    points: PointsOpt = 61,
    quiet: QuietOpt = False,
) -> None:
    """Linear modes against alpha (the paper's Fig. 12: frequency and damping)."""
    emit(tasks.modes(out, aircraft, variant, alpha_deg_from, alpha_deg_to, points, quiet),
         quiet)


@app.command("plot-modes")
def plot_modes(
    sweeps: Annotated[list[str], typer.Argument(help="LABEL=CSV written by `hp115id modes`.")],
    out: Annotated[Path, typer.Option("--out", help="Figure path without extension "
                                      "(PNG and SVG are written).")],
    records: Annotated[list[str] | None, typer.Option(
        "--records", help="LABEL=CSV of a free-oscillation record (repeatable): its root by "
        "the time-vector method, at the alpha in its JSON sidecar.")] = None,
    t_start: Annotated[float, typer.Option(
        "--t-start", help="Analyse the records from this time (s), after the input.")] = 0.0,
    methods: Annotated[list[str] | None, typer.Option(
        "--method", help="timevector (default) or oe: how each record's root is found; "
        "repeatable.")] = None,
    aircraft: AircraftOpt = None,
) -> None:
    """Figure of Dutch-roll frequency and damping against alpha (paper Fig. 12)."""
    emit(tasks.plot_modes(sweeps, out, records, t_start, methods, aircraft))
