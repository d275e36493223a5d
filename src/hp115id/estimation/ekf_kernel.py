"""The augmented-state EKF's pass over a record as one numba-compiled loop.

The same equations as :class:`hp115id.estimation.ekf.AugmentedStateEKF` (filterpy's
``ExtendedKalmanFilter`` with the nonlinear predict and Joseph-form update), which stays as the
reference the tests compare with (estimates to 1e-9 relative). Per sample:

- the model matrices at the parameters in the state, ``C(theta) = C0 + theta_free @ G``;
- predict: RK4 over the sample, the inputs linear between samples (or held); the transition
  the exact derivative of that step to the augmented state, every stage's Jacobian carried
  through the stages (``K_s = J_x S_s + [0, J_theta]``, the sensitivity recursion of
  :mod:`hp115id.model.kernels`); ``P = Phi P Phi' + Q dt``, symmetrised;
- update: ``K = P H' (H P H' + R)^-1``, Joseph form ``(I - K H) P (I - K H)' + K R K'``,
  symmetrised; every 10th update (or when a variance is not positive) P is checked by a
  Cholesky factorisation and, if that fails, made positive definite (eigenvalues floored,
  LAPACK's eigh: the one LAPACK call, about a second of the first compilation).

The arithmetic is written out as loops that use the structure: the parameters are constant, so
``Phi = [[Phi_xx, Phi_xtheta], [0, I]]`` and ``Phi P Phi'`` costs ``2 n na^2`` instead of
``2 na^3``; ``H P = (P H')'`` since P is symmetric, so the Joseph form is
``A P - (A P) H' K' + K R K'`` with ``A P = P - K (H P)``; the matrices' parameter parts are
sparse lists (most parameters sit in one entry).

Signals are ``(x, w, x[power_state] ** power_exp)`` with w the inputs and the constant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hp115id.kernel_cache import compiled
from hp115id.kernel_ops import copy_1d, copy_2d, matmul

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: LLVM may reorder sums and fuse multiply-adds (so it vectorises the inner products); NaN and
#: infinity keep their meaning (the finiteness and positive-definiteness tests rely on them).
FAST = {"reassoc", "contract"}


@njit(cache=True, fastmath=FAST)
def _signals(x: FloatArray, n: int, w: FloatArray, power_state: IntArray,
             power_exp: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    m = w.shape[0]
    for i in range(n):
        out[i] = x[i]
    for i in range(m):
        out[n + i] = w[i]
    for j in range(power_state.shape[0]):
        out[n + m + j] = x[power_state[j]] ** power_exp[j]


@njit(cache=True, fastmath=FAST)
def _matrix(base: FloatArray, index: IntArray, value: FloatArray, x: FloatArray, n: int,
            out: FloatArray) -> None:  # pragma: no cover - compiled
    """``out`` (rows, cols) = ``base + sum_q x[n + q] G_q``, the gradients G as a sparse list
    (``index`` rows ``(q, row, signal)``, sorted; most parameters sit in one entry)."""
    rows, cols = out.shape[0], out.shape[1]
    for i in range(rows):
        for j in range(cols):
            out[i, j] = base[i * cols + j]
    for e in range(index.shape[0]):
        out[index[e, 1], index[e, 2]] += x[n + index[e, 0]] * value[e]


@njit(cache=True, fastmath=FAST)
def _jacobian(c: FloatArray, index: IntArray, value: FloatArray, x: FloatArray,
              signals: FloatArray, power_state: IntArray, power_exp: FloatArray, n: int,
              m: int, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``d (C s(x, w)) / d (x, theta_free)`` into ``out`` (rows of C, n + k columns), the
    parameter columns from the sparse gradients (:func:`_matrix`)."""
    rows, width = c.shape[0], out.shape[1]
    for i in range(rows):
        for j in range(n):
            out[i, j] = c[i, j]
        for j in range(n, width):
            out[i, j] = 0.0
    for j in range(power_state.shape[0]):
        s, e = power_state[j], power_exp[j]
        for i in range(rows):
            out[i, s] += c[i, n + m + j] * e * x[s] ** (e - 1.0)
    for e in range(index.shape[0]):
        out[index[e, 1], n + index[e, 0]] += signals[index[e, 2]] * value[e]


