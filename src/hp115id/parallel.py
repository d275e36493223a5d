"""Mapping tasks over one process, local processes (joblib) or a dask.distributed cluster.

Every sweep and Monte Carlo in hp115id goes through :func:`run_tasks`:

- a *task* is a JSON-ready dict; the function applied to it is a module-level function (so it
  pickles) that returns a JSON-ready dict;
- tasks are sent in chunks (one round trip per chunk) and come back in any order; a progress
  bar counts tasks;
- with a ``store`` (a JSON-lines file), every finished task is appended as it arrives, so a
  killed sweep restarts where it stopped: tasks already in the store are not run again (the
  store's first line fingerprints the task list, so a different sweep is refused);
- a task that raises is reported by its index and its parameters (:class:`TaskFailure`), and
  the others complete;
- a task function may have a batched form (:func:`with_batch`) that computes a whole chunk
  at once (the Monte Carlo draws: one vectorised evaluation per chunk).

Randomness: :func:`spawn_seeds` gives each task its own child of one
``numpy.random.SeedSequence``, so results are bit-identical for a given seed whatever the
backend, the number of workers or the chunk size.

Backends: :class:`SerialBackend` (in-process), :class:`JoblibBackend` (``--jobs N``, loky
processes) and :class:`DaskBackend` (``--scheduler tcp://HOST:PORT`` for an existing cluster,
``--scheduler local`` for a LocalCluster on 127.0.0.1 without a dashboard). dask is the
``distributed`` extra; without it, asking for a scheduler says how to install it.
"""

from __future__ import annotations

import hashlib
import json
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from hp115id.errors import InputFileError, ParameterError

Task = dict[str, Any]
TaskFunction = Callable[[Task], dict[str, Any]]
ChunkResult = list[tuple[int, bool, Any]]


@dataclass(frozen=True)
class TaskFailure:
    """A task that raised: its index, its parameters and the error."""

    index: int
    task: Task
    error: str


@dataclass
class MapResult:
    """Results in task order (``None`` where a task failed) and the failures."""

    results: list[dict[str, Any] | None]
    failures: list[TaskFailure] = field(default_factory=list)
    reused: int = 0

    @property
    def completed(self) -> list[dict[str, Any]]:
        return [r for r in self.results if r is not None]


def spawn_seeds(seed: int, n: int) -> list[list[int]]:
    """``n`` independent child seeds of ``SeedSequence(seed)``, JSON-ready."""
    children = np.random.SeedSequence(seed).spawn(n)
    return [[int(seed), *map(int, c.spawn_key)] for c in children]


def rng_from(seed: Sequence[int]) -> np.random.Generator:
    """The generator of a child seed from :func:`spawn_seeds`."""
    return np.random.default_rng(np.random.SeedSequence(seed[0], spawn_key=tuple(seed[1:])))


def with_batch(batch: Callable[[Sequence[Task]], list[dict[str, Any]]]
               ) -> Callable[[TaskFunction], TaskFunction]:
    """Declare that ``batch`` computes a chunk of the decorated task function's tasks at
    once (its results, in order, equal to the function's on each): :func:`run_chunk` then
    calls it once per chunk."""
    def attach(fn: TaskFunction) -> TaskFunction:
        fn.batch = batch  # type: ignore[attr-defined]
        return fn
    return attach


def run_chunk(fn: TaskFunction, chunk: list[tuple[int, Task]]) -> ChunkResult:
    """Apply ``fn`` to each task of a chunk (its :func:`with_batch` form to the whole chunk
    when it has one); a failure is caught and returned, not raised: where the batch raises,
    the tasks are run one by one, so the failure is reported by its task."""
    batch = getattr(fn, "batch", None)
    if batch is not None and len(chunk) > 1:
        try:
            values = batch([task for _, task in chunk])
            return [(index, True, value)
                    for (index, _), value in zip(chunk, values, strict=True)]
        except Exception:  # one by one below: each failure by its task
            pass
    out: ChunkResult = []
    for index, task in chunk:
        try:
            out.append((index, True, fn(task)))
        except Exception as exc:  # reported per task: the sweep goes on
            last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
            where = f" ({Path(last.filename).name}:{last.lineno})" if last else ""
            out.append((index, False, f"{type(exc).__name__}: {exc}{where}"))
    return out


class Backend(Protocol):
    """Something that runs chunks and yields their results as they finish."""

    name: str

    def imap(self, fn: TaskFunction, chunks: list[list[tuple[int, Task]]]
             ) -> Iterator[ChunkResult]: ...


class SerialBackend:
    """In-process, in order."""

    name = "serial"

    def imap(self, fn: TaskFunction, chunks: list[list[tuple[int, Task]]]
             ) -> Iterator[ChunkResult]:
        for chunk in chunks:
            yield run_chunk(fn, chunk)


@dataclass
class JoblibBackend:
    """Local worker processes (joblib's loky backend); results as they complete."""

    n_jobs: int = 2
    name: str = "joblib"

    def imap(self, fn: TaskFunction, chunks: list[list[tuple[int, Task]]]
             ) -> Iterator[ChunkResult]:
        from joblib import Parallel, delayed

        parallel = Parallel(n_jobs=self.n_jobs, return_as="generator_unordered")
        yield from parallel(delayed(run_chunk)(fn, chunk) for chunk in chunks)


