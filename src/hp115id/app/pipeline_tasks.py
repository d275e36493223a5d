"""The ``run`` task: a pipeline's out-of-date stages, each by calling its task function."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

from hp115id.app import Outcome, task
from hp115id.errors import ParameterError


def run_stage_task(name: str, args: dict[str, Any], quiet: bool) -> Outcome:
    """Call the task ``name`` with a stage's ``args`` (``quiet`` where the task takes it); a
    failed computation or an argument the task does not take is a stage failure."""
    fn = task(name)
    params = inspect.signature(fn).parameters
    unknown = sorted(set(args) - set(params))
    if unknown:
        raise ParameterError(f"task {name}: no argument {', '.join(unknown)} (it takes "
                             f"{', '.join(p for p in params if p != 'quiet')})")
    call = {**args, "quiet": True} if quiet and "quiet" in params and "quiet" not in args \
        else dict(args)
    outcome = fn(**call)
    if outcome.failed:
        raise ParameterError(f"task {name}: {outcome.failures[0]}"
                             + (f" (+{len(outcome.failures) - 1} more)"
                                if len(outcome.failures) > 1 else ""))
    return outcome


def run(config: str | Path, stage: list[str] | None = None, force: bool = False,
        makefile: bool = False, list_stages: bool = False, summary: bool = False,
        quiet: bool = False, jobs: int = 1) -> Outcome:
    """Run every out-of-date stage of a pipeline (what ``make all`` does; ``jobs`` worker
    processes), or print its Make rules, its stages, or each stage's last run."""
    from hp115id.pipeline import Pipeline, summary_lines

    pipe = Pipeline.load(Path(config))
    if makefile:
        return Outcome(pipe, [], [pipe.makefile()])
    if list_stages:
        return Outcome(pipe, [], [f"{s.name}: {s.out}  <- {s.command}"
                                  for s in pipe.stages.values()])
    if summary:
        return Outcome(pipe, [], summary_lines(pipe.last_runs()))
    reports = pipe.run(run_stage_task, stage or (), force, quiet, jobs)
    failed = [r for r in reports if r.status == "failed"]
    outcome = Outcome(reports, [r.out for r in reports if r.out and r.status == "ran"],
                      summary_lines(reports))
    if failed:
        outcome.failures.append(f"stage {failed[0].name}: {failed[0].message}")
    return outcome
