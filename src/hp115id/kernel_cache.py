"""Compiling each numba kernel once per machine, not once per process that needs it.

numba compiles a kernel on its first call and caches the machine code beside its module
(``cache=True``); later processes load it in milliseconds. But processes that start together
on a fresh checkout (the pipeline's workers) would each compile the same kernel at once, the
EKF's for about ten seconds each. :func:`compiled` takes a file lock named after the kernel
module first, so one process compiles and writes the cache while the others wait and then load
it; within a process the warm-up runs once. :func:`check_kernel` and :func:`kernel_array`
are what every caller of a kernel shares.
"""

from __future__ import annotations

import fcntl
import functools
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.errors import ParameterError

#: How a computation with a compiled kernel runs: the numba kernel, or the implementation it
#: replaced (kept as the reference the tests compare it with).
KERNELS = ("compiled", "reference")


def check_kernel(kernel: str, where: str = "kernel") -> str:
    """``kernel`` when it is one of :data:`KERNELS`, else a ParameterError naming it."""
    if kernel not in KERNELS:
        raise ParameterError(f"{where}: kernel must be one of {', '.join(KERNELS)}, not "
                             f"{kernel!r}")
    return kernel


def kernel_array(values: Any, dtype: Any = np.float64) -> Any:
    """A writable, C-ordered copy for a kernel: the types a kernel was compiled (and cached)
    for; a read-only view or a transposed array is another type to numba and would be
    compiled again."""
    return np.array(values, dtype=dtype, order="C")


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
