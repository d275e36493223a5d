"""The reference integrator: the same RK4 with sensitivities as
:func:`hp115id.model.kernels.simulate_kernel`, in numpy on a model's point evaluations.

It runs models given as Python functions (:mod:`hp115id.model.functions`), and, on models
written as equations, it is the reference the compiled kernel is tested against. The order
of every operation is the kernel's (see that module's docstring).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Point:
    """A model's functions at one point: ``f`` (n,), ``h`` (ny,) and, when asked for, their
    Jacobians ``fx`` (n, n), ``fu`` (n, m), ``fp`` (n, n_parameters), ``hx``, ``hu``,
    ``hp``."""

    f: FloatArray
    h: FloatArray
    fx: FloatArray | None = None
    fu: FloatArray | None = None
    fp: FloatArray | None = None
    hx: FloatArray | None = None
    hu: FloatArray | None = None
    hp: FloatArray | None = None


#: (x, u, t, which, jacobians) -> Point: ``which`` is "f" or "h" (only that half is filled)
PointFunction = Callable[[FloatArray, FloatArray, float, str, bool], Point]


@dataclass(frozen=True)
class Simulation:
    """Outputs ``Y`` (N, ny), states ``X`` (N, n), sensitivities ``dY`` (N, ny, q) and the
    kernel's ``status`` (code, sample, index: code 1 a state equation, 2 an output not
    finite)."""

    Y: FloatArray
    dY: FloatArray
    X: FloatArray
    status: IntArray


def _selected(J: FloatArray, S: FloatArray, Jp: FloatArray, pcol: IntArray, q: int
              ) -> FloatArray:
    """``J S + Jp[:, pcol]`` with the parameters scattered to their columns."""
    out = J @ S
    for j, c in enumerate(pcol):
        if c >= 0:
            out[:, c] += Jp[:, j]
    return out


def interval(point: PointFunction, x: FloatArray, S: FloatArray, pcol: IntArray,
             sens: bool, u0: FloatArray, u1: FloatArray, t0: float, t1: float,
             substeps: int, zoh: bool) -> tuple[FloatArray, FloatArray, int]:
    """RK4 from ``t0`` to ``t1`` (as :func:`~hp115id.model.kernels._interval`): the new
    state and sensitivities, and the first state equation that was not finite (or -1)."""
    n, q = len(x), S.shape[1]

    def stage(xs: FloatArray, us: FloatArray, ts: float, Ss: FloatArray
              ) -> tuple[FloatArray, FloatArray, int]:
        p = point(xs, us, ts, "f", sens)
        bad = np.flatnonzero(~np.isfinite(p.f))
        K = _selected(p.fx, Ss, p.fp, pcol, q) if sens and p.fx is not None and \
            p.fp is not None else np.zeros((n, q))
        return p.f, K, int(bad[0]) if len(bad) else -1

    h = (t1 - t0) / substeps
    for s in range(substeps):
        fa, fb = s / substeps, (s + 1) / substeps
        ua = u0 if zoh else u0 + (u1 - u0) * fa
        ub = u0 if zoh else u0 + (u1 - u0) * fb
        um = 0.5 * (ua + ub)
        ta = t0 + s * h
        k1, K1, b1 = stage(x, ua, ta, S)
        k2, K2, b2 = stage(x + 0.5 * h * k1, um, ta + 0.5 * h, S + 0.5 * h * K1)
        k3, K3, b3 = stage(x + 0.5 * h * k2, um, ta + 0.5 * h, S + 0.5 * h * K2)
        k4, K4, b4 = stage(x + h * k3, ub, ta + h, S + h * K3)
        bad = next((b for b in (b1, b2, b3, b4) if b >= 0), -1)
        if bad >= 0:
            return x, S, bad
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        S = S + h / 6.0 * (K1 + 2.0 * K2 + 2.0 * K3 + K4)
    return x, S, -1


def integrate(point: PointFunction, n: int, t: FloatArray, u: FloatArray, x0: FloatArray,
              substeps: int, zoh: bool, gain: FloatArray, z: FloatArray, pcol: IntArray,
              xcol: IntArray, q: int, ny: int) -> Simulation:
    """Integrate one record (the arguments of :func:`~hp115id.model.kernels.
    simulate_kernel`, with the model as ``point``)."""
    count = len(t)
    Y, dY, X = np.empty((count, ny)), np.zeros((count, ny, q)), np.empty((count, n))
    status = np.zeros(3, dtype=np.int64)
    sens = q > 0
    x = np.array(x0, dtype=float)
    S = np.zeros((n, q))
    for i in range(n):
        if xcol[i] >= 0:
            S[i, xcol[i]] = 1.0
    for k in range(count):
        p = point(x, u[k], float(t[k]), "h", sens)
        bad = np.flatnonzero(~np.isfinite(p.h))
        if len(bad):
            status[:] = (2, k, bad[0])
            break
        Y[k] = p.h
        dy = _selected(p.hx, S, p.hp, pcol, q) if sens and p.hx is not None and \
            p.hp is not None else np.zeros((ny, q))
        dY[k] = dy
        X[k] = x
        if gain.shape[0]:
            x = x + gain @ (z[k] - p.h)
            S = S - gain @ dy
        if k == count - 1:
            break
        x, S, failed = interval(point, x, S, pcol, sens, u[k], u[k + 1], float(t[k]),
                                float(t[k + 1]), substeps, zoh)
        if failed >= 0:
            status[:] = (1, k, failed)
            break
    return Simulation(Y, dY, X, status)
