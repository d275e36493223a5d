"""Checks every reader applies; each error names the file and the line, row or column."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from hp115id.errors import InputFileError

HEAD_BYTES = 65536


def _read_bytes(path: str, limit: int = -1) -> bytes:
    """The file's bytes (the first ``limit`` if given); clear errors for a missing file, a
    folder, an unreadable, empty or binary file."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(limit)
    except FileNotFoundError:
        raise InputFileError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputFileError(f"{path}: is a folder, not a file") from None
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read ({exc.strerror})") from None
    if not raw.strip():
        raise InputFileError(f"{path}: file is empty")
    if b"\x00" in raw[:HEAD_BYTES]:
        raise InputFileError(f"{path}: binary data, not a text file")
    return raw


def _decode(raw: bytes, path: str, truncated: bool) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if truncated and exc.start >= len(raw) - 4:  # a character cut at the read limit
            return raw[: exc.start].decode("utf-8-sig")
        line = raw[: exc.start].count(b"\n") + 1
        raise InputFileError(f"{path}, line {line}: not UTF-8 text (binary garbage?)") from None


def read_text(path: str) -> str:
    """The file as text; clear errors for missing, empty, binary or undecodable files."""
    return _decode(_read_bytes(path), path, truncated=False)


def sniff_text(path: str) -> None:
    """The same checks on the first 64 KiB only (the fast path for large CSV files)."""
    _decode(_read_bytes(path, HEAD_BYTES), path, truncated=True)


def is_number(text: str) -> bool:
    """Whether ``float(text)`` succeeds."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def numeric_columns(frame: pd.DataFrame, path: str, first_line: int) -> pd.DataFrame:
    """Convert every column to float; report the first non-numeric cell and NaN/inf rows.

    ``first_line`` is the file line number of the frame's first row.
    """
    out = {}
    for column in frame.columns:
        raw = frame[column]
        values = pd.to_numeric(raw, errors="coerce")
        text = raw.astype(str).str.strip()
        nan_words = text.str.lower().isin(["nan", "+nan", "-nan"])
        bad = values.isna() & raw.notna() & (text != "") & ~nan_words
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise InputFileError(f"{path}, line {first_line + i}, column {column!r}: "
                                 f"non-numeric value {str(raw.iloc[i])!r}")
        out[column] = values.to_numpy(dtype=float)
    result = pd.DataFrame(out)
    numeric_columns_finite(result, path, first_line)
    return result


def numeric_columns_finite(result: pd.DataFrame, path: str, first_line: int) -> None:
    """An error listing the lines with NaN, empty or infinite values."""
    finite = np.isfinite(result.to_numpy())
    if not finite.all():
        rows = np.nonzero(~finite.all(axis=1))[0]
        cols = [c for c, ok in zip(result.columns, finite.all(axis=0), strict=True) if not ok]
        lines = ", ".join(str(first_line + r) for r in rows[:5])
        more = f" and {len(rows) - 5} more" if len(rows) > 5 else ""
        raise InputFileError(f"{path}: NaN, empty or infinite values in column(s) {cols} at "
                             f"line(s) {lines}{more}")


def check_time(t: np.ndarray, path: str, first_line: int, column: str = "time") -> None:
    """Time strictly increasing (no duplicates)."""
    dt = np.diff(t)
    if len(dt) and np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        what = "duplicated" if dt[i - 1] == 0 else "decreasing"
        raise InputFileError(f"{path}, line {first_line + i}, column {column!r}: time "
                             f"{what} ({t[i - 1]:g} then {t[i]:g}); it must increase strictly")


def check_gaps(t: np.ndarray, path: str, first_line: int, max_gap_s: float | None) -> float:
    """Largest gap between samples (s); an error when it exceeds ``max_gap_s``."""
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)
    largest = float(dt.max())
    if max_gap_s is not None and largest > max_gap_s:
        i = int(np.argmax(dt)) + 1
        raise InputFileError(f"{path}, line {first_line + i}: gap of {largest:g} s between "
                             f"t = {t[i - 1]:g} and {t[i]:g} s exceeds the allowed "
                             f"{max_gap_s:g} s")
    return largest


def check_length(n: int, path: str, min_samples: int) -> None:
    """At least ``min_samples`` samples."""
    if n < min_samples:
        raise InputFileError(f"{path}: record too short: {n} samples, need at least "
                             f"{min_samples}")


def check_required(channels: Sequence[str], required: Sequence[str], path: str) -> None:
    """Every required channel present."""
    missing = [c for c in required if c not in channels]
    if missing:
        raise InputFileError(f"{path}: required channel(s) {missing} missing (have "
                             f"{list(channels)}; map columns with --map COL=CHANNEL)")
