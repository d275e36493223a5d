"""Running a pipeline's stages on several worker processes, each as soon as the stages it
reads from have finished.

One process per stage (what ``make -j2`` with a rule per stage does) pays Python's start-up
and the imports of numpy, scipy, pandas, matplotlib, cvxpy and numba for every stage: about a
second each, half the CPU time of ``make all``. Here the parent imports them once and forks
its workers (``jobs`` of them), which inherit the imported modules; each stage still runs its
task in a worker, writes its output atomically and records its inputs' sha256, exactly as
:meth:`hp115id.pipeline.Pipeline.run` does one after another.

Whether a stage is up to date is decided in the parent when the stages it depends on have
finished (their outputs may just have changed). After a failure no further stage starts; the
ones running finish.
"""

from __future__ import annotations

import importlib
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hp115id.pipeline import Pipeline, Stage, StageReport, TaskRunner

#: Imported by the parent before it forks, so that no worker imports them again.
PRELOAD = ("numpy", "scipy.integrate", "scipy.optimize", "scipy.signal", "scipy.linalg",
           "pandas", "matplotlib.pyplot", "cvxpy", "statsmodels.api", "numba", "tqdm",
           "hp115id.app")


def preload() -> None:
    """Import the heavy modules once (a module that is not installed is left out)."""
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            continue


def _run_in_worker(pipe: Pipeline, name: str, run_task: TaskRunner,
                   quiet: bool) -> StageReport:
    return pipe.run_stage(pipe.stages[name], run_task, quiet)


def producers(pipe: Pipeline) -> dict[str, set[str]]:
    """For each stage, the stages whose outputs it reads."""
    made_by = {stage.out: stage.name for stage in pipe.stages.values()}
    return {stage.name: {made_by[p] for p in stage.needs if p in made_by} - {stage.name}
            for stage in pipe.stages.values()}


def run_parallel(pipe: Pipeline, run_task: TaskRunner, selected: Sequence[Stage], force: bool,
                 jobs: int) -> dict[str, StageReport]:
    """Run ``selected`` (in the pipeline's order) on ``jobs`` forked workers, each stage
    quiet; reports by stage name. Stages that need a stage outside ``selected`` do not wait
    for it."""
    settled = {stage.name: pipe.check_stage(stage, force) for stage in selected}
    if all(report is not None for report in settled.values()):
        # nothing to run: no imports, no workers (``make all`` with nothing changed)
        return {name: report for name, report in settled.items() if report is not None}
    chosen = {stage.name for stage in selected}
    waits_for = {name: deps & chosen for name, deps in producers(pipe).items()
                 if name in chosen}
    reports: dict[str, StageReport] = {}
    pending = [stage.name for stage in selected]
    running: dict[Future[StageReport], str] = {}
    failed = False
    preload()
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        while pending or running:
            progressed = False
            for name in [] if failed else [n for n in pending
                                          if not (waits_for[n] - reports.keys())]:
                pending.remove(name)
                progressed = True
                report = pipe.check_stage(pipe.stages[name], force)
                if report is not None:  # up to date or skipped: its dependents may start
                    reports[name] = report
                    continue
                # stages in parallel show no bars of their own: they would interleave
                running[pool.submit(_run_in_worker, pipe, name, run_task, True)] = name
            if not running:
                if progressed and pending and not failed:
                    continue
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                name = running.pop(future)
                reports[name] = future.result()
                failed = failed or reports[name].status == "failed"
    return reports
