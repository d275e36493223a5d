"""Parallel execution: the Monte Carlo's draws batched per chunk against draw by draw, the
speed-up of 2 workers over 1 on a 2000-draw exact-orbit Monte Carlo (the machine has 2
cores), and the per-task overhead of each backend (a task that does nothing, one task per
round trip)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from hp115id.parallel import DaskBackend, JoblibBackend, SerialBackend, run_tasks
from hp115id.uncertainty import RelativeCovariance, UncertaintyStudy


def nothing(task: dict[str, Any]) -> dict[str, Any]:
    """A task that does nothing (for the overhead)."""
    return {}


def _overhead(backend: Any, n: int = 400) -> float:
    tasks = [{"i": i} for i in range(n)]
    run_tasks(nothing, tasks[:20], backend)  # warm the workers up
    start = time.perf_counter()
    run_tasks(nothing, tasks, backend, chunk_size=1)
    return (time.perf_counter() - start) / n


def _batching(dist: RelativeCovariance) -> None:
    """The pipeline's studies (57 alphas by averaging, 2 by exact orbits), 500 draws each:
    one batched evaluation per chunk against one per draw (chunks of one), interleaved."""
    import numpy as np

    for method, alphas in (("approx", np.linspace(18.0, 32.0, 57).tolist()),
                           ("exact", [21.0, 25.0])):
        study = UncertaintyStudy(Path("data/raw/hp115/aircraft.toml"), "flight", dist,
                                 alphas, method, seed=1)
        study.run(20)  # warm up
        best = {1: np.inf, 0: np.inf}
        for _ in range(2):
            for size in (1, 0):
                start = time.process_time()
                study.run(500, chunk_size=size or None)
                best[size] = min(best[size], time.process_time() - start)
        print(f"   500-draw Monte Carlo ({method}, {len(alphas)} alpha): batched per chunk "
              f"{best[0] / 500 * 1e3:5.2f} ms a draw, draw by draw {best[1] / 500 * 1e3:5.2f}"
              f" ms: {best[1] / best[0]:4.1f}x")


def run() -> None:
    """Print the batching's gain, the speed-up and the overheads."""
    import numpy as np

    dist = RelativeCovariance(("n1", "n3", "nr", "lp"),
                              np.diag(np.square([0.01, 0.02, 0.005, 0.005])))
    _batching(dist)
    study = UncertaintyStudy(Path("data/raw/hp115/aircraft.toml"), "flight", dist, [23.0],
                             "exact", seed=1)
    times = {}
    for workers, backend in ((1, SerialBackend()), (2, JoblibBackend(2))):
        start = time.perf_counter()
        study.run(2000, backend, chunk_size=20)
        times[workers] = time.perf_counter() - start
        print(f"   2000-draw exact-orbit Monte Carlo, {workers} worker(s): "
              f"{times[workers]:6.1f} s" + ("  (target <= 10 s on one worker)"
                                            if workers == 1 else ""))
    print(f"   speed-up of 2 workers over 1: {times[1] / times[2]:5.2f}x")
    print(f"   per-task overhead, serial: {_overhead(SerialBackend()) * 1e6:8.1f} us")
    print(f"   per-task overhead, joblib (2 processes): "
          f"{_overhead(JoblibBackend(2)) * 1e6:8.1f} us")
    try:
        with DaskBackend("local", n_workers=2) as dask:
            print(f"   per-task overhead, dask LocalCluster (2 processes): "
                  f"{_overhead(dask) * 1e6:8.1f} us")
    except Exception as exc:  # dask missing or the cluster would not start
        print(f"   dask: skipped ({exc})")
