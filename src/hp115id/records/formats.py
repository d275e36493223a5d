"""The raw record formats by name: each one's reader and the file endings it is chosen for.

Adding a format: write a reader ``read(path, mapping, units) -> RawChannels`` (its errors name
the file, line and column) and add one :class:`RecordFormat` entry to :data:`REGISTRY`;
``--format NAME``, pipeline files and ``hp115id.read_record(format=NAME)`` then know it, and
``auto`` chooses it for its endings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hp115id.errors import ParameterError
from hp115id.records.presets import preset_columns
from hp115id.records.readers import RawChannels, read_asc, read_mat, read_unit_csv
from hp115id.records.wpd import read_wpd_csv, read_wpd_json

Reader = Callable[[str, dict[str, str], dict[str, str]], RawChannels]


@dataclass(frozen=True)
class RecordFormat:
    """One raw format: its name, its reader, the endings ``auto`` picks it for."""

    name: str
    reader: Reader
    suffixes: tuple[str, ...]
    description: str


REGISTRY: dict[str, RecordFormat] = {f.name: f for f in (
    RecordFormat("csv", read_unit_csv, (), "CSV with a unit in each header (beta[deg], ...)"),
    RecordFormat("wpd-csv", read_wpd_csv, (), "WebPlotDigitizer CSV export"),
    RecordFormat("wpd-json", read_wpd_json, (".json",), "WebPlotDigitizer JSON project"),
    RecordFormat("asc", read_asc, (".asc", ".dat", ".txt"), "FVSysID whitespace columns"),
    RecordFormat("mat", read_mat, (".mat",), "MATLAB .mat (SIDPAC fdata/t, named vectors)"),
)}

#: the names ``--format`` takes
FORMATS = ("auto", *REGISTRY)


def detect_format(path: str) -> str:
    """The format of ``path``: by its ending, and for CSV by its first lines (a unit-header
    CSV or a WebPlotDigitizer export)."""
    suffix = Path(path).suffix.lower()
    for fmt in REGISTRY.values():
        if suffix in fmt.suffixes:
            return fmt.name
    from hp115id.records.validate import sniff_text

    sniff_text(path)
    with open(path, encoding="utf-8-sig", errors="replace") as handle:
        first, second = handle.readline(), handle.readline()
    if {c.strip().upper() for c in second.split(",")} <= {"X", "Y", ""} and second.strip():
        return "wpd-csv"
    try:
        [float(c) for c in first.split(",")]
    except ValueError:
        return "csv"
    return "wpd-csv"


def read_raw_channels(path: str, fmt: str, mapping: dict[str, str],
                      units: dict[str, str], preset: str | None = None) -> RawChannels:
    """Read ``path`` with the reader of ``fmt`` (``auto``: :func:`detect_format`); a
    ``preset``'s column map and units come under those given."""
    name = detect_format(path) if fmt == "auto" else fmt
    if name not in REGISTRY:
        raise ParameterError(f"unknown format {name!r}; use one of {FORMATS}")
    preset_map, preset_units = preset_columns(preset)
    given = set(mapping.values())
    mapping = {**{k: c for k, c in preset_map.items() if c not in given}, **mapping}
    return REGISTRY[name].reader(path, mapping, {**preset_units, **units})
