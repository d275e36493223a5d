"""The augmented-state EKF's pass over a record as one numba-compiled loop.

The same equations, in the same order, as :class:`hp115id.estimation.ekf.AugmentedStateEKF`
(filterpy's ``ExtendedKalmanFilter`` with the nonlinear predict and Joseph-form update), which
stays as the reference the tests compare with (estimates to 1e-9 relative). Per sample:

- the model matrices at the parameters in the state, ``C(theta) = C0 + theta_free @ G``;
- predict: RK4 over the sample for models with powers of states, the closed-form RK4 of a
  model linear in the state otherwise; the transition ``I + J dt + (J dt)^2 / 2`` (or
  ``I + M S`` in closed form); ``P = Phi P Phi' + Q dt``, symmetrised;
- update: ``K = P H' (H P H' + R)^-1``, Joseph form, symmetrised; every 10th update (or when
  a variance is not positive) P is made positive definite (eigenvalues floored) if a Cholesky
  factorisation fails.

Signals are ``(x, w, x[power_state] ** power_exp)`` with w the inputs and the constant.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def _signals(x: FloatArray, w: FloatArray, power_state: IntArray, power_exp: FloatArray,
             out: FloatArray) -> None:  # pragma: no cover - compiled
    n, m = x.shape[0], w.shape[0]
    out[:n] = x
    out[n:n + m] = w
    for j in range(power_state.shape[0]):
        out[n + m + j] = x[power_state[j]] ** power_exp[j]


@njit(cache=True)
def _jacobian(c: FloatArray, grad_free: FloatArray, x: FloatArray, signals: FloatArray,
              power_state: IntArray, power_exp: FloatArray, n: int, m: int,
              out: FloatArray) -> None:  # pragma: no cover - compiled
    """``d (C s(x, w)) / d (x, theta_free)`` into ``out`` (rows of C, n + k columns);
    ``grad_free`` is (rows, n_signals, k)."""
    rows, k = c.shape[0], grad_free.shape[2]
    for i in range(rows):
        for j in range(n):
            out[i, j] = c[i, j]
    for j in range(power_state.shape[0]):
        s, e = power_state[j], power_exp[j]
        for i in range(rows):
            out[i, s] += c[i, n + m + j] * e * x[s] ** (e - 1.0)
    for i in range(rows):
        for col in range(k):
            acc = 0.0
            for s in range(signals.shape[0]):
                acc += signals[s] * grad_free[i, s, col]
            out[i, n + col] = acc


@njit(cache=True)
def _is_positive_definite(p: FloatArray) -> bool:  # pragma: no cover - compiled
    """Whether a Cholesky factorisation of the symmetric ``p`` succeeds."""
    size = p.shape[0]
    low = np.zeros((size, size))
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
def _spd(p: FloatArray, floor: float) -> FloatArray:  # pragma: no cover - compiled
    p = 0.5 * (p + p.T)
    if _is_positive_definite(p):
        return p
    values, vectors = np.linalg.eigh(p)
    return (vectors * np.maximum(values, floor)) @ vectors.T


@njit(cache=True)
def _matrix(base: FloatArray, grad: FloatArray, theta: FloatArray, rows: int,
            cols: int) -> FloatArray:  # pragma: no cover - compiled
    flat = base.copy()
    for j in range(theta.shape[0]):
        flat += theta[j] * grad[j]
    return flat.reshape(rows, cols)


@njit(cache=True)
def ekf_pass_kernel(x0: FloatArray, p0: FloatArray, q: FloatArray, r: FloatArray,
                    t: FloatArray, w: FloatArray, z: FloatArray, n: int,
                    eq_base: FloatArray, eq_grad: FloatArray, eq_free: FloatArray,
                    out_base: FloatArray, out_grad: FloatArray, out_free: FloatArray,
                    power_state: IntArray, power_exp: FloatArray, zoh: bool,
                    xs: FloatArray, ps: FloatArray, xp: FloatArray, pp: FloatArray,
                    phis: FloatArray, innovations: FloatArray
                    ) -> None:  # pragma: no cover - compiled
    """One filter pass over samples ``t`` (N,), inputs ``w`` (N, m) and measurements ``z``
    (N, ny), sample by sample in rows; writes the posterior states ``xs`` (N, na) and
    covariances ``ps`` (N, na, na), the priors ``xp``, ``pp`` and transitions ``phis`` (for the
    smoother; at sample 0 the initial values and the identity) and ``innovations`` (N, ny)."""
    na = x0.shape[0]
    count, ny = z.shape[0], z.shape[1]
    m = w.shape[1]
    ns = eq_free.shape[1]
    eye_a = np.eye(na)
    eye_n = np.eye(n)
    x = x0.copy()
    p = p0.copy()
    sig = np.empty(ns)
    jac = np.zeros((na, na))
    h = np.zeros((ny, na))
    linear = power_state.shape[0] == 0
    updates = 0
    for step in range(count):
        phi = eye_a.copy()
        if step > 0:
            dt = t[step] - t[step - 1]
            w0 = w[step - 1]
            w1 = w0 if zoh else w[step]
            wm = 0.5 * (w0 + w1)
            ceq = _matrix(eq_base, eq_grad, x[n:], n, ns)
            a = ceq[:, :n].copy()
            b = ceq[:, n:n + m].copy()
            xs_now = x[:n].copy()
            _signals(xs_now, wm, power_state, power_exp, sig)
            if linear:
                mm = a * dt
                m2 = mm @ mm
                s_mat = eye_n + 0.5 * mm + m2 / 6.0 + (m2 @ mm) / 24.0
                g = a @ xs_now + b @ w0
                if not zoh:
                    g = g + (0.5 * eye_n + mm / 6.0 + m2 / 24.0) @ (b @ (w1 - w0))
                x_new = xs_now + dt * (s_mat @ g)
                _jacobian(ceq, eq_free, xs_now, sig, power_state, power_exp, n, m, jac)
                d = jac[:n, n:].copy()
                phi[:n, :n] += mm @ s_mat
                phi[:n, n:] = dt * (s_mat @ d)
            else:
                cp = ceq[:, n + m:].copy()
                b0, bm, b1 = b @ w0, b @ wm, b @ w1
                k1 = _field(a, cp, xs_now, b0, power_state, power_exp)
                k2 = _field(a, cp, xs_now + 0.5 * dt * k1, bm, power_state, power_exp)
                k3 = _field(a, cp, xs_now + 0.5 * dt * k2, bm, power_state, power_exp)
                k4 = _field(a, cp, xs_now + dt * k3, b1, power_state, power_exp)
                jac[:] = 0.0
                _jacobian(ceq, eq_free, xs_now, sig, power_state, power_exp, n, m, jac)
                jdt = jac * dt
                phi = eye_a + jdt + 0.5 * (jdt @ jdt)
                x_new = xs_now + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            x[:n] = x_new
            pn = phi @ p @ phi.T + q * dt
            p = 0.5 * (pn + pn.T)
        xp[step] = x
        pp[step] = p
        phis[step] = phi
        # update
        cout = _matrix(out_base, out_grad, x[n:], ny, ns)
        xs_now = x[:n].copy()
        _signals(xs_now, w[step], power_state, power_exp, sig)
        _jacobian(cout, out_free, xs_now, sig, power_state, power_exp, n, m, h)
        pht = p @ h.T
        s_cov = h @ pht + r
        gain = pht @ np.linalg.inv(s_cov)
        innovation = z[step] - cout @ sig
        x = x + gain @ innovation
        i_kh = eye_a - gain @ h
        pn = i_kh @ p @ i_kh.T + gain @ r @ gain.T
        p = 0.5 * (pn + pn.T)
        updates += 1
        if updates % 10 == 0 or np.min(np.diag(p)) <= 0.0:
            p = _spd(p, 1e-30)
        innovations[step] = innovation
        xs[step] = x
        ps[step] = p


@njit(cache=True)
def _field(a: FloatArray, cp: FloatArray, x: FloatArray, b: FloatArray,
           power_state: IntArray, power_exp: FloatArray
           ) -> FloatArray:  # pragma: no cover - compiled
    powers = np.empty(power_state.shape[0])
    for j in range(power_state.shape[0]):
        powers[j] = x[power_state[j]] ** power_exp[j]
    return a @ x + b + cp @ powers
