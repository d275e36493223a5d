"""Atomic file output: write to a temporary file beside the target, then rename.

A failed or interrupted run never leaves a half-written output nor replaces a good one.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import tempfile
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from hp115id.errors import OutputFileError


@contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; rename it onto ``path`` only on success.

    Parameters
    ----------
    path : str or Path
        Final destination. Parent folders are created.
    mode : {"w", "wb"}
        Text (UTF-8, ``\\n`` newlines) or binary.
    """
    target = Path(path)
    fd, tmp_name = _temporary_beside(target)
    try:
        if "b" in mode:
            handle: IO[Any] = os.fdopen(fd, mode)
        else:
            handle = os.fdopen(fd, mode, encoding="utf-8", newline="\n")
        with handle:
            yield handle
        _replace(tmp_name, target)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise


def _temporary_beside(target: Path) -> tuple[int, str]:
    """A temporary file in the target's folder (made if missing); an OS error names the path."""
    if target.is_dir():
        raise OutputFileError(f"{target}: is a folder; give a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent)
    except OSError as exc:
        raise OutputFileError(f"{target}: cannot write there ({exc.strerror or exc})") \
            from None
    _make_readable(tmp_name)
    return fd, tmp_name


def _replace(tmp_name: str, target: Path) -> None:
    try:
        os.replace(tmp_name, target)
    except OSError as exc:
        raise OutputFileError(f"{target}: cannot write there ({exc.strerror or exc})") \
            from None


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_write(path) as handle:
        handle.write(text)


def indented_json(obj: Any, default: Callable[[Any], Any] | None = None,
                  sort_keys: bool = False) -> str:
    """``json.dumps(obj, indent=2)``, but with every list of numbers (and ``None``, for a
    missing value) on one line.

    With ``indent`` set, :func:`json.dumps` uses its pure-Python encoder (the C encoder does
    not indent) and puts every number on a line of its own: the result files of one ``make
    all`` were 36 MB and took 1.45 s to write (22 MB and 0.76 s this way). Here each such
    list is written by the C encoder and put in place of a unique marker in the indented
    text; the parsed value is the same (floats as ``repr`` writes them, NaN and infinities
    as json writes them).

    Parameters
    ----------
    obj : object
        Anything :func:`json.dumps` takes; numpy arrays are written as their ``tolist()``.
    default, sort_keys
        As for :func:`json.dumps`.
    """
    marker = uuid.uuid4().hex
    lines: list[str] = []
    numpy = sys.modules.get("numpy")  # no array without numpy: not imported for one

    def mark(value: Any) -> Any:
        if numpy is not None and isinstance(value, numpy.ndarray):
            value = value.tolist()
        if isinstance(value, list | tuple):
            if all(issubclass(kind, _NUMBERS) for kind in set(map(type, value))):
                lines.append(json.dumps(value))
                return f"{marker}{len(lines) - 1}"
            return [mark(v) for v in value]
        if isinstance(value, dict):
            return {k: mark(v) for k, v in value.items()}
        return value

    text = json.dumps(mark(obj), indent=2, default=default, sort_keys=sort_keys)
    return re.sub(f'"{marker}(\\d+)"', lambda m: lines[int(m.group(1))], text)


#: what :func:`indented_json` writes on one line (bool is an int; numpy's float64 a float)
_NUMBERS = (int, float, type(None))


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON (byte-reproducible) atomically."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_many_atomic(writers: dict[Path, Callable[[IO[Any]], None]]) -> None:
    """Write several files so that either all are replaced or none is.

    Each writer is called with an open temporary text file; all renames happen only after every
    writer has succeeded.
    """
    temps: list[tuple[str, Path]] = []
    try:
        for target, writer in writers.items():
            fd, tmp_name = _temporary_beside(target)
            temps.append((tmp_name, target))
            try:
                with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
                    writer(handle)
            except OSError as exc:
                raise OutputFileError(f"{target}: cannot write there "
                                      f"({exc.strerror or exc})") from None
        for tmp_name, target in temps:
            _replace(tmp_name, target)
    finally:
        for tmp_name, _ in temps:
            Path(tmp_name).unlink(missing_ok=True)


def _make_readable(path: str) -> None:
    """Give a temporary file the permissions a normal new file gets (mkstemp makes it 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def sha256_of(path: str | Path) -> str:
    """Return the hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
