"""Array copies for the numba kernels, written as loops.

Assigning an array to a slice in a numba kernel (``a[:] = b``, ``out[k] = row``) makes numba
compile, in every process that compiles such a kernel, its formatted shape-mismatch error
(string joins, ``str`` and ``repr`` of the shapes): three to five seconds of each fresh
compile, most of what a group of small kernels costs beyond its own code. The kernels copy
with these loops instead (the same values; a shape mismatch would read out of bounds, so the
callers pass arrays of equal shape, as the slice assignments they replace required).
"""

from __future__ import annotations

from typing import Any

from numba import njit


@njit(cache=True)
def copy_1d(dst: Any, src: Any) -> None:  # pragma: no cover - compiled
    """``dst[:] = src`` for 1-D arrays of one length."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def copy_2d(dst: Any, src: Any) -> None:  # pragma: no cover - compiled
    """``dst[:, :] = src`` for 2-D arrays of one shape."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True)
def matmul(a: Any, b: Any, out: Any) -> None:  # pragma: no cover - compiled
    """``out = a @ b`` (2-D; ``out`` another array than ``a`` and ``b``; ``b`` may be a
    transposed view, ``matmul(a, b.T, out)``). Loops, not ``@``: numba compiles its BLAS
    binding for ``@`` (most of a second) in every kernel using it."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc

