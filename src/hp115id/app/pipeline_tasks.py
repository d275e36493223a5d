"""The ``run`` task: a pipeline's out-of-date stages, each by calling its task function."""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hp115id.app import Outcome, task
from hp115id.errors import ParameterError


def run_stage_task(name: str, args: dict[str, Any], quiet: bool) -> Outcome:
    """Call the task ``name`` with a stage's ``args`` (``quiet`` where the task takes it); a
    failed computation, an argument the task does not take or one it needs and is not given
    is a stage failure."""
    fn = task(name)
    params = inspect.signature(fn).parameters
    unknown = sorted(set(args) - set(params))
    if unknown:
        raise ParameterError(f"task {name}: no argument {', '.join(unknown)} (it takes "
                             f"{', '.join(p for p in params if p != 'quiet')})")
    missing = [p for p, spec in params.items()
               if spec.default is inspect.Parameter.empty and p not in args]
    if missing:
        raise ParameterError(f"task {name}: needs argument {', '.join(missing)} in the "
                             "stage's args")
    call = {**args, "quiet": True} if quiet and "quiet" in params and "quiet" not in args \
        else dict(args)
    outcome = fn(**call)
    if outcome.failed:
        raise ParameterError(f"task {name}: {outcome.failures[0]}"
                             + (f" (+{len(outcome.failures) - 1} more)"
                                if len(outcome.failures) > 1 else ""))
    return outcome


def run(config: str | Path | Sequence[str | Path], stage: list[str] | None = None,
        force: bool = False, makefile: bool = False, list_stages: bool = False,
        summary: bool = False, quiet: bool = False, jobs: int = 1) -> Outcome:
    """Run every out-of-date stage of a pipeline (what ``make all`` does; ``jobs`` worker
    processes), or print its Make rules, its stages, or each stage's last run. Several
    pipeline files share the workers (``make all`` runs both bundled ones this way)."""
    from hp115id.pipeline import Pipeline

    paths = [config] if isinstance(config, str | Path) else list(config)
    if not paths:
        raise ParameterError("run: give at least one pipeline file")
    if len(paths) > 1 and stage:
        raise ParameterError("--stage names a stage of one pipeline: give one pipeline file")
    pipes = [Pipeline.load(Path(p)) for p in paths]
    outcomes = [_describe(pipe, makefile, list_stages, summary) for pipe in pipes]
    if all(o is not None for o in outcomes):
        return _joined([o for o in outcomes if o is not None], pipes)
    if len(pipes) == 1:
        return _ran(pipes[0], pipes[0].run(run_stage_task, stage or (), force, quiet, jobs))
    return _run_together(pipes, force, quiet, jobs)


def _describe(pipe: Any, makefile: bool, list_stages: bool, summary: bool) -> Outcome | None:
    from hp115id.pipeline import summary_lines

    if makefile:
        return Outcome(pipe, [], [pipe.makefile()])
    if list_stages:
        return Outcome(pipe, [], [f"{s.name}: {s.out}  <- {s.command}"
                                  for s in pipe.stages.values()])
    if summary:
        return Outcome(pipe, [], summary_lines(pipe.last_runs()))
    return None


def _ran(pipe: Any, reports: list[Any]) -> Outcome:
    from hp115id.pipeline import summary_lines

    failed = [r for r in reports if r.status == "failed"]
    outcome = Outcome(reports, [r.out for r in reports if r.out and r.status == "ran"],
                      summary_lines(reports))
    if failed:
        outcome.failures.append(f"stage {failed[0].name}: {failed[0].message}")
    return outcome


def _joined(outcomes: list[Outcome], pipes: list[Any]) -> Outcome:
    """One outcome of several pipelines' (a header line before each when there are more)."""
    if len(outcomes) == 1:
        return outcomes[0]
    lines: list[str] = []
    for pipe, outcome in zip(pipes, outcomes, strict=True):
        lines.append(f"== {pipe.config_path}")
        lines.extend(outcome.lines)
    joined = Outcome([o.result for o in outcomes], [f for o in outcomes for f in o.written],
                     lines)
    joined.failures.extend(f for o in outcomes for f in o.failures)
    return joined


def _run_together(pipes: list[Any], force: bool, quiet: bool, jobs: int) -> Outcome:
    """Every pipeline's out-of-date stages: on shared workers, or one pipeline after another
    with one job."""
    if jobs == 1:
        return _joined([_ran(p, p.run(run_stage_task, (), force, quiet)) for p in pipes], pipes)
    from hp115id.pipeline_scheduler import run_parallel

    for pipe in pipes:
        pipe.write_command_files()
    by_key = run_parallel([(p, list(p.stages.values())) for p in pipes], run_stage_task,
                          force, jobs)
    return _joined([_ran(p, [by_key[i, s] for s in p.stages if (i, s) in by_key])
                    for i, p in enumerate(pipes)], pipes)
