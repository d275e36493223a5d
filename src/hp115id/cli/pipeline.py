"""The ``run`` command: a pipeline's stages (what ``make all`` runs)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hp115id.app import pipeline_tasks
from hp115id.cli.common import QuietOpt, app, emit


@app.command()
def run(
    config: Annotated[list[Path], typer.Argument(
        help="Pipeline TOML (pipelines/*.toml); several share the --jobs workers.")],
    stage: Annotated[list[str] | None, typer.Option(
        "--stage", help="Run only this stage (repeatable).")] = None,
    force: Annotated[bool, typer.Option(help="Run even if up to date.")] = False,
    makefile: Annotated[bool, typer.Option(
        "--makefile", help="Print the stages as Make rules instead of running them.")] = False,
    list_stages: Annotated[bool, typer.Option("--list", help="List the stages.")] = False,
    summary: Annotated[bool, typer.Option(
        "--summary", help="Print each stage's last run (what, how long, where) and stop.")]
    = False,
    jobs: Annotated[int, typer.Option(
        "--jobs", "-j", min=1, help="Worker processes: stages run as soon as the stages "
        "they read from have finished (with more than one, stages show no progress bars; "
        "the summary is printed at the end).")] = 1,
    quiet: QuietOpt = False,
) -> None:
    """Run every out-of-date stage of a pipeline (what `make all` does), then print one line
    per stage: what ran, how long, where the output is. With more than one job each worker's
    BLAS runs one thread (unless OPENBLAS_NUM_THREADS or OMP_NUM_THREADS says otherwise)."""
    if jobs > 1:
        from hp115id.pipeline_scheduler import single_threaded_blas

        single_threaded_blas()
    outcome = pipeline_tasks.run(config, stage, force, makefile, list_stages, summary, quiet,
                                 jobs)
    quiet_run = quiet and not (makefile or list_stages or summary)
    if outcome.failed:
        for line in outcome.lines:
            typer.echo(line, err=True)
    emit(outcome, quiet_run or outcome.failed)
