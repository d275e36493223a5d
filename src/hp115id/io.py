"""Atomic file output: write to a temporary file beside the target, then rename.

A failed or interrupted run never leaves a half-written output nor replaces a good one.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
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
