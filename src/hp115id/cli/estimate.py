"""Commands of estimation and fitting: ``estimate``, ``validate``, ``derivatives``,
``model-support``, ``calibrate``, ``fit-static``, ``predict-from-fits``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import estimate_tasks, fit_tasks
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
    VariantOpt,
    app,
    emit,
)
from hp115id.cli.limitcycle import Method
from hp115id.estimation.methods import METHODS

EstimationMethod = StrEnum("EstimationMethod", {m: m for m in METHODS})  # type: ignore[misc]


@app.command()
def estimate(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML (pipelines/*.toml).")],
    method: Annotated[EstimationMethod, typer.Option(help="Estimation method.")]
    = EstimationMethod.ee,  # type: ignore[attr-defined]
    record: Annotated[str | None, typer.Option(help="Record name (default: the method's).")]
    = None,
    out: Annotated[Path | None, typer.Option(
        help="Full result JSON (default data/processed/<pipeline>/estimate_<method>.json).")]
    = None,
    as_json: JsonOpt = False,
    use: Annotated[list[str] | None, typer.Option(
        "--use", help="METHOD=RESULT.json: an earlier result this method starts from (its "
        "start_from, noise from oe or fem) instead of running that method again.")] = None,
    quiet: QuietOpt = False,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE (TOML value): override a key of the method's "
        "[estimate.METHOD] section, e.g. --set stabilization=eigen.")] = None,
) -> None:
    """Estimate aerodynamic derivatives from a pipeline's records."""
    emit(estimate_tasks.estimate(config, method.value, record, out, use, quiet, settings),
         quiet, as_json)


@app.command("model-support")
def model_support(
    records: CoupledRecordsOpt,
    model_file: CoupledModelFileOpt = Path("pipelines/hp115_coupled_model.toml"),
    model: SectionOpt = "hp115_coupled",
    aircraft: AircraftOpt = None,
    t_end: Annotated[float, typer.Option(help="Window of every record from 0 (s).")] = 300.0,
    table: TableOpt = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
    out_file: JsonOutOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Which model do the records support (paper Fig. 13 the other way round): records of
    the coupled equations identified with the coupled model file and with the paper's
    equations (the EKF, then output error), n1, n3 and l1 against the truth."""
    emit(estimate_tasks.model_support([str(r) for r in records], model_file, model, aircraft,
                                      t_end, out_file, table, plot, quiet), quiet,
         as_json=as_json, wrote_json=out_file is not None)


@app.command()
def validate(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML (pipelines/*.toml).")],
    record: Annotated[str, typer.Option(help="The validation record's name in the pipeline.")],
    estimate_files: Annotated[list[str], typer.Option(
        "--estimate", help="LABEL=JSON of `hp115id estimate`; repeatable, one per method.")],
    out: Annotated[Path, typer.Option(
        "--out", help="Path without extension: JSON result, CSV + Markdown table, PNG + SVG "
        "residuals.")],
    per_record: Annotated[list[str] | None, typer.Option(
        "--per-record", help="A parameter re-estimated on the record (default: [estimate.oe]'s "
        "per_record); repeatable.")] = None,
    model: Annotated[str | None, typer.Option(
        help="Model under [models] (default: [estimate.oe]'s).")] = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly every method's estimates on a record they were not fitted to (SIDPAC's prediction
    maneuver): only the biases and initial states re-estimated; residual rms per output."""
    emit(estimate_tasks.validate(config, record, estimate_files, out, per_record, model,
                                 quiet), quiet, as_json)


@app.command()
def derivatives(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with a [derivatives] section.")],
    out: Annotated[Path, typer.Option("--out", help="Output CSV.")],
    quiet: QuietOpt = False,
) -> None:
    """Derivatives against alpha from every method on the pipeline's Dutch-roll records,
    beside the model's truth (one row per record, method and parameter)."""
    emit(estimate_tasks.derivatives(config, out, quiet), quiet)


@app.command()
def calibrate(
    facts: Annotated[Path | None, typer.Argument(
        help="Facts TOML ([[fact]] and [[free]] tables, e.g. data/raw/hp115/facts.toml).")]
    = None,
    out: Annotated[Path, typer.Option("--out", help="The calibrated model (TOML).")]
    = Path("data/processed/aircraft_calibrated.toml"),
    aircraft: AircraftOpt = None,
    table: Annotated[Path | None, typer.Option(
        help="Also write the facts table here (Markdown and CSV).")] = None,
    exact: Annotated[bool, typer.Option(
        "--exact/--no-exact", help="Check the cycle facts on exact orbits.")] = True,
    observed: Annotated[list[Path] | None, typer.Option(
        "--observed", help="JSON of `hp115id extrapolate`: its terminal sideslip amplitude "
        "(with its sd) is a fact at the record's alpha; repeatable.")] = None,
    free: Annotated[list[str] | None, typer.Option(
        "--free", help="NAME[=START][:LOW:HIGH], e.g. n3[0]=1.2:0:10: a free coefficient "
        "(replaces the file's); repeatable.")] = None,
    method: Annotated[Method, typer.Option(
        help="Limit cycles of the fit: approx (averaging) or exact orbits.")] = Method.approx,
    as_json: JsonOpt = False,
) -> None:
    """Fit free sideslip coefficients of a model to stated facts (neutral damping, frequency,
    bank and yaw amplitudes, ...) or to observed limit-cycle amplitudes (n3 from flight);
    per fact the value reached and its residual in tolerances, the coefficients' standard
    errors and correlation, and which facts conflict."""
    emit(fit_tasks.calibrate(facts, out, aircraft, table, exact, list(observed or []), free,
                             method.value), as_json=as_json)


@app.command("fit-static")
def fit_static(
    table: Annotated[Path, typer.Argument(help="Static table: raw CSV with unit headers "
                                          "(alpha[deg], beta[deg], CY, Cl, Cn) or ingested.")],
    coefficient: Annotated[str, typer.Option(help="Cn, CY or Cl.")] = "Cn",
    degree: Annotated[str, typer.Option(help="1, 3, 5 or auto (lowest BIC).")] = "auto",
    constraint: Annotated[list[str] | None, typer.Option(
        help="Named constraint, e.g. 'n3>=1e-4' or 'slope>=0[0:0.35]'; repeatable.")] = None,
    joint_alpha_degree: Annotated[int | None, typer.Option(
        help="Fit all alphas at once, coefficients polynomial in alpha of this degree.")]
    = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples for the stderr.")] = 200,
    out: Annotated[Path | None, typer.Option(
        help="Fits JSON (default data/processed/fits/<table>_<coefficient>.json).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Constrained odd-polynomial fits of a tunnel coefficient against sideslip (cvxpy)."""
    emit(fit_tasks.fit_static(table, coefficient, degree, constraint, joint_alpha_degree,
                              bootstrap, out), as_json=as_json)


@app.command("predict-from-fits")
def predict_from_fits(
    fits: Annotated[list[Path], typer.Argument(help="Fits JSON files (Cn, and CY/Cl).")],
    aircraft: AircraftOpt = None,
    variant: VariantOpt = "flight",
    method: Annotated[Method, typer.Option(help="approx or exact.")] = Method.approx,
    as_json: JsonOpt = False,
    out: JsonOutOpt = None,
) -> None:
    """Limit cycles predicted from fitted polynomials over the fitted alpha range."""
    emit(fit_tasks.predict_from_fits(list(fits), aircraft, variant, method.value, out),
         as_json=as_json, wrote_json=out is not None)
