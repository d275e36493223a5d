"""Readers, one per raw format, each returning :class:`RawChannels` (SI, per-channel times).

Formats: CSV with units in the headers (``beta[deg]``), WebPlotDigitizer JSON projects and CSV
exports (:mod:`hp115id.records.wpd`), FVSysID ``.asc`` (whitespace, no header: a column map
names channels and units), MATLAB ``.mat`` (SIDPAC-style ``t``/``fdata`` or named vectors).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import InputFileError
from hp115id.records.channels import CHANNELS, standard_name
from hp115id.records.units import SI_NAME, lookup, split_header
from hp115id.records.validate import (
    check_time,
    is_number,
    numeric_columns,
    numeric_columns_finite,
    read_text,
    sniff_text,
)

FloatArray = NDArray[np.float64]


@dataclass
class RawChannel:
    """One channel as read: its own times (s) and values in SI units."""

    time_s: FloatArray
    values: FloatArray
    unit_si: str
    source: str
    first_line: int = 1


@dataclass
class RawChannels:
    """What a reader returns; ``uniform`` when all channels share one time vector."""

    path: str
    reader: str
    channels: dict[str, RawChannel] = field(default_factory=dict)
    uniform: bool = True
    notes: dict[str, Any] = field(default_factory=dict)


def _lookup_option(options: dict[str, str], *keys: str) -> str | None:
    for key in keys:
        if key in options:
            return options[key]
    return None


def resolve(column: str, default_unit: str | None, mapping: dict[str, str],
            units: dict[str, str], where: str) -> tuple[str, str | None]:
    """Standard channel name and unit of a column, after ``--map`` and ``--units``."""
    name = _lookup_option(mapping, column) or standard_name(column)
    unit = _lookup_option(units, column, name)
    if unit is None:
        unit = default_unit
    return name, unit


def to_si(values: FloatArray, unit: str | None, name: str, where: str) -> tuple[FloatArray, str]:
    """A raw column in SI units (and the SI unit's name), checked against the channel's
    dimension; the message names the column and where it is."""
    if unit is None:
        if CHANNELS.get(name) == "dimensionless":
            return values, "1"
        raise InputFileError(f"{where}: column {name!r} has no unit; write it in the header as "
                             f"{name}[unit] or give --units {name}=UNIT")
    u = lookup(unit, f"{where}, column {name!r}")
    expected = CHANNELS.get(name)
    if expected is not None and u.dimension != expected:
        raise InputFileError(f"{where}, column {name!r}: unit {unit!r} is a {u.dimension}, "
                             f"but {name} is a {expected}")
    converted = values * u.scale
    if u.offset:
        converted += u.offset  # in place: one pass less over a million-row column
    return converted, SI_NAME[u.dimension]


def read_unit_csv(path: str, mapping: dict[str, str], units: dict[str, str]) -> RawChannels:
    """CSV, one header line with ``name[unit]`` cells; a ``time`` column is required.

    Fast path: pandas' C parser straight to float. Only when that fails is the file read
    again as text, to name the line and column of the first bad cell.
    """
    sniff_text(path)
    numeric = _fast_numeric(path)
    if numeric is None:
        text = read_text(path)
        try:
            frame = pd.read_csv(io.StringIO(text), dtype=str, skipinitialspace=True,
                                keep_default_na=False)
        except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            message = f"{path}: not a readable CSV table ({exc})".replace("\n", " ")
            raise InputFileError(message) from None
        _check_headers(frame, path)
        numeric = numeric_columns(frame, path, first_line=2)
    else:
        _check_headers(numeric, path)
        numeric_columns_finite(numeric, path, first_line=2)
    headers = [str(c) for c in numeric.columns]
    out = RawChannels(path=path, reader="csv")
    seen: dict[str, str] = {}
    parsed = []
    for header in headers:
        raw_name, unit = split_header(header)
        name, unit = resolve(raw_name, unit, mapping, units, path)
        if name in seen:
            raise InputFileError(f"{path}, line 1: columns {seen[name]!r} and {header!r} both "
                                 f"map to channel {name!r}")
        seen[name] = header
        parsed.append((header, name, unit))
    if "time" not in seen:
        raise InputFileError(f"{path}, line 1: no time column (a header 'time[s]' or "
                             "--map COL=time)")
    t_header = seen["time"]
    t, _ = to_si(numeric[t_header].to_numpy(), next(u for h, n, u in parsed if n == "time"),
               "time", path)
    check_time(t, path, first_line=2, column=t_header)
    for header, name, unit in parsed:
        if name == "time":
            continue
        values, unit_si = to_si(numeric[header].to_numpy(), unit, name, path)
        out.channels[name] = RawChannel(t, values, unit_si, header, first_line=2)
    out.channels["time"] = RawChannel(t, t, "s", t_header, first_line=2)
    return out


def _fast_numeric(path: str) -> pd.DataFrame | None:
    """Parse straight to float, or ``None`` when any cell is not a number."""
    try:
        # no skipinitialspace: the C parser's float conversion skips leading blanks itself
        # (the option costs a third of the parse); the header cells are stripped here
        frame = pd.read_csv(path, dtype=float, engine="c", encoding="utf-8-sig")
    except (ValueError, TypeError, pd.errors.ParserError, pd.errors.EmptyDataError,
            UnicodeDecodeError, OverflowError):
        return None
    frame.columns = [str(c).lstrip() for c in frame.columns]
    return frame


def _check_headers(frame: pd.DataFrame, path: str) -> None:
    if frame.empty:
        raise InputFileError(f"{path}: header but no data rows")
    headers = [str(c) for c in frame.columns]
    if any(h.startswith("Unnamed") for h in headers):
        col = next(i for i, h in enumerate(headers, 1) if h.startswith("Unnamed"))
        raise InputFileError(f"{path}, line 1, column {col}: empty header cell")


def _indexed(path: str, matrix: FloatArray, mapping: dict[str, str], units: dict[str, str],
             reader: str, first_line: int) -> RawChannels:
    """Channels from a header-less matrix: ``mapping`` keys are 1-based column numbers."""
    if not mapping:
        raise InputFileError(f"{path}: {reader} files have no header; name columns with "
                             "--map COL=CHANNEL (1-based) and --units COL=UNIT")
    ncol = matrix.shape[1]
    out = RawChannels(path=path, reader=reader)
    named: dict[str, int] = {}
    for key, name in mapping.items():
        try:
            col = int(key)
        except ValueError:
            raise InputFileError(f"{path}: --map {key}={name}: column must be a number "
                                 f"(1..{ncol})") from None
        if not 1 <= col <= ncol:
            raise InputFileError(f"{path}: --map {key}={name}: the file has columns 1..{ncol}")
        named[standard_name(name)] = col
    if "time" not in named:
        raise InputFileError(f"{path}: no time column in the map (--map COL=time)")
    t_col = named["time"]
    t_unit = _lookup_option(units, str(t_col), "time") or "s"
    t, _ = to_si(matrix[:, t_col - 1], t_unit, "time", path)
    check_time(t, path, first_line=first_line, column=f"column {t_col}")
    out.channels["time"] = RawChannel(t, t, "s", f"column {t_col}", first_line)
    for name, col in named.items():
        if name == "time":
            continue
        unit = _lookup_option(units, str(col), name)
        values, unit_si = to_si(matrix[:, col - 1], unit, name, f"{path}, column {col}")
        out.channels[name] = RawChannel(t, values, unit_si, f"column {col}", first_line)
    return out


def read_asc(path: str, mapping: dict[str, str], units: dict[str, str]) -> RawChannels:
    """FVSysID ASCII: whitespace-separated numbers, no header."""
    text = read_text(path)
    rows = []
    width = None
    for line_no, line in enumerate(text.splitlines(), 1):
        cells = line.split()
        if not cells:
            continue
        if width is None:
            width = len(cells)
        elif len(cells) != width:
            raise InputFileError(f"{path}, line {line_no}: {len(cells)} columns, expected "
                                 f"{width}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(i for i, c in enumerate(cells, 1) if not is_number(c))
            raise InputFileError(f"{path}, line {line_no}, column {bad}: non-numeric value "
                                 f"{cells[bad - 1]!r}") from None
    matrix = np.asarray(rows, dtype=float)
    bad_rows = np.nonzero(~np.isfinite(matrix).all(axis=1))[0]
    if len(bad_rows):
        raise InputFileError(f"{path}: NaN or infinite values at line(s) "
                             f"{', '.join(str(r + 1) for r in bad_rows[:5])}")
    return _indexed(path, matrix, mapping, units, "asc", first_line=1)


def _read_mat73(path: str) -> dict[str, np.ndarray]:
    """The numeric variables of a MATLAB v7.3 (HDF5) file, as MATLAB sees them (HDF5 holds
    each matrix column-major, so transposed)."""
    import h5py

    out: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, "r") as f:
            for name, item in f.items():
                if isinstance(item, h5py.Dataset) and item.dtype.kind in "fiu":
                    out[name] = np.asarray(item[()], dtype=float).T
    except OSError as exc:
        raise InputFileError(f"{path}: not a readable MATLAB v7.3 file ({exc})") from None
    if not out:
        raise InputFileError(f"{path}: a MATLAB v7.3 file without numeric matrices")
    return out


def read_mat(path: str, mapping: dict[str, str], units: dict[str, str]) -> RawChannels:
    """MATLAB file: SIDPAC-style ``fdata`` matrix (with ``t``, or time in a mapped column),
    or named vectors whose names are channels (``--map NAME=CHANNEL`` renames)."""
    from scipy.io import loadmat

    if not Path(path).is_file():
        raise InputFileError(f"{path}: file not found")
    with open(path, "rb") as handle:
        hdf5 = handle.read(520)[512:520] == b"\x89HDF\r\n\x1a\n"  # v7.3: HDF5 after 512 bytes
    try:
        content = _read_mat73(path) if hdf5 else loadmat(path, squeeze_me=False)
    except NotImplementedError:  # scipy's word for a v7.3 file it cannot read
        content = _read_mat73(path)
    except InputFileError:
        raise
    except Exception as exc:  # scipy raises MatReadError, ValueError, ... for a bad file
        raise InputFileError(f"{path}: not a readable MATLAB file ({exc})") from None
    variables = {k: v for k, v in content.items() if not k.startswith("__")}
    if "fdata" in variables:
        matrix = np.asarray(variables["fdata"], dtype=float)
        if matrix.ndim != 2:
            raise InputFileError(f"{path}: fdata is not a matrix (shape {matrix.shape})")
        mapping = {k: v for k, v in mapping.items() if not k.isdigit()
                   or int(k) <= matrix.shape[1]}
        if not mapping:
            raise InputFileError(f"{path}: an fdata matrix has no channel names: give "
                                 "--preset sidpac (SIDPAC's standard channel numbering) or "
                                 "--map COL=CHANNEL with --units COL=UNIT")
        if "t" in variables and not any(v == "time" for v in mapping.values()):
            t = np.asarray(variables["t"], dtype=float).ravel()
            if len(t) != matrix.shape[0]:
                raise InputFileError(f"{path}: t has {len(t)} samples, fdata "
                                     f"{matrix.shape[0]} rows")
            matrix = np.column_stack([matrix, t])
            mapping = {**mapping, str(matrix.shape[1]): "time"}
        return _indexed(path, matrix, mapping, units, "mat", first_line=1)
    out = RawChannels(path=path, reader="mat")
    vectors = {}
    for key, value in variables.items():
        arr = np.asarray(value)
        if arr.dtype.kind in "fiu" and arr.size > 1 and min(arr.shape) == 1:
            vectors[key] = arr.astype(float).ravel()
    names = {k: (_lookup_option(mapping, k) or standard_name(k)) for k in vectors}
    if "time" not in names.values():
        raise InputFileError(f"{path}: no time vector (variables: {sorted(variables)}); "
                             "map one with --map NAME=time")
    t_key = next(k for k, n in names.items() if n == "time")
    t, _ = to_si(vectors[t_key], _lookup_option(units, t_key, "time") or "s", "time", path)
    check_time(t, path, first_line=1, column=t_key)
    for key, name in names.items():
        if len(vectors[key]) != len(t) or name == "time":
            continue
        unit = _lookup_option(units, key, name)
        values, unit_si = to_si(vectors[key], unit, name, path)
        out.channels[name] = RawChannel(t, values, unit_si, key)
    out.channels["time"] = RawChannel(t, t, "s", t_key)
    return out