@njit(cache=True, fastmath=FAST)
def _field(c: FloatArray, x: FloatArray, n: int, bw: FloatArray, power_state: IntArray,
           power_exp: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``out = A x + b + Cp x[ps] ** pe`` with ``A = c[:, :n]``, ``Cp = c[:, n + m:]``."""
    m = c.shape[1] - n - power_state.shape[0]
    for i in range(n):
        acc = bw[i]
        for j in range(n):
            acc += c[i, j] * x[j]
        for j in range(power_state.shape[0]):
            acc += c[i, n + m + j] * x[power_state[j]] ** power_exp[j]
        out[i] = acc


@njit(cache=True, fastmath=FAST)
def _input_terms(c: FloatArray, n: int, w: FloatArray, out: FloatArray
                 ) -> None:  # pragma: no cover - compiled
    """``out = B w`` with ``B = c[:, n:n + m]``."""
    for i in range(n):
        acc = 0.0
        for j in range(w.shape[0]):
            acc += c[i, n + j] * w[j]
        out[i] = acc


@njit(cache=True, fastmath=FAST)
def _rows_times(a: FloatArray, count: int, p: FloatArray, out: FloatArray
                ) -> None:  # pragma: no cover - compiled
    """``out[i] = a[i] @ p`` for the first ``count`` rows, skipping a's zeros (inner loops run
    along rows of p)."""
    for i in range(count):
        for j in range(p.shape[1]):
            out[i, j] = 0.0
        for q in range(p.shape[0]):
            f = a[i, q]
            if f != 0.0:
                for j in range(p.shape[1]):
                    out[i, j] += f * p[q, j]


@njit(cache=True, fastmath=FAST)
def _propagate_covariance(phi: FloatArray, p: FloatArray, q: FloatArray, dt: float, n: int,
                          work: FloatArray) -> None:  # pragma: no cover - compiled
    """``P = sym(Phi P Phi' + Q dt)`` in place, for ``Phi = [[F, G], [0, I]]``: only the
    first n rows of ``Phi P`` are products, and of ``(Phi P) Phi'`` only the n x n corner
    (the other blocks are rows of ``Phi P`` or of P by symmetry)."""
    na = p.shape[0]
    _rows_times(phi, n, p, work)  # work[:n] = (Phi P)[:n]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for q_ in range(na):
                acc += work[i, q_] * phi[j, q_]
            p[i, j] = acc + q[i, j] * dt
        for j in range(n, na):
            p[i, j] = work[i, j] + q[i, j] * dt
            p[j, i] = work[i, j] + q[j, i] * dt
    for i in range(n, na):
        for j in range(n, na):
            p[i, j] += q[i, j] * dt
    _symmetrise(p)


@njit(cache=True, fastmath=FAST)
def _symmetrise(p: FloatArray) -> None:  # pragma: no cover - compiled
    for i in range(p.shape[0]):
        for j in range(i + 1, p.shape[0]):
            mean = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = mean
            p[j, i] = mean


@njit(cache=True, fastmath=FAST)
def _invert(a: FloatArray, out: FloatArray) -> bool:  # pragma: no cover - compiled
    """``out = a^-1`` by Gauss-Jordan with partial pivoting (a is overwritten)."""
    size = a.shape[0]
    for i in range(size):
        for j in range(size):
            out[i, j] = 1.0 if i == j else 0.0
    for col in range(size):
        pivot = col
        for row in range(col + 1, size):
            if abs(a[row, col]) > abs(a[pivot, col]):
                pivot = row
        if not abs(a[pivot, col]) > 0.0:
            return False
        if pivot != col:
            for j in range(size):
                a[col, j], a[pivot, j] = a[pivot, j], a[col, j]
                out[col, j], out[pivot, j] = out[pivot, j], out[col, j]
        scale = 1.0 / a[col, col]
        for j in range(size):
            a[col, j] *= scale
            out[col, j] *= scale
        for row in range(size):
            if row != col:
                factor = a[row, col]
                if factor != 0.0:
                    for j in range(size):
                        a[row, j] -= factor * a[col, j]
                        out[row, j] -= factor * out[col, j]
    return True


@njit(cache=True, fastmath=FAST)
def _positive_definite(p: FloatArray, low: FloatArray) -> bool:  # pragma: no cover
    """Whether a Cholesky factorisation of the symmetric ``p`` succeeds."""
    size = p.shape[0]
    for j in range(size):
        acc = p[j, j]
        for q in range(j):
            acc -= low[j, q] * low[j, q]
        if not acc > 0.0:
            return False
        low[j, j] = np.sqrt(acc)
        for i in range(j + 1, size):
            acc = p[i, j]
            for q in range(j):
                acc -= low[i, q] * low[j, q]
            low[i, j] = acc / low[j, j]
    return True


@njit(cache=True)
def _rotate(a: FloatArray, v: FloatArray, i: int, j: int) -> None:  # pragma: no cover
    """One Jacobi rotation zeroing ``a[i, j]`` (``a <- J' a J``, ``v <- v J``)."""
    n = a.shape[0]
    theta = (a[j, j] - a[i, i]) / (2.0 * a[i, j])
    t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    for k in range(n):
        ki, kj = a[k, i], a[k, j]
        a[k, i], a[k, j] = c * ki - s * kj, s * ki + c * kj
    for k in range(n):
        ik, jk = a[i, k], a[j, k]
        a[i, k], a[j, k] = c * ik - s * jk, s * ik + c * jk
    for k in range(n):
        ki, kj = v[k, i], v[k, j]
        v[k, i], v[k, j] = c * ki - s * kj, s * ki + c * kj


@njit(cache=True)
def _floor_eigenvalues(p: FloatArray, floor: float) -> None:  # pragma: no cover - compiled
    """``p`` (symmetric) with its eigenvalues raised to at least ``floor``, in place. The
    eigenvalues by cyclic Jacobi rotations, not ``np.linalg.eigh``: numba compiles its LAPACK
    binding (about a second) in every process that compiles the kernel, for a step that runs
    only when a covariance has lost its positive definiteness."""
    n = p.shape[0]
    a, v = p.copy(), np.zeros((n, n))
    for i in range(n):
        v[i, i] = 1.0
    for _ in range(100):
        off, total = 0.0, 0.0
        for i in range(n):
            for j in range(n):
                total += a[i, j] * a[i, j]
                if i != j:
                    off += a[i, j] * a[i, j]
        if off <= 1e-32 * total:
            break
        for i in range(n - 1):
            for j in range(i + 1, n):
                if a[i, j] != 0.0:
                    _rotate(a, v, i, j)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += v[i, k] * max(a[k, k], floor) * v[j, k]
            p[i, j] = acc


@njit(cache=True, fastmath=FAST)
def _joseph_update(p: FloatArray, pht: FloatArray, hpht: FloatArray, gain: FloatArray,
                   r: FloatArray, work: FloatArray, rows: FloatArray
                   ) -> None:  # pragma: no cover - compiled
    """``P = (I - K H) P (I - K H)' + K R K'`` in place, from ``P H'`` (``pht``) and ``H P H'``
    (``hpht``); ``work`` (na, ny) and ``rows`` (2 ny, na) are scratch. With ``A = I - K H``:
    ``A P = P - K (P H')'`` and ``(A P) H' = P H' - K H P H'``, so the update is
    ``P - K (P H')' + C K'`` with ``C = K (R + H P H') - P H'``; the result is symmetric, so
    the upper triangle is computed and mirrored."""
    na, ny = p.shape[0], pht.shape[1]
    for q in range(ny):  # rows: (P H')' and K' (contiguous along na)
        for j in range(na):
            rows[q, j] = pht[j, q]
            rows[ny + q, j] = gain[j, q]
    for i in range(na):
        for q in range(ny):
            acc = -pht[i, q]
            for s in range(ny):
                acc += gain[i, s] * (hpht[s, q] + r[s, q])
            work[i, q] = acc
    for i in range(na):
        for q in range(ny):
            c, k = work[i, q], gain[i, q]
            for j in range(i, na):
                p[i, j] += c * rows[ny + q, j] - k * rows[q, j]
        for j in range(i):
            p[i, j] = p[j, i]


@njit(cache=True, fastmath=FAST)
def ekf_pass_kernel(x: FloatArray, p: FloatArray, q: FloatArray, r: FloatArray,
                    t: FloatArray, w: FloatArray, z: FloatArray, n: int,
                    eq_base: FloatArray, eq_index: IntArray, eq_value: FloatArray,
                    out_base: FloatArray, out_index: IntArray, out_value: FloatArray,
                    power_state: IntArray, power_exp: FloatArray, zoh: bool, priors: bool,
                    first: int, xs: FloatArray, variances: FloatArray, ps: FloatArray,
                    xp: FloatArray, pp: FloatArray, phis: FloatArray, innovations: FloatArray
                    ) -> int:  # pragma: no cover - compiled
    """Filter samples ``first, first + 1, ...`` of ``t`` (N,), inputs ``w`` (N, m) and
    measurements ``z`` (N, ny), updating ``x`` (na,) and ``p`` (na, na) in place; writes the
    posterior states ``xs`` (N, na) and variances ``variances`` (N, na); when ``priors`` (for
    the smoother) the posterior covariances ``ps`` (N, na, na), the priors ``xp``, ``pp`` and
    the transitions ``phis`` (at sample 0 the initial values and the identity), otherwise the
    last covariance in ``ps[0]``; and ``innovations`` (N, ny). One update per sample: ``first``
    updates came before.

    Returns N (the samples filtered).
    """
    na = x.shape[0]
    count, ny = z.shape[0], z.shape[1]
    m = w.shape[1]
    ns = eq_base.shape[0] // n
    ceq = np.empty((n, ns))
    cout = np.empty((ny, ns))
    sig = np.empty(ns)
    jac = np.zeros((na, na))
    phi = np.eye(na)
    h = np.zeros((ny, na))
    work = np.empty((na, na))
    joseph = np.empty((na, 2 * ny))
    joseph_rows = np.empty((2 * ny, na))
    pht = np.empty((na, ny))
    pht_rows = np.empty((ny, na))
    s_cov = np.empty((ny, ny))
    hpht = np.empty((ny, ny))
    s_inv = np.empty((ny, ny))
    gain = np.empty((na, ny))
    innovation = np.empty(ny)
    state = np.empty(n)
    stage = np.empty(n)
    k1 = np.empty(n)
    b0, bm, b1 = np.empty(n), np.empty(n), np.empty(n)
    kk, ks, sens = np.empty((4, n)), np.empty((4, n, na)), np.empty((n, na))
    wm = np.empty(m)
    updates = first
    for step in range(first, count):
        for i in range(na):
            for j in range(na):
                phi[i, j] = 1.0 if i == j else 0.0
        if step > 0:
            dt = t[step] - t[step - 1]
            w0 = w[step - 1]
            w1 = w0 if zoh else w[step]
            for i in range(m):
                wm[i] = 0.5 * (w0[i] + w1[i])
            _matrix(eq_base, eq_index, eq_value, x, n, ceq)
            for i in range(n):
                state[i] = x[i]
            _input_terms(ceq, n, w0, b0)
            _input_terms(ceq, n, wm, bm)
            _input_terms(ceq, n, w1, b1)
            # RK4 with the exact sensitivity of the step to (x, theta): each stage's
            # K_s = J_x(stage) S_s + [0, J_theta(stage)], S_1 = [I, 0]
            for i in range(n):
                for j in range(na):
                    sens[i, j] = 1.0 if i == j else 0.0
            for s_ in range(4):
                if s_ == 0:
                    for i in range(n):
                        stage[i] = state[i]
                else:
                    c_ = dt if s_ == 3 else 0.5 * dt
                    for i in range(n):
                        stage[i] = state[i] + c_ * kk[s_ - 1, i]
                        for j in range(na):
                            sens[i, j] = (1.0 if i == j else 0.0) + c_ * ks[s_ - 1, i, j]
                ws = w0 if s_ == 0 else (w1 if s_ == 3 else wm)
                bs = b0 if s_ == 0 else (b1 if s_ == 3 else bm)
                _field(ceq, stage, n, bs, power_state, power_exp, k1)
                _signals(stage, n, ws, power_state, power_exp, sig)
                _jacobian(ceq, eq_index, eq_value, stage, sig, power_state, power_exp, n, m,
                          jac)
                for i in range(n):
                    kk[s_, i] = k1[i]
                    for j in range(na):
                        acc = jac[i, j] if j >= n else 0.0
                        for q_ in range(n):
                            acc += jac[i, q_] * sens[q_, j]
                        ks[s_, i, j] = acc
            for i in range(n):
                x[i] = state[i] + dt / 6.0 * (kk[0, i] + 2.0 * kk[1, i] + 2.0 * kk[2, i]
                                              + kk[3, i])
                for j in range(na):
                    phi[i, j] = (1.0 if i == j else 0.0) + dt / 6.0 * (
                        ks[0, i, j] + 2.0 * ks[1, i, j] + 2.0 * ks[2, i, j] + ks[3, i, j])
            _propagate_covariance(phi, p, q, dt, n, work)
        if priors:  # for the smoother only
            copy_1d(xp[step], x)
            copy_2d(pp[step], p)
            copy_2d(phis[step], phi)
        # update
        _matrix(out_base, out_index, out_value, x, n, cout)
        for i in range(n):
            state[i] = x[i]
        _signals(state, n, w[step], power_state, power_exp, sig)
        _jacobian(cout, out_index, out_value, state, sig, power_state, power_exp, n, m, h)
        _rows_times(h, ny, p, pht_rows)  # H P = (P H')', skipping H's zeros
        for j in range(ny):
            for i in range(na):
                pht[i, j] = pht_rows[j, i]
        matmul(h, pht, hpht)  # H P H'
        for i in range(ny):
            for j in range(ny):
                s_cov[i, j] = hpht[i, j] + r[i, j]
        if not _invert(s_cov, s_inv):
            for i in range(ny):
                for j in range(ny):
                    s_inv[i, j] = np.nan
        matmul(pht, s_inv, gain)  # K = P H' S^-1
        for i in range(ny):
            acc = z[step, i]
            for j in range(ns):
                acc -= cout[i, j] * sig[j]
            innovation[i] = acc
        for i in range(na):
            acc = 0.0
            for j in range(ny):
                acc += gain[i, j] * innovation[j]
            x[i] += acc
        _joseph_update(p, pht, hpht, gain, r, joseph, joseph_rows)
        updates += 1
        copy_1d(innovations[step], innovation)
        smallest = p[0, 0]
        for i in range(na):
            smallest = min(smallest, p[i, i])
        if (updates % 10 == 0 or smallest <= 0.0) and not _positive_definite(p, work):
            _floor_eigenvalues(p, 1e-30)
        copy_1d(xs[step], x)
        for i in range(na):
            variances[step, i] = p[i, i]
        if priors:
            copy_2d(ps[step], p)
    if not priors:
        copy_2d(ps[0], p)
    return count


def _warm_up() -> None:
    """Compile (or load) the kernel for the argument types :func:`ekf_pass` passes: a model
    of one state, one parameter, one output, a constant input, two samples."""
    eye = np.eye(2)
    index, value = np.zeros((1, 3), dtype=np.int64), np.ones(1)
    ekf_pass_kernel(np.zeros(2), eye.copy(), eye * 0.0, np.eye(1), np.arange(2.0),
                    np.ones((2, 1)), np.zeros((2, 1)), 1, np.zeros(2), index, value,
                    np.zeros(2), index.copy(), value.copy(), np.zeros(0, dtype=np.int64),
                    np.zeros(0), True, False, 0, np.empty((2, 2)), np.empty((2, 2)),
                    np.empty((1, 2, 2)), np.empty((0, 2)), np.empty((0, 2, 2)),
                    np.empty((0, 2, 2)), np.empty((2, 1)))


def sparse_gradients(grad: FloatArray) -> tuple[IntArray, FloatArray]:
    """``(index, value)`` of the nonzero entries of ``grad`` (k, rows, signals): index rows
    ``(q, row, signal)`` in that order (the kernel's sums then run as the dense ones)."""
    q, row, signal = np.nonzero(grad)
    return (np.ascontiguousarray(np.stack([q, row, signal], axis=1), dtype=np.int64),
            np.ascontiguousarray(grad[q, row, signal], dtype=np.float64))


def ekf_pass(*args: Any) -> int:
    """:func:`ekf_pass_kernel`, compiled once per machine (:mod:`hp115id.kernel_cache`)."""
    compiled(__file__, _warm_up)
    return int(ekf_pass_kernel(*args))
