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
ones running finish. Several pipeline files can share one set of workers (``hp115id run A.toml
B.toml --jobs 2``), and a process of its own compiles the numba kernels from the start.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hp115id.pipeline import Pipeline, Stage, StageReport, TaskRunner

#: The BLAS libraries' thread counts (read when numpy and scipy load their OpenBLAS).
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: Imported by the parent before it forks, so that no worker imports them again.
PRELOAD = ("numpy", "scipy.integrate", "scipy.optimize", "scipy.signal", "scipy.linalg",
           "pandas", "matplotlib.pyplot", "cvxpy",
           "statsmodels.regression.linear_model", "numba", "tqdm", "filterpy.kalman",
           "hp115id.app", "hp115id.api")


def preload(reports: bool = False) -> None:
    """Import the heavy modules once (a module that is not installed is left out), and
    WeasyPrint when ``reports`` (a report stage will run: otherwise each worker printing one
    would import it, on a fresh checkout compiling its byte code, 3.6 s, at the same time)."""
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            continue
    if reports:
        from hp115id.report.render import load_printer

        load_printer()


def single_threaded_blas() -> None:
    """One BLAS thread in each process, unless the environment says otherwise: with
    ``--jobs`` workers already filling the cores, numpy's and scipy's OpenBLAS each start a
    thread per core in every worker and those threads compete for the same cores (five fresh
    ``make all`` runs of one commit interleaved with as many at two threads: 62.0 s mean
    against 69.5 s, on a noisy machine). Effective only before numpy is imported (the command
    line calls it first); a process that has numpy keeps its BLAS."""
    for name in BLAS_THREADS:
        os.environ.setdefault(name, "1")


#: What a worker runs stages of: the pipelines and the task runner, put here by the pool's
#: initializer in each worker (the workers are forked, so these are inherited from the
#: parent's memory), never in the parent. Submitting the pipeline with every stage instead
#: pickled it each time (160 kB, 69 stages) and the worker unpickled it, 20 ms a stage,
#: most of it rebuilding every stage's paths: about 3 s of a fresh make all's CPU.
_WORKER: dict[str, Any] = {}


def _adopt(pipes: Sequence[Pipeline], run_task: TaskRunner) -> None:
    _WORKER.update(pipes=pipes, run_task=run_task)


def _run_in_worker(index: int, name: str, quiet: bool) -> StageReport:
    pipe = _WORKER["pipes"][index]
    return pipe.run_stage(pipe.stages[name], _WORKER["run_task"], quiet)


def compile_kernels() -> None:
    """Compile (or load) every numba kernel, each under its module's lock
    (:mod:`hp115id.kernel_cache`): run in a process of its own at the start of a parallel run,
    so the stages that need a kernel find it compiled, or wait for it, instead of each
    compiling it when it gets there. The nonlinear models' kernels come first: the coupling
    study and the orbits of the paper's model need them a few seconds in, and while the EKF's
    (the longest, 10-14 s) came first both workers could be waiting at once (one for each),
    a core idle; the derivatives stage, which waits for the EKF's, leaves the other worker
    running the stages that need neither."""
    from hp115id.estimation import ekf_kernel, simulation_kernels
    from hp115id.kernel_cache import compiled
    from hp115id.limitcycle import kernels
    from hp115id.model import kernels as model_kernels

    model_kernels.ready("simulate")  # nonlinear models' records (the other groups on demand)
    for module in (ekf_kernel, kernels, simulation_kernels):
        compiled(module.__file__ or "", module._warm_up)


def producers(pipe: Pipeline) -> dict[str, set[str]]:
    """For each stage, the stages whose outputs it reads."""
    made_by = {stage.out: stage.name for stage in pipe.stages.values()}
    return {stage.name: {made_by[p] for p in stage.needs if p in made_by} - {stage.name}
            for stage in pipe.stages.values()}


#: a stage of one of the pipelines run together: (index of its pipeline, stage name)
Key = tuple[int, str]


def run_parallel(runs: Sequence[tuple[Pipeline, Sequence[Stage]]], run_task: TaskRunner,
                 force: bool, jobs: int) -> dict[Key, StageReport]:
    """Run the selected stages of one or more pipelines (each in its pipeline's order) on
    ``jobs`` forked workers, each stage quiet; reports by (pipeline index, stage name).
    Stages that need a stage that is not selected do not wait for it."""
    stages = {(i, stage.name): (pipe, stage) for i, (pipe, selected) in enumerate(runs)
              for stage in selected}
    settled = {key: pipe.check_stage(stage, force) for key, (pipe, stage) in stages.items()}
    if all(report is not None for report in settled.values()):
        # nothing to run: no imports, no workers (``make all`` with nothing changed)
        return {key: report for key, report in settled.items() if report is not None}
    waits_for = {(i, name): {(i, d) for d in deps} & stages.keys()
                 for i, (pipe, _) in enumerate(runs) for name, deps in producers(pipe).items()
                 if (i, name) in stages}
    reports: dict[Key, StageReport] = {}
    pending = list(stages)
    running: dict[Future[StageReport], Key] = {}
    failed = False
    context = multiprocessing.get_context("fork")
    # forked before the imports: it imports numba (and byte-compiles it on a fresh checkout)
    # while this process imports the rest
    compiler = context.Process(target=compile_kernels, daemon=True)
    compiler.start()
    preload(reports=any(stage.task == "report" for key, (_, stage) in stages.items()
                        if settled[key] is None))
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_adopt,
                             initargs=([pipe for pipe, _ in runs], run_task)) as pool:
        while pending or running:
            progressed = False
            for key in [] if failed else [k for k in pending
                                         if not (waits_for[k] - reports.keys())]:
                pending.remove(key)
                progressed = True
                pipe, stage = stages[key]
                report = pipe.check_stage(stage, force)
                if report is not None:  # up to date or skipped: its dependents may start
                    reports[key] = report
                    continue
                # stages in parallel show no bars of their own: they would interleave
                running[pool.submit(_run_in_worker, key[0], stage.name, True)] = key
            if not running:
                if progressed and pending and not failed:
                    continue
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                key = running.pop(future)
                reports[key] = future.result()
                failed = failed or reports[key].status == "failed"
    compiler.join()
    return reports
