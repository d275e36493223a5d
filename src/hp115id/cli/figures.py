"""Commands that draw: ``figure`` and ``report``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import figure_tasks, report_tasks
from hp115id.cli.common import AircraftOpt, QuietOpt, VariantOpt, app, emit

FigureKind = StrEnum("FigureKind", {k.replace("-", "_"): k  # type: ignore[misc]
                                    for k in figure_tasks.FIGURE_KINDS})


@app.command()
def figure(
    kind: Annotated[FigureKind, typer.Argument(help="amplitude (Figs. 10/13), branch "
                                               "(bifurcation diagram), envelope (Fig. 11), "
                                               "table2, extrapolation-table, ...")],
    out: Annotated[Path, typer.Option("--out", help="Path without extension (PNG + SVG; "
                                      "CSV + Markdown for tables).")],
    sweep_files: Annotated[list[str] | None, typer.Option(
        "--sweep", help="LABEL=CSV of `hp115id sweep` (amplitude).")] = None,
    branch_files: Annotated[list[str] | None, typer.Option(
        "--branch", help="LABEL=CSV of `hp115id branch` (amplitude, branch), or (branch) "
        "LABEL=JSON of `hp115id orbits` with alpha varied (rad), drawn over it.")] = None,
    extrapolation_files: Annotated[list[Path] | None, typer.Option(
        "--extrapolation", help="JSON of `hp115id extrapolate --json` (amplitude, envelope)."
    )] = None,
    record: Annotated[Path | None, typer.Option(help="Growth record CSV (envelope).")] = None,
    approx_file: Annotated[Path | None, typer.Option(
        "--approx", help="JSON of `hp115id limit-cycle --method approx --json` (table2).")]
    = None,
    exact_file: Annotated[Path | None, typer.Option(
        "--exact", help="JSON of `hp115id limit-cycle --method exact --json` (table2).")]
    = None,
    title: Annotated[str, typer.Option(help="Figure title (amplitude).")] = "",
    prediction_files: Annotated[list[str] | None, typer.Option(
        "--prediction", help="LABEL=JSON of `hp115id predict-from-fits --json` (amplitude, "
        "quintic).")]
    = None,
    joint_fit: Annotated[Path | None, typer.Option(
        help="Joint Cn fit JSON of `hp115id fit-static --joint-alpha-degree` (n3-comparison).")]
    = None,
    estimate_files: Annotated[list[str] | None, typer.Option(
        "--estimate", help="LABEL=JSON of `hp115id estimate` with n1, n3 (n3-comparison).")]
    = None,
    record_files: Annotated[list[str] | None, typer.Option(
        "--records", help="LABEL=CSV of a record (responses).")] = None,
    reference: Annotated[Path | None, typer.Option(
        help="Published estimates CSV (estimates-table).")] = None,
    table: Annotated[Path | None, typer.Option(
        help="Tunnel table CSV (static-fits).")] = None,
    fit_files: Annotated[list[str] | None, typer.Option(
        "--fit", help="COEFFICIENT=JSON of `hp115id fit-static`, CY, Cl or Cn (static-fits); "
        "LABEL=JSON of C_n fits (quintic)."
    )] = None,
    aircraft: AircraftOpt = None,
    alpha_deg: Annotated[float, typer.Option(help="Alpha of the comparison (deg).")] = 21.0,
    variant: VariantOpt = "flight",
) -> None:
    """Draw a figure or table from result files (reports/figures): the limit-cycle analysis
    (amplitude, branch, envelope, table2, extrapolation-table, n3-comparison), derivatives
    against alpha (--approx: the derivatives CSV), responses (--records), uncertainty
    (--approx/--exact: uncertainty summaries), residuals (--estimate: an output-error
    result), estimates-table (--estimate LABEL=JSON ..., --reference CSV), model-table,
    prediction-table (--prediction LABEL=JSON ...), static-fits (--table CSV, --fit
    COEFFICIENT=JSON ..., --alpha-deg: paper Fig. 6)."""
    emit(figure_tasks.figure(
        kind.value, out, sweep_files, branch_files, list(extrapolation_files or []), record,
        approx_file, exact_file, title, prediction_files, joint_fit, estimate_files,
        record_files, reference, aircraft, alpha_deg, variant, table, fit_files))


@app.command()
def report(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with a [report] section.")],
    headline: Annotated[Path | None, typer.Option(
        help="Also write the headline table as Markdown here.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Write the pipeline's HTML report (self-contained, figures as SVG) and PDF report from
    the files its stages wrote."""
    emit(report_tasks.report(config, headline, quiet), quiet)
