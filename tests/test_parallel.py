"""One sweep on every backend: identical results, failures reported, interruptions resumed."""

from __future__ import annotations

import builtins
import json
from pathlib import Path
from typing import Any

import pytest

from hp115id.errors import InputFileError, ParameterError
from hp115id.parallel import (
    DaskBackend,
    JoblibBackend,
    SerialBackend,
    backend_for,
    rng_from,
    run_tasks,
    spawn_seeds,
    with_batch,
)
from tests.conftest import run_python


def noisy_square(task: dict[str, Any]) -> dict[str, Any]:
    """A task with randomness from its own seed; raises where asked."""
    if task.get("fail"):
        raise ValueError(f"bad x={task['x']}")
    if task.get("log"):
        with open(task["log"], "a", encoding="utf-8") as handle:
            handle.write(f"{task['x']}\n")
    rng = rng_from(task["seed"])
    return {"y": task["x"] ** 2 + float(rng.standard_normal()), "draws": rng.random(3).tolist()}


def squares(chunk: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`batched_square` of a whole chunk (logs the chunk's size; fails as a whole when
    one task would)."""
    with open(chunk[0]["log"], "a", encoding="utf-8") as handle:
        handle.write(f"batch {len(chunk)}\n")
    return [noisy_square({**task, "log": None}) for task in chunk]


@with_batch(squares)
def batched_square(task: dict[str, Any]) -> dict[str, Any]:
    """:func:`noisy_square` with a batched form."""
    return noisy_square(task)


def tasks(n: int = 24, **extra: Any) -> list[dict[str, Any]]:
    return [{"x": i, "seed": s, **extra} for i, s in enumerate(spawn_seeds(2026, n))]


def test_seeds_are_independent_and_reproducible() -> None:
    assert spawn_seeds(1, 3) == spawn_seeds(1, 3)
    values = [rng_from(s).random() for s in spawn_seeds(1, 100)]
    assert len(set(values)) == 100
    assert rng_from(spawn_seeds(1, 3)[2]).random() != rng_from(spawn_seeds(2, 3)[2]).random()


def test_serial_joblib_and_dask_agree_bit_for_bit() -> None:
    work = tasks()
    serial = run_tasks(noisy_square, work, SerialBackend(), chunk_size=5)
    joblib = run_tasks(noisy_square, work, JoblibBackend(2), chunk_size=3)
    with DaskBackend("local", n_workers=2) as dask:
        distributed = run_tasks(noisy_square, work, dask, chunk_size=4)
    assert json.dumps(serial.results) == json.dumps(joblib.results)
    assert json.dumps(serial.results) == json.dumps(distributed.results)
    assert not serial.failures and len(serial.completed) == len(work)


def test_a_failing_task_is_reported_and_the_rest_complete() -> None:
    work = tasks(10)
    work[3]["fail"] = True
    for backend in (SerialBackend(), JoblibBackend(2)):
        result = run_tasks(noisy_square, work, backend, chunk_size=4)
        assert [f.index for f in result.failures] == [3]
        assert result.failures[0].task["x"] == 3
        assert "ValueError: bad x=3" in result.failures[0].error
        assert result.results[3] is None
        assert sum(r is not None for r in result.results) == 9


def test_an_interrupted_sweep_resumes_without_recomputing(tmp_path: Path) -> None:
    log = tmp_path / "calls.txt"
    store = tmp_path / "store.jsonl"
    work = tasks(12, log=str(log))
    full = run_tasks(noisy_square, work, chunk_size=1, store=store)
    lines = store.read_text().splitlines()
    # Killed after 5 tasks, in the middle of writing the sixth line:
    store.write_text("\n".join(lines[:6]) + "\n" + lines[6][:17])
    log.write_text("")
    resumed = run_tasks(noisy_square, work, chunk_size=1, store=store)
    assert resumed.reused == 5
    assert len(log.read_text().split()) == 7  # only the 7 missing tasks ran again
    assert json.dumps(resumed.results) == json.dumps(full.results)
    with pytest.raises(InputFileError, match="holds results of a different sweep"):
        run_tasks(noisy_square, tasks(3), store=store)


def test_backend_options_and_a_missing_dask(monkeypatch: pytest.MonkeyPatch) -> None:
    assert isinstance(backend_for(None, None), SerialBackend)
    assert isinstance(backend_for(2, None), JoblibBackend)
    assert isinstance(backend_for(2, "local"), DaskBackend)
    with pytest.raises(ParameterError, match="--jobs must be at least 1"):
        backend_for(0, None)
    with pytest.raises(ParameterError, match="give tcp://HOST:PORT"), DaskBackend("nowhere"):
        pass
    real_import = builtins.__import__

    def no_dask(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("dask"):
            raise ImportError("no dask here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ParameterError, match=r"pip install 'hp115id\[distributed\]'"), \
            DaskBackend("local"):
        pass


def test_parallel_runs_ask_for_one_blas_thread_unless_told(monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    """With --jobs workers filling the cores, each worker's BLAS is asked for one thread; a
    count the user set stays."""
    import os

    from hp115id.pipeline_scheduler import BLAS_THREADS, single_threaded_blas

    for name in BLAS_THREADS:  # set, then deleted: restored as it was after the test
        monkeypatch.setenv(name, "placeholder")
        monkeypatch.delenv(name)
    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    single_threaded_blas()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ["MKL_NUM_THREADS"] == "1"
    assert os.environ["OMP_NUM_THREADS"] == "4"


def test_the_parent_imports_the_pdf_printer_only_for_a_report() -> None:
    """Before forking, the parent imports WeasyPrint (quietly: no DeprecationWarning) when a
    report will be printed, and not otherwise (a fresh process, so nothing else imported
    it)."""
    script = ("import sys, warnings\n"
              "from hp115id.pipeline_scheduler import preload\n"
              "preload(reports=False)\n"
              "assert 'weasyprint' not in sys.modules\n"
              "warnings.simplefilter('error', DeprecationWarning)\n"
              "preload(reports=True)\n"
              "assert 'weasyprint' in sys.modules\n")
    done = run_python(script)
    assert done.returncode == 0, done.stderr


def test_a_batched_task_function_runs_once_per_chunk_and_falls_back_on_a_failure(
        tmp_path: Path) -> None:
    """A task function with a batched form (:func:`with_batch`) is called once per chunk,
    with the same results as task by task; a chunk whose batch raises is run task by task,
    so the one failing task is reported by its index and the others of its chunk complete."""
    log = tmp_path / "log.txt"
    work = tasks(10, log=str(log))
    plain = run_tasks(noisy_square, tasks(10), chunk_size=4)
    batched = run_tasks(batched_square, work, chunk_size=4)
    assert json.dumps(batched.results) == json.dumps(plain.results)
    assert log.read_text().split("\n")[:-1] == ["batch 4", "batch 4", "batch 2"]
    log.unlink()
    work[5]["fail"] = True
    failing = run_tasks(batched_square, work, chunk_size=4)
    assert [f.index for f in failing.failures] == [5]
    assert "bad x=5" in failing.failures[0].error
    assert failing.results[4] == plain.results[4] and failing.results[6] == plain.results[6]
