"""The application layer: one typed task per command, shared by the CLI and the pipeline.

A task takes the same keyword arguments as its command's flags (paths, numbers, names), does
the work through the library, writes its outputs atomically and returns an :class:`Outcome`:
the result object, the files written, the lines a person reads, the failures. The command line
(:mod:`hp115id.cli`) parses flags, calls the task and prints; the pipeline
(:mod:`hp115id.pipeline`) calls the task named by a stage's ``task`` with its ``args``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hp115id.errors import OutputFileError, ParameterError

#: the largest number of samples or grid points a command makes at once
MAX_ITEMS = 20_000_000
#: the largest number of alphas or orbits of a sweep, a mode sweep or a branch
MAX_POINTS = 100_000


@dataclass
class Outcome:
    """What a task did.

    Attributes
    ----------
    result : object
        The result object (or the JSON-ready dict the command prints with ``--json``).
    written : list of Path
        Files written.
    lines : list of str
        What to tell a person (not printed with ``--quiet``).
    warnings : list of str
        Printed on stderr even with ``--quiet``.
    failures : list of str
        Parts of the computation that failed: the command exits with code 1.
    json : dict, optional
        What ``--json`` prints.
    """

    result: Any = None
    written: list[Path] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    json: Any = None

    @property
    def failed(self) -> bool:
        """Whether any part of the computation failed."""
        return bool(self.failures)


#: task name (as in a stage's ``task``; the command's name with ``_`` for ``-``) -> where
TASKS: dict[str, str] = {
    "model": "hp115id.app.model_tasks:model",
    "modes": "hp115id.app.model_tasks:modes",
    "plot_modes": "hp115id.app.model_tasks:plot_modes",
    "simulate": "hp115id.app.record_tasks:simulate",
    "ingest": "hp115id.app.record_tasks:ingest",
    "bundle_data": "hp115id.app.record_tasks:bundle_data",
    "design_input": "hp115id.app.record_tasks:design_input",
    "verify_data": "hp115id.app.record_tasks:verify_data",
    "limit_cycle": "hp115id.app.limitcycle_tasks:limit_cycle",
    "oscillator": "hp115id.app.limitcycle_tasks:oscillator",
    "sweep": "hp115id.app.limitcycle_tasks:sweep",
    "branch": "hp115id.app.limitcycle_tasks:branch",
    "extrapolate": "hp115id.app.limitcycle_tasks:extrapolate",
    "coupling_study": "hp115id.app.limitcycle_tasks:coupling_study",
    "uncertainty": "hp115id.app.uncertainty_tasks:uncertainty",
    "orbits": "hp115id.app.orbit_tasks:orbits",
    "coupled_cycles": "hp115id.app.orbit_tasks:coupled_cycles",
    "estimate": "hp115id.app.estimate_tasks:estimate",
    "derivatives": "hp115id.app.estimate_tasks:derivatives",
    "validate": "hp115id.app.estimate_tasks:validate",
    "model_support": "hp115id.app.estimate_tasks:model_support",
    "fit_static": "hp115id.app.fit_tasks:fit_static",
    "calibrate": "hp115id.app.fit_tasks:calibrate",
    "predict_from_fits": "hp115id.app.fit_tasks:predict_from_fits",
    "figure": "hp115id.app.figure_tasks:figure",
    "report": "hp115id.app.report_tasks:report",
    "run": "hp115id.app.pipeline_tasks:run",
}


def task(name: str) -> Callable[..., Outcome]:
    """The task function registered as ``name`` (imported on first use)."""
    where = TASKS.get(name)
    if where is None:
        raise ParameterError(f"no task {name!r} (tasks: {', '.join(sorted(TASKS))})")
    module, _, function = where.partition(":")
    fn: Callable[..., Outcome] = getattr(importlib.import_module(module), function)
    return fn


def labelled(items: list[str] | None, flag: str = "LABEL=FILE") -> dict[str, Path]:
    """``["a=x.csv", ...]`` -> ``{"a": Path("x.csv")}``; a clear error for a bad item."""
    files: dict[str, Path] = {}
    for item in items or []:
        label, sep, path = item.partition("=")
        if not sep:
            raise ParameterError(f"{item!r}: expected {flag}")
        files[label] = Path(path)
    return files


def pairs(items: list[str] | None, flag: str) -> dict[str, str]:
    """``["KEY=VALUE", ...]`` -> dict; a clear error naming ``flag`` for a bad item."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(f"{flag} {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def aircraft_from(path: str | Path | None) -> Any:
    """The model of a task's ``aircraft`` argument (``None``: the bundled HP 115)."""
    from hp115id.aircraft import load_aircraft  # not hp115id.api: it imports every method

    return load_aircraft(path)


def write_json(obj: Any, out: str | Path | None) -> list[Path]:
    """Write a result object (``to_json``) or a plain dict to ``out`` when given."""
    if out is None:
        return []
    if hasattr(obj, "to_json"):
        obj.to_json(out)
    else:
        from hp115id.io import write_json_atomic

        write_json_atomic(out, obj)
    return [Path(out)]


def write_table_result(result: Any, out: str | Path) -> list[Path]:
    """A tabular result: its exact JSON beside (``.json``, written first), then its CSV
    (``result.write``), the file the pipeline and the user name."""
    target = Path(out)
    if target.suffix.lower() == ".json":
        raise ParameterError(f"{target}: give a .csv name (the JSON beside it is written too)")
    beside = target.with_suffix(".json")
    result.to_json(beside)
    result.write(target)
    return [target, beside]


def read_result(cls: Any, path: str | Path) -> Any:
    """A result written by a task: ``cls.read`` of the file, or of the JSON beside a CSV."""
    source = Path(path)
    return cls.read(source.with_suffix(".json") if source.suffix.lower() == ".csv" else source)


def output(path: str | Path, suffixes: tuple[str, ...], flag: str = "--out",
           inputs: tuple[str | Path, ...] = (), allow_raw: bool = False) -> Path:
    """An output path checked before anything is computed: its suffix says its format (one of
    ``suffixes``), it is writable, not inside ``data/raw`` and not one of the ``inputs``."""
    target = Path(path)
    if target.suffix.lower() not in suffixes:
        raise ParameterError(f"{flag} {target}: the suffix chooses the format, one of "
                             f"{', '.join(suffixes)} (not {target.suffix or 'none'!r})")
    return writable(target, inputs, allow_raw)


def writable(target: Path, inputs: tuple[str | Path, ...] = (), allow_raw: bool = False
             ) -> Path:
    """``target`` if it can be written: not a folder, below folders (not files), not inside a
    ``data/raw`` folder (raw data are never modified) and not one of the ``inputs``."""
    resolved = target.resolve()
    parts = resolved.parts
    if not allow_raw and any(parts[i:i + 2] == ("data", "raw") for i in range(len(parts))):
        raise OutputFileError(f"{target}: inside data/raw, where raw data are never written; "
                              "write under data/processed or anywhere else")
    for source in inputs:
        if Path(source).resolve() in (resolved, resolved.with_suffix(".json")):
            raise OutputFileError(f"{target}: would overwrite the input {source}; write "
                                  "elsewhere")
    if target.is_dir():
        raise OutputFileError(f"{target}: is a folder; give a file name")
    for parent in resolved.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputFileError(f"{target}: {parent} is a file, not a folder")
            break
    return target


def finite(value: float, flag: str) -> float:
    """A finite number, or an error naming the flag."""
    if isinstance(value, bool) or value != value or value in (float("inf"), float("-inf")):
        raise ParameterError(f"{flag} must be a finite number, got {value!r}")
    return value


def positive(value: float, flag: str) -> float:
    """A finite number > 0, or an error naming the flag."""
    if finite(value, flag) <= 0:
        raise ParameterError(f"{flag} must be a positive number, got {value!r}")
    return value


def count(value: int, flag: str, low: int, high: int = MAX_POINTS) -> int:
    """A whole number in [low, high], or an error naming the flag (and the memory above)."""
    if value < low:
        raise ParameterError(f"{flag} must be >= {low}, got {value}")
    if value > high:
        raise ParameterError(f"{flag} {value} is more than {high} (about "
                             f"{value * 8 * 20 / 1e9:.3g} GB of memory would be needed)")
    return value


DEG = math.pi / 180
