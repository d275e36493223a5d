"""Commands on limit cycles: ``limit-cycle``, ``oscillator``, ``sweep``, ``branch``,
``extrapolate``, ``uncertainty``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import limitcycle_tasks as tasks
from hp115id.app import uncertainty_tasks
from hp115id.cli.common import (
    AircraftOpt,
    AlphaFromOpt,
    AlphaOpt,
    AlphaToOpt,
    JobsOpt,
    JsonOpt,
    JsonOutOpt,
    PlotOpt,
    PointsOpt,
    QuietOpt,
    SchedulerOpt,
    TableOpt,
    VariantOpt,
    app,
    emit,
)


class Method(StrEnum):
    """Limit-cycle method."""

    approx = "approx"
    exact = "exact"


@app.command("limit-cycle")
def limit_cycle(
    aircraft: AircraftOpt = None,
    alpha_deg: AlphaOpt = 21.0,
    variant: VariantOpt = "flight",
    method: Annotated[Method, typer.Option(help="approx: averaging (Eqs. 9-12); exact: "
                                           "periodic orbits by shooting.")] = Method.approx,
    as_json: JsonOpt = False,
    out: JsonOutOpt = None,
) -> None:
    """Dutch-roll limit cycles at one alpha: amplitude, frequency, stability, Table 2."""
    emit(tasks.limit_cycle(aircraft, alpha_deg, variant, method.value, out), as_json=as_json,
         wrote_json=out is not None)


@app.command()
def oscillator(
    file: Annotated[Path, typer.Argument(help="TOML with [[term]] tables {x, v, coef}: "
                                         "F = sum coef x^x v^v in x'' + F(x, x') = 0.")],
    method: Annotated[Method, typer.Option(help="approx (harmonic balance) or exact.")]
    = Method.approx,
    sigma_max: Annotated[float, typer.Option(help="Largest amplitude searched.")] = 10.0,
    as_json: JsonOpt = False,
) -> None:
    """Limit cycles of x'' + F(x, x') = 0 (Van der Pol, Rayleigh, wing rock, ...)."""
    emit(tasks.oscillator(file, method.value, sigma_max), as_json=as_json)


@app.command()
def sweep(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per alpha and cycle.")],
    aircraft: AircraftOpt = None,
    variant: VariantOpt = "flight",
    alpha_deg_from: AlphaFromOpt = 10.0,
    alpha_deg_to: AlphaToOpt = 30.0,
    points: PointsOpt = 41,
    method: Annotated[Method, typer.Option(help="approx or exact.")] = Method.approx,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", help="PARAM=FROM:TO:N, repeatable: alpha_deg in degrees, any derivative "
        "(n3, yv, lp, ...) as factors on the model's value at every alpha. Makes an "
        "amplitude map (one row per grid point), resumable.")] = None,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    plot: Annotated[Path | None, typer.Option(help="Also write a figure (PNG and SVG) at "
                                              "this path without extension.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Limit-cycle amplitude and frequency against alpha (paper Figs. 10 and 13), or over a
    grid of alpha and model derivatives (--grid)."""
    emit(tasks.sweep(out, aircraft, variant, alpha_deg_from, alpha_deg_to, points,
                     method.value, grid, jobs, scheduler, plot, quiet), quiet)


@app.command()
def branch(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per orbit.")],
    aircraft: AircraftOpt = None,
    variant: VariantOpt = "flight",
    alpha_deg_to: Annotated[float | None, typer.Option(
        help="Stop when alpha passes this (deg); default the model's limit.")] = None,
    points: Annotated[int, typer.Option(help="Largest number of orbits.")] = 100,
    step: Annotated[float, typer.Option(help="Initial arclength step.")] = 0.02,
    quiet: QuietOpt = False,
) -> None:
    """Continuation of the limit cycles in alpha from the Hopf point (bifurcation diagram)."""
    emit(tasks.branch(out, aircraft, variant, alpha_deg_to, points, step, quiet), quiet)


@app.command()
def extrapolate(
    record: Annotated[Path, typer.Argument(help="Record CSV with unit headers (time[s], ...).")],
    channel: Annotated[str, typer.Option(help="Channel whose envelope is extrapolated.")]
    = "beta",
    lowpass_hz: Annotated[float | None, typer.Option(
        help="Zero-phase low-pass before peak picking (Hz); default 3x the record's dominant "
        "frequency.")] = None,
    as_json: JsonOpt = False,
    out_file: JsonOutOpt = None,
) -> None:
    """Terminal amplitude of a growing oscillation: sqrt(3) x inflection, and a refined fit."""
    emit(tasks.extrapolate(record, channel, lowpass_hz, out_file), as_json=as_json,
         wrote_json=out_file is not None)


@app.command("coupling-study")
def coupling_study(
    aircraft: AircraftOpt = None,
    alpha_deg: AlphaOpt = 21.0,
    variant: VariantOpt = "flight",
    duration: Annotated[float, typer.Option(help="Length of each run (s).")] = 500.0,
    table: TableOpt = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
    out_file: JsonOutOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """What the averaging theory leaves out (paper Fig. 13): the coupled equations (finite
    attitude, speed, alpha and q, the inertial coupling) flown with their effects added one at
    a time, each steady amplitude against the exact orbit of the paper's equations."""
    emit(tasks.coupling_study(aircraft, alpha_deg, variant, duration, out_file, table, plot,
                              quiet), quiet, as_json=as_json, wrote_json=out_file is not None)


@app.command()
def uncertainty(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with an [uncertainty] section.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    draws: Annotated[int | None, typer.Option(help="Monte Carlo draws (default: the "
                                              "config's).")] = None,
    method: Annotated[Method, typer.Option(help="approx (averaging) or exact orbits.")]
    = Method.approx,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    seed: Annotated[int | None, typer.Option(help="Root seed (default: the config's).")]
    = None,
    restart: Annotated[bool, typer.Option(
        help="Discard draws stored by an earlier run with other settings (otherwise such a "
        "store is refused).")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Carry the estimated derivatives' uncertainty to the limit cycle: sigma_s, omega_s and
    the divergence angle with 95 % intervals, the probability that a cycle exists, Monte
    Carlo beside the delta method. Draws stream to OUT/draws_<method>.jsonl: an interrupted
    run resumes."""
    emit(uncertainty_tasks.uncertainty(config, out, draws, method.value, jobs, scheduler, seed,
                                       restart, quiet), quiet)