@dataclass
class DaskBackend(AbstractContextManager["DaskBackend"]):
    """A dask.distributed cluster: ``address`` ``tcp://HOST:PORT`` or ``local`` (a
    LocalCluster of ``n_workers`` single-threaded processes on 127.0.0.1, no dashboard,
    closed on exit)."""

    address: str
    n_workers: int = 2
    name: str = "dask"
    _client: Any = None
    _cluster: Any = None

    def __enter__(self) -> DaskBackend:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ParameterError(
                "--scheduler needs dask.distributed, which is not installed: "
                "pip install 'hp115id[distributed]' (or: make setup, which installs it)"
            ) from None
        if self.address == "local":
            self._cluster = LocalCluster(n_workers=self.n_workers, threads_per_worker=1,
                                         processes=True, host="127.0.0.1",
                                         dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            if not self.address.startswith(("tcp://", "tls://", "ws://", "wss://")):
                raise ParameterError(f"--scheduler {self.address!r}: give tcp://HOST:PORT "
                                     "or 'local'")
            try:
                self._client = Client(self.address, timeout=10)
            except OSError as exc:
                raise ParameterError(f"--scheduler {self.address}: cannot connect "
                                     f"({exc})") from None
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def imap(self, fn: TaskFunction, chunks: list[list[tuple[int, Task]]]
             ) -> Iterator[ChunkResult]:
        from dask.distributed import as_completed

        if self._client is None:
            raise RuntimeError("use DaskBackend as a context manager")
        futures = self._client.map(run_chunk, [fn] * len(chunks), chunks, pure=False)
        for future in as_completed(futures):
            yield future.result()


def backend_for(jobs: int | None, scheduler: str | None) -> Any:
    """The backend the CLI options ask for (``--jobs N`` or ``--scheduler``)."""
    if scheduler is not None:
        return DaskBackend(scheduler, n_workers=jobs or 2)
    if jobs is None or jobs == 1:
        return SerialBackend()
    if jobs < 1:
        raise ParameterError(f"--jobs must be at least 1, got {jobs}")
    return JoblibBackend(jobs)


# ---------------------------------------------------------------- the results store
def fingerprint(name: str, tasks: Sequence[Task]) -> str:
    """Hash of a sweep's name and tasks: a store belongs to exactly one sweep."""
    text = json.dumps([name, list(tasks)], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _read_store(path: Path, stamp: str) -> dict[int, dict[str, Any]]:
    """Finished tasks in a store; a torn last line (killed mid-write) is ignored."""
    done: dict[int, dict[str, Any]] = {}
    with path.open(encoding="utf-8") as handle:
        lines = handle.read().splitlines()
    if not lines:
        return done
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError:
        header = {}
    if header.get("fingerprint") != stamp:
        raise InputFileError(f"{path}: holds results of a different sweep (fingerprint "
                             f"{header.get('fingerprint')!r}, this one {stamp!r}); use "
                             "another output folder or delete it")
    for line in lines[1:]:
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if row.get("ok"):
            done[int(row["index"])] = row["value"]
    return done


def _cut_torn_line(store: Path) -> None:
    """Cut a last line without its newline (a run killed mid-write), so that what is
    appended next starts a line of its own."""
    if not store.is_file():
        return
    data = store.read_bytes()
    if data and not data.endswith(b"\n"):
        with store.open("r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)


def run_tasks(fn: TaskFunction, tasks: Sequence[Task], backend: Any = None,
              chunk_size: int = 1, store: Path | None = None, progress: bool = False,
              desc: str = "tasks", name: str = "sweep") -> MapResult:
    """Run ``fn`` on every task (see the module docstring).

    Parameters
    ----------
    fn : callable
        Module-level function ``task -> dict``.
    tasks : sequence of dict
        JSON-ready task parameters.
    backend : SerialBackend, JoblibBackend or DaskBackend (entered), optional
        Default serial.
    chunk_size : int
        Tasks per round trip.
    store : Path, optional
        JSON-lines file results are streamed to (and resumed from).
    """
    if chunk_size < 1:
        raise ParameterError(f"chunk size must be at least 1, got {chunk_size}")
    backend = backend or SerialBackend()
    stamp = fingerprint(name, tasks)
    done: dict[int, dict[str, Any]] = {}
    if store is not None and store.exists():
        done = _read_store(store, stamp)
    results: list[dict[str, Any] | None] = [done.get(i) for i in range(len(tasks))]
    todo = [(i, tasks[i]) for i in range(len(tasks)) if i not in done]
    chunks = [todo[k:k + chunk_size] for k in range(0, len(todo), chunk_size)]
    failures: list[TaskFailure] = []
    handle = None
    if store is not None:
        store.parent.mkdir(parents=True, exist_ok=True)
        _cut_torn_line(store)
        fresh = not store.exists() or store.stat().st_size == 0
        handle = store.open("a", encoding="utf-8")
        if fresh:
            handle.write(json.dumps({"fingerprint": stamp, "name": name,
                                     "tasks": len(tasks)}) + "\n")
    try:
        with tqdm(total=len(tasks), initial=len(done), desc=desc, unit="task", leave=False,
                  disable=not progress) as bar:
            for chunk_result in backend.imap(fn, chunks):
                for index, ok, value in chunk_result:
                    if ok:
                        results[index] = value
                    else:
                        failures.append(TaskFailure(index, tasks[index], str(value)))
                    if handle is not None:
                        handle.write(json.dumps({"index": index, "ok": ok, "value": value
                                                 if ok else None, "error": None if ok
                                                 else value}) + "\n")
                if handle is not None:
                    handle.flush()
                bar.update(len(chunk_result))
    finally:
        if handle is not None:
            handle.close()
    failures.sort(key=lambda f: f.index)
    return MapResult(results, failures, reused=len(done))
