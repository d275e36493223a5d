"""Compiling each numba kernel once per machine, not once per process that needs it.

numba compiles a kernel on its first call and caches the machine code beside its module
(``cache=True``); later processes load it in milliseconds. But processes that start together
on a fresh checkout (the pipeline's workers) would each compile the same kernel at once, the
EKF's for about ten seconds each. :func:`compiled` takes a file lock named after the kernel
module first, so one process compiles and writes the cache while the others wait and then load
it; within a process the warm-up runs once.
"""

from __future__ import annotations

import fcntl
import functools
import tempfile
from collections.abc import Callable
from pathlib import Path


def _lock_path(module_file: str) -> Path:
    """A lock file beside numba's cache for that module, or in the temporary folder when
    that is not writable."""
    folder = Path(module_file).parent / "__pycache__"
    try:
        folder.mkdir(exist_ok=True)
        path = folder / f"{Path(module_file).stem}.numba.lock"
        path.touch(exist_ok=True)
        return path
    except OSError:
        return Path(tempfile.gettempdir()) / f"hp115id-{Path(module_file).stem}.numba.lock"


@functools.cache
def compiled(module_file: str, warm_up: Callable[[], None]) -> None:
    """Run ``warm_up`` (calls that make numba compile or load a module's kernels for the
    argument types used) under that module's file lock, once per process."""
    with open(_lock_path(module_file), "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            warm_up()
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
