"""What every command shares: the typer app, the common options, and :func:`emit`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from hp115id.app import Outcome

app = typer.Typer(
    name="hp115id",
    help="Flight-test records to aerodynamic derivatives and Dutch-roll limit cycles (HP 115).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

AircraftOpt = Annotated[Path | None, typer.Option(
    "--aircraft", help="Aircraft TOML file (default: the HP 115 model bundled with hp115id).")]
AlphaOpt = Annotated[float, typer.Option("--alpha-deg", help="Trimmed angle of attack (deg).")]
VariantOpt = Annotated[
    str, typer.Option("--variant", help="Model variant: simulator (1/2 y_v) or flight.")
]
AlphaFromOpt = Annotated[float, typer.Option(help="First alpha (deg).")]
AlphaToOpt = Annotated[float, typer.Option(help="Last alpha (deg).")]
PointsOpt = Annotated[int, typer.Option(help="Number of alpha values.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
JsonOutOpt = Annotated[Path | None, typer.Option(
    "--out", help="Write the JSON object to this file (atomically) instead of printing.")]
def _version(value: bool) -> None:
    if value:
        from hp115id._version import __version__

        typer.echo(f"hp115id {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version,
                                       is_eager=True, help="Print the version and exit.")
          ) -> None:
    """Flight-test records to aerodynamic derivatives and Dutch-roll limit cycles (HP 115)."""


TableOpt = Annotated[Path | None, typer.Option(
    help="Also write the table here (Markdown and CSV).")]
PlotOpt = Annotated[Path | None, typer.Option(
    help="Also draw the figure here (path without extension: PNG + SVG).")]
CoupledRecordsOpt = Annotated[list[Path], typer.Option(
    "--record", help="A record of the coupled equations (CSV with its JSON sidecar); "
    "repeatable.")]
CoupledModelFileOpt = Annotated[Path, typer.Option(
    help="TOML with the coupled equations as a [models.NAME] section.")]
SectionOpt = Annotated[str, typer.Option(help="The section's name.")]
JobsOpt = Annotated[int | None, typer.Option(
    "--jobs", help="Local worker processes (joblib); with --scheduler local, its workers.")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="dask.distributed scheduler: tcp://HOST:PORT, or 'local' for a "
    "LocalCluster on 127.0.0.1 (needs the 'distributed' extra).")]


def emit(outcome: Outcome, quiet: bool = False, as_json: bool = False,
         wrote_json: bool = False) -> None:
    """Print what a task did: its JSON (``--json``), else its lines (not with ``--quiet``);
    warnings and failures on stderr. A failed computation exits with code 1."""
    for warning in outcome.warnings:
        typer.echo(warning, err=True)
    if as_json and not wrote_json:
        typer.echo(json.dumps(outcome.json, indent=2, default=_plain))
    elif not quiet and not wrote_json:
        for line in outcome.lines:
            typer.echo(line)
    for failure in outcome.failures:
        typer.echo(f"hp115id: {failure}", err=True)
    if outcome.failed:
        raise typer.Exit(1)


def _plain(value: Any) -> Any:
    from hp115id.results import json_default

    return json_default(value)
