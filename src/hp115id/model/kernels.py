"""Compiled kernels for models written as equations: the tape interpreter, RK4 integration of
a record with the exact sensitivities of the discrete solution, and point evaluations.

A model function travels as the tuple :meth:`hp115id.model.build.TapeFunction.kernel_args`
gives: ``(op, a, b, c, template, first, stop_value, stop_jacobian, roots, jx_rows, jx_cols,
jx_regs, jp_rows, jp_cols, jp_regs)``. Registers hold the leaves in the order states
(``n``), inputs (``m``), parameters, constants, time. The interpreter is compiled once for
every model (the model is data to it), so a new model costs no compilation.

Integration (:func:`simulate_kernel`): classical RK4 over each sample interval, split into
``substeps`` steps, with the inputs linear between samples (FVSysID's ``ruku4``: the input at
the start, the average at both half steps and the one at the end of each step) or held
(``zoh``). The output at sample ``k`` is computed from the state at ``k`` first; then, with
a stabilization gain ``G`` (states x outputs), the state is corrected by ``G (z_k - y_k)``
(FVSysID's eq. 9.37) before the next interval. The sensitivities are those of this discrete
computation (the RK4 stages differentiated), so Gauss-Newton sees the exact gradient of its
cost: for each stage ``K_i = f_x (S + c h K_{i-1}) + f_p``.

Floating-point errors never raise: a division by zero or a log of a negative gives inf or
NaN (``error_model="numpy"``), the kernel stops at the first state equation or output that
is not finite and reports it in ``status`` = (code, sample, index): code 1 a state equation,
2 an output.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from hp115id.kernel_cache import compiled

FloatArray = NDArray[np.float64]


@njit(cache=True, error_model="numpy")
def run_tape(op: Any, a: Any, b: Any, c: Any, first: int, stop: int,
             reg: FloatArray) -> None:  # pragma: no cover - compiled
    """Execute the first ``stop`` instructions into the register file ``reg``."""
    for j in range(stop):
        o = op[j]
        x = reg[a[j]]
        if o == 2:
            r = x * reg[b[j]]
        elif o == 0:
            r = x + reg[b[j]]
        elif o == 1:
            r = x - reg[b[j]]
        elif o == 3:
            r = x / reg[b[j]]
        elif o == 4:
            r = -x
        elif o == 5:
            r = x * x
        elif o == 6:
            r = x ** reg[b[j]]
        elif o == 7:
            r = math.sin(x)
        elif o == 8:
            r = math.cos(x)
        elif o == 9:
            r = math.tan(x)
        elif o == 10:
            r = math.asin(x) if -1.0 <= x <= 1.0 else math.nan
        elif o == 11:
            r = math.acos(x) if -1.0 <= x <= 1.0 else math.nan
        elif o == 12:
            r = math.atan(x)
        elif o == 13:
            r = math.atan2(x, reg[b[j]])
        elif o == 14:
            r = math.sqrt(x) if x >= 0.0 else math.nan
        elif o == 15:
            r = math.exp(x)
        elif o == 16:
            r = math.log(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)
        elif o == 17:
            r = math.tanh(x)
        elif o == 18:
            r = abs(x)
        elif o == 19:
            r = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)
        elif o == 20:
            y = reg[b[j]]
            r = x if x <= y else (y if y < x else math.nan)
        elif o == 21:
            y = reg[b[j]]
            r = x if x >= y else (y if y > x else math.nan)
        elif o == 22:
            r = reg[b[j]] if x != 0.0 else reg[c[j]]
        elif o == 23:
            r = 1.0 if x < reg[b[j]] else 0.0
        elif o == 24:
            r = 1.0 if x <= reg[b[j]] else 0.0
        elif o == 25:
            r = 1.0 if x > reg[b[j]] else 0.0
        elif o == 26:
            r = 1.0 if x >= reg[b[j]] else 0.0
        elif o == 27:
            r = 1.0 if x == reg[b[j]] else 0.0
        else:
            r = 1.0 if x != reg[b[j]] else 0.0
        reg[first + j] = r


@njit(cache=True, error_model="numpy")
def _load(reg: FloatArray, x: FloatArray, u: FloatArray, t: float, n: int, m: int,
          t_reg: int) -> None:  # pragma: no cover - compiled
    for i in range(n):
        reg[i] = x[i]
    for i in range(m):
        reg[n + i] = u[i]
    reg[t_reg] = t


@njit(cache=True, error_model="numpy")
def _evaluate(F: Any, reg: FloatArray, x: FloatArray, u: FloatArray, t: float, n: int,
              m: int, t_reg: int, S: FloatArray, pcol: Any, sens: bool, out: FloatArray,
              dout: FloatArray) -> int:  # pragma: no cover - compiled
    """``out = F(x, u)`` and, with ``sens``, ``dout = F_x S + F_p[:, pcol]``; returns the
    index of the first value that is not finite, or -1."""
    _load(reg, x, u, t, n, m, t_reg)
    run_tape(F[0], F[1], F[2], F[3], F[5], F[7] if sens else F[6], reg)
    roots = F[8]
    bad = -1
    for i in range(roots.shape[0]):
        v = reg[roots[i]]
        out[i] = v
        if bad < 0 and not math.isfinite(v):
            bad = i
    if sens:
        q = dout.shape[1]
        dout[:, :] = 0.0
        rows, cols, regs = F[9], F[10], F[11]
        for e in range(rows.shape[0]):
            g = reg[regs[e]]
            r, col = rows[e], cols[e]
            for j in range(q):
                dout[r, j] += g * S[col, j]
        rows, cols, regs = F[12], F[13], F[14]
        for e in range(rows.shape[0]):
            j = pcol[cols[e]]
            if j >= 0:
                dout[rows[e], j] += reg[regs[e]]
    return bad


@njit(cache=True, error_model="numpy")
def simulate_kernel(F: Any, H: Any, n: int, m: int, theta: FloatArray, konst: FloatArray,
                    t: FloatArray, u: FloatArray, x0: FloatArray, substeps: int, zoh: bool,
                    gain: FloatArray, z: FloatArray, pcol: Any, xcol: Any, q: int,
                    Y: FloatArray, dY: FloatArray, X: FloatArray,
                    status: Any) -> None:  # pragma: no cover - compiled
    """Outputs ``Y`` (N, ny), states ``X`` (N, n) and, when ``q > 0``, the sensitivities
    ``dY`` (N, ny, q) of a record: ``t`` (N,), ``u`` (N, m), ``konst`` the constants,
    ``pcol`` (n_parameters,) / ``xcol`` (n,) the sensitivity column of each parameter /
    initial state (-1: none), ``gain`` (n, ny) or empty, ``z`` (N, ny) the measurements it
    corrects towards. ``status`` (3,) as the module docstring says."""
    count = t.shape[0]
    ny = Y.shape[1]
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    t_reg = base_k + nk
    rf, rh = F[4].copy(), H[4].copy()
    for reg in (rf, rh):
        reg[base_p:base_k] = theta
        reg[base_k:t_reg] = konst
    sens = q > 0
    stabilize = gain.shape[0] > 0
    x = x0.copy()
    S = np.zeros((n, q))
    for i in range(n):
        if xcol[i] >= 0:
            S[i, xcol[i]] = 1.0
    xs, us, ua, ub = np.empty(n), np.empty(m), np.empty(m), np.empty(m)
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    K1, K2, K3, K4 = np.empty((n, q)), np.empty((n, q)), np.empty((n, q)), np.empty((n, q))
    Ss = np.empty((n, q))
    y, dy = np.empty(ny), np.empty((ny, q))
    status[0] = 0
    for k in range(count):
        bad = _evaluate(H, rh, x, u[k], t[k], n, m, t_reg, S, pcol, sens, y, dy)
        if bad >= 0:
            status[0], status[1], status[2] = 2, k, bad
            return
        for o in range(ny):
            Y[k, o] = y[o]
        if sens:
            dY[k] = dy
        for i in range(n):
            X[k, i] = x[i]
        if stabilize:
            for i in range(n):
                acc = 0.0
                for o in range(ny):
                    acc += gain[i, o] * (z[k, o] - y[o])
                x[i] += acc
                if sens:
                    for j in range(q):
                        acc = 0.0
                        for o in range(ny):
                            acc += gain[i, o] * dy[o, j]
                        S[i, j] -= acc
        if k == count - 1:
            break
        h = (t[k + 1] - t[k]) / substeps
        for s in range(substeps):
            fa, fb = s / substeps, (s + 1) / substeps
            for i in range(m):
                if zoh:
                    ua[i] = u[k, i]
                    ub[i] = u[k, i]
                else:
                    ua[i] = u[k, i] + (u[k + 1, i] - u[k, i]) * fa
                    ub[i] = u[k, i] + (u[k + 1, i] - u[k, i]) * fb
                us[i] = 0.5 * (ua[i] + ub[i])
            ta = t[k] + s * h
            bad = _evaluate(F, rf, x, ua, ta, n, m, t_reg, S, pcol, sens, k1, K1)
            if bad < 0:
                xs[:] = x + 0.5 * h * k1
                if sens:
                    Ss[:, :] = S + 0.5 * h * K1
                bad = _evaluate(F, rf, xs, us, ta + 0.5 * h, n, m, t_reg, Ss, pcol, sens,
                                k2, K2)
            if bad < 0:
                xs[:] = x + 0.5 * h * k2
                if sens:
                    Ss[:, :] = S + 0.5 * h * K2
                bad = _evaluate(F, rf, xs, us, ta + 0.5 * h, n, m, t_reg, Ss, pcol, sens,
                                k3, K3)
            if bad < 0:
                xs[:] = x + h * k3
                if sens:
                    Ss[:, :] = S + h * K3
                bad = _evaluate(F, rf, xs, ub, ta + h, n, m, t_reg, Ss, pcol, sens, k4, K4)
            if bad >= 0:
                status[0], status[1], status[2] = 1, k, bad
                return
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if sens:
                for i in range(n):
                    for j in range(q):
                        S[i, j] += h / 6.0 * (K1[i, j] + 2.0 * K2[i, j] + 2.0 * K3[i, j]
                                              + K4[i, j])


@njit(cache=True, error_model="numpy")
def point_kernel(F: Any, n: int, m: int, x: FloatArray, u: FloatArray, t: float,
                 theta: FloatArray, konst: FloatArray, stop: int,
                 reg: FloatArray) -> None:  # pragma: no cover - compiled
    """The register file ``reg`` after ``stop`` instructions at one point."""
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    reg[:] = F[4]
    reg[base_p:base_k] = theta
    reg[base_k:base_k + nk] = konst
    _load(reg, x, u, t, n, m, base_k + nk)
    run_tape(F[0], F[1], F[2], F[3], F[5], stop, reg)


def _warm_up() -> None:
    """Compile (or load) the kernels for the argument types the wrappers pass."""
    from hp115id.model.build import compile_equations
    from hp115id.model.spec import NonlinearModelSpec

    spec = NonlinearModelSpec(states=["x"], inputs=["u"], equations={"x": "a*x + u"},
                              outputs={"y": "x"})
    eq = compile_equations(spec, "warm-up")
    F, H = eq.f.kernel_args(), eq.h.kernel_args()
    t = np.array([0.0, 0.1])
    u = np.zeros((2, 1))
    status = np.zeros(3, dtype=np.int64)
    pcol = np.zeros(1, dtype=np.int64)
    for q in (0, 2):
        simulate_kernel(F, H, 1, 1, np.zeros(1), np.zeros(len(eq.constants)), t, u,
                        np.zeros(1), 1, False, np.zeros((0, 1)), np.zeros((2, 1)), pcol,
                        np.zeros(1, dtype=np.int64), q, np.empty((2, 1)),
                        np.empty((2, 1, q)), np.empty((2, 1)), status)
    point_kernel(F, 1, 1, np.zeros(1), np.zeros(1), 0.0, np.zeros(1),
                 np.zeros(len(eq.constants)), 1, np.empty(eq.f.tape.size))


def ready() -> None:
    """Compile or load this module's kernels once per machine and process
    (:mod:`hp115id.kernel_cache`)."""
    compiled(__file__, _warm_up)
