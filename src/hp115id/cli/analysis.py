"""Commands of the limit-cycle analysis of any model: ``orbits``, ``coupled-cycles``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import orbit_tasks
from hp115id.cli.common import (
    AircraftOpt,
    CoupledModelFileOpt,
    CoupledRecordsOpt,
    JsonOpt,
    JsonOutOpt,
    PlotOpt,
    QuietOpt,
    SectionOpt,
    TableOpt,
    app,
    emit,
)


@app.command()
def orbits(
    config: Annotated[Path, typer.Argument(
        help="Pipeline or model TOML with the model as a [models.NAME] section.")],
    model: Annotated[str, typer.Option("--model", help="The section's name.")],
    vary: Annotated[str, typer.Option(
        "--vary", help="NAME=FROM:TO: the constant, parameter or input continued in, and its "
        "range (the model's units, e.g. alpha=0.30:0.52 in rad).")],
    points: Annotated[int, typer.Option("--points", help="Orbits on the branch.")] = 100,
    out: Annotated[Path | None, typer.Option(
        "--out", help="The branch: .csv (one row per orbit) or .json (the whole result).")]
    = None,
    estimate: Annotated[Path | None, typer.Option(
        "--estimate", help="JSON of `hp115id estimate`: its estimates of the model's "
        "parameters replace their start values.")] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="NAME=VALUE: a parameter, input or constant (repeatable; after "
        "--estimate).")] = None,
    record: Annotated[str | None, typer.Option(
        "--record", help="A record (file, or a record of CONFIG) the model's constants read "
        "(first(), mean()).")] = None,
    guess: Annotated[list[str] | None, typer.Option(
        "--guess", help="STATE=VALUE: the equilibrium at FROM (repeatable); with --period-s, "
        "a point on an orbit at FROM to start from instead of a Hopf point.")] = None,
    period_s: Annotated[float | None, typer.Option(
        "--period-s", help="The period's guess of the orbit through --guess (s).")] = None,
    substeps: Annotated[int | None, typer.Option(
        "--substeps", help="RK4 steps per record interval for the record's constants "
        "(default: the section's).")] = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="The bifurcation diagram (path without extension: PNG + SVG).")] = None,
    state: Annotated[str | None, typer.Option(
        "--state", help="The state whose amplitude --plot draws (default: the largest).")]
    = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Periodic orbits of any model against one quantity: the equilibrium branch, its Hopf
    points, the orbit branch from the first by pseudo-arclength continuation (through
    folds), each orbit's period, amplitudes and Floquet stability."""
    emit(orbit_tasks.orbits(config, model, vary, points, out, estimate, settings, record, guess,
                            period_s, substeps, plot, state, quiet), quiet, as_json)


@app.command("coupled-cycles")
def coupled_cycles(
    records: CoupledRecordsOpt,
    model_file: CoupledModelFileOpt = Path("pipelines/hp115_coupled_model.toml"),
    model: SectionOpt = "hp115_coupled",
    aircraft: AircraftOpt = None,
    extrapolations: Annotated[list[str] | None, typer.Option(
        "--extrapolation", help="RECORD=JSON of `hp115id extrapolate --out` (RECORD the "
        "file's stem), used instead of extrapolating the record again.")] = None,
    settle_s: Annotated[float, typer.Option(
        help="How long the model is flown to steady state (s).")] = 1500.0,
    table: TableOpt = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
    out_file: JsonOutOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """The coupled equations' own limit cycle (paper Fig. 13's other side): at each record's
    alpha, the exact periodic orbit of the model file's equations, the same flown to steady
    state, the record extrapolated and the paper's equations' orbit."""
    emit(orbit_tasks.coupled_cycles([str(r) for r in records], model_file, model, aircraft,
                                    extrapolations, settle_s, out_file, table, plot, quiet),
         quiet, as_json=as_json, wrote_json=out_file is not None)
