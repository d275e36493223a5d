"""Amplitude maps: limit cycles over alpha x any model derivatives (``--grid n3=0.5:2:7``).

A grid axis other than ``alpha_deg`` scales a derivative at every alpha by the given factors
(:meth:`Aircraft.scaled`: ``n3=0.5:2:7`` is n3 x 0.5 ... x 2 in 7 steps; ``yv`` is ``y1``). Each
combination of the non-alpha axes is one task of :func:`hp115id.parallel.run_tasks` (all the
alphas at once: the averaging is vectorised over alpha), so the map runs serially, on local
processes or on a dask cluster, and resumes after an interruption.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id.errors import ParameterError
from hp115id.io import atomic_write
from hp115id.parallel import MapResult, run_tasks


def parse_grid(text: str) -> tuple[str, list[float]]:
    """``NAME=FROM:TO:N`` -> (name, N values from FROM to TO)."""
    name, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or not name.strip() or len(parts) != 3:
        raise ParameterError(f"--grid {text!r}: expected PARAM=FROM:TO:N, e.g. n3=0.5:2:7")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ParameterError(f"--grid {text!r}: FROM and TO must be numbers and N a whole "
                             "number") from None
    if n < 1:
        raise ParameterError(f"--grid {text!r}: N must be at least 1")
    return name.strip(), np.linspace(lo, hi, n).tolist()


def grid_point(task: dict[str, Any]) -> dict[str, Any]:
    """One combination of factors, every alpha (a task for :func:`run_tasks`)."""
    from hp115id.uncertainty import cached_aircraft, predict_cycles

    aircraft = cached_aircraft(task["aircraft"], task.get("aircraft_sha256")).scaled(
        task["factors"])
    return predict_cycles(aircraft, task["variant"], task["alphas_deg"], task["method"])


def grid_tasks(aircraft: Path, variant: str, method: str, alphas_deg: Sequence[float],
               axes: Sequence[tuple[str, list[float]]]) -> list[dict[str, Any]]:
    names = [n for n, _ in axes]
    if len(set(names)) != len(names):
        raise ParameterError(f"--grid: each parameter once (got {names})")
    from hp115id.io import sha256_of

    base = {"aircraft": str(aircraft), "aircraft_sha256": sha256_of(aircraft),
            "variant": variant, "method": method,
            "alphas_deg": [float(a) for a in alphas_deg]}
    combos = itertools.product(*(values for _, values in axes)) if axes else [()]
    return [{**base, "factors": dict(zip(names, combo, strict=True))} for combo in combos]


def grid_frame(tasks: Sequence[dict[str, Any]], result: MapResult) -> pd.DataFrame:
    """One row per (combination, alpha); failed combinations are left out."""
    rows = []
    for task, res in zip(tasks, result.results, strict=True):
        if res is None:
            continue
        for j, alpha in enumerate(task["alphas_deg"]):
            rows.append({**{f"{k}_factor": v for k, v in task["factors"].items()},
                         "alpha_deg": alpha, "exists": res["exists"][j],
                         "sigma_s_rad": res["sigma_s_rad"][j], "omega_s": res["omega_s"][j]})
    return pd.DataFrame(rows)


def run_grid(tasks: list[dict[str, Any]], out: Path, backend: Any = None,
             progress: bool = False) -> MapResult:
    """Run, streaming to ``OUT.partial.jsonl``; write ``out`` (CSV) atomically. The partial
    file is removed when every task succeeded (kept otherwise, so a rerun retries only the
    failed ones)."""
    store = out.with_name(out.name + ".partial.jsonl")
    result = run_tasks(grid_point, tasks, backend, chunk_size=1, store=store,
                       progress=progress, desc="amplitude map", name="grid")
    frame = grid_frame(tasks, result)
    with atomic_write(out) as handle:
        frame.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")
    if not result.failures:
        store.unlink(missing_ok=True)
    return result
