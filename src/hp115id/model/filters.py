"""Kalman-filter passes on a model, in numpy: the reference of the compiled
:func:`~hp115id.model.kernels.ekf_kernel`, :func:`~hp115id.model.kernels.
propagate_points_kernel` and :func:`~hp115id.model.kernels.measure_points_kernel`, and how
models given as Python functions run. Each operation is in the kernel's order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hp115id.model.integrate import Point, interval

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: theta -> (x, u, t, which, jacobians) -> Point
PointAt = Callable[[FloatArray], Callable[[FloatArray, FloatArray, float, str, bool], Point]]


@dataclass(frozen=True)
class FilterPass:
    """What an EKF pass wrote: states ``xs`` and ``variances`` (N, na), ``innovations``
    (N, ny), the last covariance and the status (code, sample, index)."""

    xs: FloatArray
    variances: FloatArray
    innovations: FloatArray
    P_last: FloatArray
    status: IntArray


def spd(P: FloatArray, floor: float = 1e-30) -> FloatArray:
    """``P`` when its Cholesky factorisation succeeds, else with its eigenvalues raised to
    ``floor`` (the covariance of a filter whose parameters become known and correlated
    loses definiteness to rounding)."""
    try:
        np.linalg.cholesky(P)
        return P
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(P)
        return np.asarray((vectors * np.maximum(values, floor)) @ vectors.T)


def _theta(theta: FloatArray, free: IntArray, values: FloatArray) -> FloatArray:
    out = np.array(theta, dtype=float)
    out[free] = values
    return out


def ekf_pass(point_at: PointAt, n: int, theta: FloatArray, free: IntArray, t: FloatArray,
             u: FloatArray, z: FloatArray, substeps: int, zoh: bool, xa0: FloatArray,
             P0: FloatArray, Qd: FloatArray, R: FloatArray) -> FilterPass:
    """The augmented-state EKF (see :func:`~hp115id.model.kernels.ekf_kernel`)."""
    count, ny = len(t), z.shape[1]
    nfree = len(free)
    na = n + nfree
    pcol = np.full(len(theta), -1, dtype=np.int64)
    pcol[free] = n + np.arange(nfree)
    xa, P = np.array(xa0, dtype=float), np.array(P0, dtype=float)
    xs, variances = np.empty((count, na)), np.empty((count, na))
    innovations = np.empty((count, ny))
    status = np.zeros(3, dtype=np.int64)
    Ix = np.eye(n, na)
    for k in range(count):
        point = point_at(_theta(theta, free, xa[n:]))
        x = xa[:n].copy()
        if k > 0:
            x, S, bad = interval(point, x, Ix.copy(), pcol, True, u[k - 1], u[k],
                                 float(t[k - 1]), float(t[k]), substeps, zoh)
            if bad >= 0:
                status[:] = (1, k, bad)
                break
            Phi = np.eye(na)
            Phi[:n] = S
            P = Phi @ P @ Phi.T + np.diag(Qd) * (t[k] - t[k - 1])
            xa[:n] = x
        p = point(x, u[k], float(t[k]), "h", True)
        if not np.all(np.isfinite(p.h)):
            status[:] = (2, k, np.flatnonzero(~np.isfinite(p.h))[0])
            break
        assert p.hx is not None and p.hp is not None
        H = np.hstack([p.hx, p.hp[:, free]])
        Sm = H @ P @ H.T + R
        try:
            np.linalg.cholesky(Sm)
        except np.linalg.LinAlgError:
            status[:] = (3, k, 0)
            break
        K = np.linalg.solve(Sm, H @ P).T
        innovations[k] = z[k] - p.h
        xa = xa + K @ innovations[k]
        IKH = np.eye(na) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        P = 0.5 * (P + P.T)
        if (k + 1) % 10 == 0 or np.min(np.diag(P)) <= 0:
            P = spd(P)
        xs[k], variances[k] = xa, np.diag(P)
    return FilterPass(xs, variances, innovations, P, status)


def propagate_points(point_at: PointAt, n: int, theta: FloatArray, free: IntArray,
                     sigmas: FloatArray, u0: FloatArray, u1: FloatArray, t0: float,
                     t1: float, substeps: int, zoh: bool) -> tuple[FloatArray, IntArray]:
    """Each augmented point carried over one interval (see
    :func:`~hp115id.model.kernels.propagate_points_kernel`)."""
    out = np.array(sigmas, dtype=float)
    status = np.zeros(3, dtype=np.int64)
    pcol = np.full(len(theta), -1, dtype=np.int64)
    for p, sigma in enumerate(sigmas):
        point = point_at(_theta(theta, free, sigma[n:]))
        x, _, bad = interval(point, sigma[:n].copy(), np.zeros((n, 0)), pcol, False, u0, u1,
                             t0, t1, substeps, zoh)
        if bad >= 0:
            status[:] = (1, p, bad)
            break
        out[p, :n] = x
    return out, status


def measure_points(point_at: PointAt, n: int, ny: int, theta: FloatArray, free: IntArray,
                   sigmas: FloatArray, u: FloatArray, t: float
                   ) -> tuple[FloatArray, IntArray]:
    """The outputs of each augmented point."""
    out = np.empty((len(sigmas), ny))
    status = np.zeros(3, dtype=np.int64)
    for p, sigma in enumerate(sigmas):
        h = point_at(_theta(theta, free, sigma[n:]))(sigma[:n], u, t, "h", False).h
        out[p] = h
        if not np.all(np.isfinite(h)):
            status[:] = (2, p, np.flatnonzero(~np.isfinite(h))[0])
            break
    return out, status


class ReferenceFilters:
    """The filter passes on a backend's ``point`` (mixed into the backends)."""

    states: tuple[str, ...]
    outputs: tuple[str, ...]

    def point(self, x: FloatArray, u: FloatArray, t: float, theta: FloatArray,
              konst: FloatArray, jacobians: bool = False, which: str = "fh",
              kernel: str = "compiled") -> Point:
        raise NotImplementedError

    def _point_at(self, konst: FloatArray) -> PointAt:
        def at(theta: FloatArray) -> Callable[[FloatArray, FloatArray, float, str, bool],
                                              Point]:
            def point(x: FloatArray, u: FloatArray, t: float, which: str, jac: bool
                      ) -> Point:
                return self.point(x, u, t, theta, konst, jac, which, "reference")
            return point
        return at

    def ekf(self, theta: FloatArray, konst: FloatArray, free: IntArray, t: FloatArray,
            u: FloatArray, z: FloatArray, substeps: int, zoh: bool, xa0: FloatArray,
            P0: FloatArray, Qd: FloatArray, R: FloatArray, kernel: str = "compiled"
            ) -> FilterPass:
        """The augmented-state EKF over a record (see :func:`ekf_pass`)."""
        return ekf_pass(self._point_at(konst), len(self.states), theta, free, t, u, z,
                        substeps, zoh, xa0, P0, Qd, R)

    def propagate_points(self, theta: FloatArray, konst: FloatArray, free: IntArray,
                         sigmas: FloatArray, u0: FloatArray, u1: FloatArray, t0: float,
                         t1: float, substeps: int, zoh: bool, kernel: str = "compiled"
                         ) -> tuple[FloatArray, IntArray]:
        """Augmented points over one interval (see :func:`propagate_points`)."""
        return propagate_points(self._point_at(konst), len(self.states), theta, free, sigmas,
                                u0, u1, t0, t1, substeps, zoh)

    def measure_points(self, theta: FloatArray, konst: FloatArray, free: IntArray,
                       sigmas: FloatArray, u: FloatArray, t: float, kernel: str = "compiled"
                       ) -> tuple[FloatArray, IntArray]:
        """The augmented points' outputs (see :func:`measure_points`)."""
        return measure_points(self._point_at(konst), len(self.states), len(self.outputs),
                              theta, free, sigmas, u, t)
