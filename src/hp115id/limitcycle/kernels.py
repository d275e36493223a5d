"""Compiled kernels for exact Dutch-roll orbits: the reduced lateral field, its variational
equations, a fixed-step 8th-order Runge-Kutta flow and Newton shooting, all in numba.

The reference implementation is :func:`hp115id.limitcycle.exact.shoot` on
:func:`hp115id.limitcycle.lateral.reduced_field` (scipy's adaptive DOP853 through a Python
right-hand side); the tests compare the two. What makes this one fast is not a different
method but the absence of per-call overhead:

- the state ``z = (beta, p, r, chi)`` and its 4x4 state-transition matrix are integrated together
  (20 states) by the 8th-order solution of Dormand and Prince's DOP853 tableau (scipy's
  coefficients) with ``steps`` equal steps over the period (:data:`STEPS`). Equal steps make
  the flow a smooth function of the period (Newton sees no step-size jumps) and the steps are
  the orbit's equally spaced samples;
- Newton on ``z(T) - z0 = 0`` with ``beta(0) = 0`` pinned runs inside the kernel, with the
  reference's step damping, so one orbit is one call.

Parameters of one flight condition are packed as ``coef`` (3, K): the odd-polynomial beta
coefficients of beta', p', r' (rows Yb, Lb, Nb) and ``rates`` (9,): ``Yp, Yr, Lp, Lr, Np, Nr,
1/V, g1, g2`` (see :func:`pack`). Batches stack them on a leading axis.

Numba compiles on first use and caches the machine code beside this file (``cache=True``), so
later processes load it in milliseconds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.integrate._ivp import dop853_coefficients as _dop853

from hp115id.kernel_cache import compiled
from hp115id.kernel_ops import copy_1d
from hp115id.limitcycle.exact import PeriodicOrbit, ShootingError

if TYPE_CHECKING:
    from hp115id.dynamics import LateralDynamics

FloatArray = NDArray[np.float64]

#: Equal steps per period. With 32 the 8th-order flow agrees with scipy's adaptive DOP853 at
#: rtol 1e-10 to that reference's own error (1e-11 of the state; the tests compare them), and
#: with itself at 256 steps to 5e-12 on the largest orbits of the model's alpha range.
STEPS = 32

_STAGES = _dop853.N_STAGES
#: DOP853's stage coefficients and 8th-order weights (passed to the kernels as arrays: as
#: compile-time constants LLVM unrolls the stage loops and compiles for seconds)
TABLEAU_A = np.ascontiguousarray(_dop853.A[:_STAGES, :_STAGES], dtype=np.float64)
TABLEAU_B = np.ascontiguousarray(_dop853.B, dtype=np.float64)

#: status codes of :func:`shoot_kernel`
CONVERGED, NOT_CONVERGED, SINGULAR, BAD_PERIOD = 0, 1, 2, 3


def pack(dyn: LateralDynamics) -> tuple[FloatArray, FloatArray]:
    """``(coef, rates)`` of one flight condition for the kernels."""
    coef, rates = pack_many(dyn)
    return coef[0], rates[0]


def pack_many(dyn: LateralDynamics) -> tuple[FloatArray, FloatArray]:
    """``(coef (N, 3, K), rates (N, 9))`` of a batch of N conditions (every derivative an
    array over them, ``Yb, Lb, Nb`` of shape (K, N)) or of one (N = 1), for
    :func:`shoot_many`."""
    fc = dyn.condition
    terms = len(dyn.Yb)
    coef = np.stack([np.reshape(np.asarray(c, dtype=np.float64), (terms, -1)).T
                     for c in (dyn.Yb, dyn.Lb, dyn.Nb)], axis=1)
    count = coef.shape[0]
    rates = np.stack([np.broadcast_to(np.asarray(v, dtype=np.float64), (count,)) for v in (
        dyn.Yp, dyn.Yr, dyn.Lp, dyn.Lr, dyn.Np, dyn.Nr, 1.0 / fc.V, fc.g1, fc.g2)], axis=1)
    return np.ascontiguousarray(coef), np.ascontiguousarray(rates)


@njit(cache=True)
def field_kernel(y: FloatArray, coef: FloatArray, rates: FloatArray, out: FloatArray,
                 variational: bool) -> None:  # pragma: no cover - compiled
    """``out = f(y)``: the reduced field in ``out[:4]`` and, when ``variational``, ``J(z) Phi``
    (row-major) in ``out[4:20]``."""
    beta = y[0]
    x2 = beta * beta
    vy = vl = vn = 0.0
    sy = sl = sn = 0.0
    for k in range(coef.shape[1] - 1, -1, -1):
        w = 2.0 * k + 1.0
        vy = vy * x2 + coef[0, k]
        vl = vl * x2 + coef[1, k]
        vn = vn * x2 + coef[2, k]
        sy = sy * x2 + w * coef[0, k]
        sl = sl * x2 + w * coef[1, k]
        sn = sn * x2 + w * coef[2, k]
    yp, yr, lp, lr, np_, nr, inv_v, g1, g2 = (rates[0], rates[1], rates[2], rates[3],
                                              rates[4], rates[5], rates[6], rates[7], rates[8])
    p, r, chi = y[1], y[2], y[3]
    out[0] = vy * beta + yp * p + yr * r + chi * inv_v
    out[1] = vl * beta + lp * p + lr * r
    out[2] = vn * beta + np_ * p + nr * r
    out[3] = g1 * p - g2 * r
    if variational:
        for j in range(4):
            f0, f1, f2, f3 = y[4 + j], y[8 + j], y[12 + j], y[16 + j]
            out[4 + j] = sy * f0 + yp * f1 + yr * f2 + inv_v * f3
            out[8 + j] = sl * f0 + lp * f1 + lr * f2
            out[12 + j] = sn * f0 + np_ * f1 + nr * f2
            out[16 + j] = g1 * f1 - g2 * f2


@njit(cache=True)
def flow_kernel(y: FloatArray, period_s: float, coef: FloatArray, rates: FloatArray,
                steps: int, tableau_a: FloatArray, tableau_b: FloatArray,
                samples: FloatArray) -> None:  # pragma: no cover - compiled
    """Integrate ``y`` in place over ``period_s`` in ``steps`` equal DOP853 (8th-order) steps.

    ``y`` holds ``z`` (4 states) or ``z`` and the row-major state-transition matrix (20
    states, started at the identity by the caller). When ``samples`` has shape (4, steps) it
    receives the state at ``t_j = j T / steps``; shape (4, 0) records nothing. (Writing into
    the caller's arrays instead of returning new ones keeps the compile time under a second.)
    """
    n = y.shape[0]
    variational = n == 20
    record = samples.shape[1] == steps
    h = period_s / steps
    stages = tableau_b.shape[0]
    k = np.zeros((stages, n))
    stage = np.empty(n)
    for s in range(steps):
        if record:
            for i in range(4):
                samples[i, s] = y[i]
        for i in range(stages):
            for m in range(n):
                acc = 0.0
                for j in range(i):
                    acc += tableau_a[i, j] * k[j, m]
                stage[m] = y[m] + h * acc
            field_kernel(stage, coef, rates, k[i], variational)
        for m in range(n):
            acc = 0.0
            for i in range(stages):
                acc += tableau_b[i] * k[i, m]
            y[m] += h * acc


@njit(cache=True)
def _max_abs(x: FloatArray, count: int) -> float:  # pragma: no cover - compiled
    """max |x[i]| over the first ``count`` entries (NaN propagates)."""
    out = 0.0
    for i in range(count):
        a = abs(x[i])
        if not a <= out:
            out = a
    return out


@njit(cache=True)
def _start_variational(z: FloatArray, y: FloatArray) -> None:  # pragma: no cover - compiled
    y[:] = 0.0
    for i in range(4):
        y[i] = z[i]
    for i in range(4):
        y[4 + 5 * i] = 1.0


@njit(cache=True)
def solve4(a: FloatArray, b: FloatArray) -> bool:  # pragma: no cover - compiled
    """Solve ``a x = b`` in place (x in b; a is overwritten) by Gaussian elimination with
    partial pivoting; False when a is singular or not finite. (A hand-written 4x4 solve
    compiles in a fraction of the time LAPACK's binding takes.)"""
    n = b.shape[0]
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(a[row, col]) > abs(a[pivot, col]):
                pivot = row
        if not (abs(a[pivot, col]) > 1e-300):  # also catches NaN
            return False
        if pivot != col:
            for j in range(n):
                a[col, j], a[pivot, j] = a[pivot, j], a[col, j]
            b[col], b[pivot] = b[pivot], b[col]
        for row in range(col + 1, n):
            factor = a[row, col] / a[col, col]
            for j in range(col, n):
                a[row, j] -= factor * a[col, j]
            b[row] -= factor * b[col]
    for row in range(n - 1, -1, -1):
        acc = b[row]
        for j in range(row + 1, n):
            acc -= a[row, j] * b[j]
        b[row] = acc / a[row, row]
    return _max_abs(b, n) < np.inf


@njit(cache=True)
def shoot_kernel(z: FloatArray, period_guess_s: float, coef: FloatArray, rates: FloatArray,
                 steps: int, tol: float, max_iter: int, tableau_a: FloatArray,
                 tableau_b: FloatArray, monodromy: FloatArray, samples: FloatArray
                 ) -> tuple[int, float, int, float]:  # pragma: no cover - compiled
    """Newton on ``z(T) - z0 = 0`` with ``beta(0) = 0`` pinned (the reference's damping).

    ``z`` (4,) is the start and receives the orbit's state at the section; ``monodromy``
    (16,) receives the row-major monodromy matrix and ``samples`` (4, steps) the orbit.
    Returns ``(status, T, iterations, last residual)``; status is one of CONVERGED,
    NOT_CONVERGED, SINGULAR, BAD_PERIOD.
    """
    period = period_guess_s
    if not (period > 0.0 and period < np.inf):
        return BAD_PERIOD, period, 0, np.inf
    scale = max(1e-12, _max_abs(z, 4))
    y = np.empty(20)
    fz = np.empty(4)
    jac = np.empty((4, 4))
    step = np.empty(4)
    residual_size = np.inf
    converged = False
    # One call site of the flow (the last pass integrates at the converged start): numba
    # links callees into the caller, and each call site costs LLVM its own optimisation.
    for iteration in range(1, max_iter + 2):
        _start_variational(z, y)
        flow_kernel(y, period, coef, rates, steps, tableau_a, tableau_b, samples)
        if converged:
            copy_1d(monodromy, y[4:])
            return CONVERGED, period, iteration - 1, residual_size
        if iteration > max_iter:
            break
        residual_size = max(abs(y[0] - z[0]), abs(y[1] - z[1]), abs(y[2] - z[2]),
                            abs(y[3] - z[3]))
        field_kernel(y, coef, rates, fz, False)
        for i in range(4):
            for j in range(3):
                jac[i, j] = y[4 + 4 * i + j + 1] - (1.0 if i == j + 1 else 0.0)
            jac[i, 3] = fz[i]
            step[i] = z[i] - y[i]
        if not solve4(jac, step):
            return SINGULAR, period, iteration, residual_size
        limit = 0.5 * max(scale, 1e-6)
        step_size = _max_abs(step, 3)
        factor = min(1.0, min(limit / max(1e-300, step_size),
                              0.5 * period / max(1e-300, abs(step[3]))))
        for i in range(3):
            z[i + 1] += factor * step[i]
        period += factor * step[3]
        scale = max(1e-12, _max_abs(z, 4))
        converged = (factor == 1.0 and step_size < tol * scale
                     and abs(step[3]) < tol * period)
    return NOT_CONVERGED, period, max_iter, residual_size


@njit(cache=True)
def shoot_many_kernel(z: FloatArray, period_s: FloatArray, coef: FloatArray,
                      rates: FloatArray, steps: int, tol: float, max_iter: int,
                      tableau_a: FloatArray, tableau_b: FloatArray, monodromy: FloatArray,
                      samples: FloatArray, status: NDArray[np.int64],
                      iterations: NDArray[np.int64]) -> None:  # pragma: no cover - compiled
    """:func:`shoot_kernel` over a batch: every array has a leading axis of N cases; ``z``
    and ``period_s`` are the starts and receive the orbits, ``status`` and ``iterations``
    each case's outcome and Newton iterations."""
    for c in range(z.shape[0]):
        code, period, used, _ = shoot_kernel(z[c], period_s[c], coef[c], rates[c], steps, tol,
                                             max_iter, tableau_a, tableau_b, monodromy[c],
                                             samples[c])
        status[c] = code
        iterations[c] = used
        period_s[c] = period


def _warm_up() -> None:
    """Compile (or load) the kernels for the argument types the wrappers below pass."""
    coef, rates = np.zeros((3, 1)), np.ones(9)
    flow_kernel(np.zeros(4), 1.0, coef, rates, 1, TABLEAU_A, TABLEAU_B, np.empty((4, 0)))
    shoot_kernel(np.zeros(4), -1.0, coef, rates, 1, 1e-10, 1, TABLEAU_A, TABLEAU_B,
                 np.empty(16), np.empty((4, 1)))
    shoot_many_kernel(np.zeros((0, 4)), np.zeros(0), np.zeros((0, 3, 1)), np.zeros((0, 9)), 1,
                      1e-10, 1, TABLEAU_A, TABLEAU_B, np.empty((0, 16)), np.empty((0, 4, 1)),
                      np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64))


def shoot_lateral(coef: FloatArray, rates: FloatArray, z0_guess: FloatArray,
                  period_guess_s: float, samples: int = 256, steps: int = STEPS,
                  tol: float = 1e-10, max_iter: int = 30) -> PeriodicOrbit:
    """One exact orbit of the reduced lateral field by the compiled shooting.

    Parameters
    ----------
    coef, rates : ndarray
        The flight condition (:func:`pack`).
    z0_guess : ndarray, shape (4,)
        Start at the section ``beta = 0``.
    period_guess_s : float
        Starting period (s).
    samples : int
        Points of the returned orbit over one period (Fourier-interpolated from the
        ``steps`` integration points, which resolve every harmonic that matters).

    Raises
    ------
    ShootingError
        Newton did not converge, or its Jacobian was singular.
    """
    compiled(__file__, _warm_up)
    z = np.array(z0_guess, dtype=np.float64)
    monodromy = np.empty(16)
    points = np.empty((4, steps))
    status, period, iterations, residual = shoot_kernel(
        z, float(period_guess_s), coef, rates, steps, tol, max_iter, TABLEAU_A, TABLEAU_B,
        monodromy, points)
    if status == BAD_PERIOD:
        raise ShootingError(f"period guess must be positive, got {period_guess_s}")
    if status == SINGULAR:
        raise ShootingError("singular shooting Jacobian (no isolated orbit here)")
    if status != CONVERGED:
        raise ShootingError(f"shooting did not converge in {max_iter} Newton iterations "
                            f"(last period {period:.6g} s, residual {residual:.3g})")
    matrix = monodromy.reshape(4, 4)
    return PeriodicOrbit(z0=z, period_s=float(period), multipliers=np.linalg.eigvals(matrix),
                         samples=resample_periodic(points, samples), iterations=int(iterations))


def flow_lateral(coef: FloatArray, rates: FloatArray, z0: FloatArray, period_s: float,
                 monodromy: bool = False, samples: int = 0, steps: int = STEPS
                 ) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
    """``(z(T), M, orbit)`` from ``z0`` over ``period_s``: M the 4x4 state-transition matrix
    when ``monodromy`` (else None), orbit (4, samples) equally spaced when ``samples``."""
    compiled(__file__, _warm_up)
    y = np.zeros(20 if monodromy else 4)
    y[:4] = z0
    if monodromy:
        y[4::5] = 1.0
    points = np.empty((4, steps if samples else 0))
    flow_kernel(y, float(period_s), coef, rates, steps, TABLEAU_A, TABLEAU_B, points)
    matrix = y[4:].reshape(4, 4).copy() if monodromy else None
    return y[:4].copy(), matrix, (resample_periodic(points, samples) if samples else None)


def resample_periodic(points: FloatArray, count: int) -> FloatArray:
    """Equally spaced samples of a periodic signal at ``count`` points per period instead of
    ``points.shape[1]`` (trigonometric interpolation, exact for the harmonics resolved)."""
    have = points.shape[1]
    if count == have:
        return points.copy()
    spectrum = np.fft.rfft(points, axis=1)
    if have % 2 == 0:  # the Nyquist bin of an even count holds both +- frequencies
        spectrum[:, -1] *= 0.5
    return np.fft.irfft(spectrum, count, axis=1) * (count / have)


def shoot_many(z0_guess: FloatArray, period_guess_s: FloatArray, coef: FloatArray,
               rates: FloatArray, samples: int = 256, steps: int = STEPS, tol: float = 1e-10,
               max_iter: int = 30) -> list[PeriodicOrbit | None]:
    """Exact orbits of N flight conditions or parameter sets in one compiled call.

    Parameters
    ----------
    z0_guess : ndarray, shape (N, 4)
        Starts at the section ``beta = 0``.
    period_guess_s : ndarray, shape (N,)
        Starting periods (s).
    coef, rates : ndarray, shapes (N, 3, K) and (N, 9)
        The conditions (:func:`pack` of each, stacked).

    Returns
    -------
    list
        One :class:`PeriodicOrbit` per case, ``None`` where shooting failed.
    """
    compiled(__file__, _warm_up)
    z = np.array(z0_guess, dtype=np.float64, order="C")
    period = np.array(period_guess_s, dtype=np.float64)
    count = z.shape[0]
    monodromy = np.empty((count, 16))
    points = np.empty((count, 4, steps))
    status = np.empty(count, dtype=np.int64)
    iterations = np.empty(count, dtype=np.int64)
    shoot_many_kernel(z, period, np.ascontiguousarray(coef, dtype=np.float64),
                      np.ascontiguousarray(rates, dtype=np.float64), steps, tol, max_iter,
                      TABLEAU_A, TABLEAU_B, monodromy, points, status, iterations)
    orbits: list[PeriodicOrbit | None] = []
    for c in range(count):
        if status[c] != CONVERGED:
            orbits.append(None)
            continue
        orbits.append(PeriodicOrbit(
            z0=z[c].copy(), period_s=float(period[c]),
            multipliers=np.linalg.eigvals(monodromy[c].reshape(4, 4)),
            samples=resample_periodic(points[c], samples), iterations=int(iterations[c])))
    return orbits
