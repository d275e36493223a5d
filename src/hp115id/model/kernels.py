"""Compiled kernels for models written as equations: RK4 integration of a record with the
exact sensitivities of the discrete solution, the filters' passes, and point evaluations.

A model function travels as a program (one int64 array,
:meth:`hp115id.model.build.TapeFunction.program`: a header ``[count, first, prologue,
stop_value, stop_jacobian, n_roots, n_jx, n_jp, roots_at, jx_at, jp_at, 0, segment
addresses x 4]``, then the roots' registers and the Jacobians' rows, columns and registers)
and a template register file (the numbers in place). Registers hold the leaves in the order
states (``n``), inputs (``m``), parameters, constants, time. The tape itself runs as the
model's machine code (:mod:`hp115id.model.native`: four straight-line functions, one per
segment, called through their addresses in the header), so these kernels are compiled once
for every model and a new model costs only its tapes' compilation by llvmlite (tens of
milliseconds). The tape's prologue (what depends on the parameters and constants only) runs
once whenever the parameters are set, the rest at every stage. Until 2026-12 the tape was
interpreted here (a branch on each op code, about 2.5 ns an instruction, and the interpreter
inlined into every kernel: a third of their compilation); the numpy interpreter
:func:`hp115id.model.graph.run_tape` stays as the reference, which runs where llvmlite
cannot compile.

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
from hp115id.kernel_ops import copy_1d, copy_2d, matmul
from hp115id.model.build import NATIVE_AT
from hp115id.model.native import call_native

FloatArray = NDArray[np.float64]


@njit(cache=True, inline="always")
def _run_segments(P: Any, start: int, stop: int,
                  reg: FloatArray) -> None:  # pragma: no cover - compiled
    """The compiled segments of ``P`` that instructions ``start`` to ``stop`` cover (the
    prologue ``[0, P[2])``, the values to ``P[3]``, the Jacobians in states and parameters to
    ``P[4]``, in inputs to ``P[0]``; an empty segment's function does nothing)."""
    if start <= 0 and P[2] <= stop:
        call_native(P[NATIVE_AT], reg)
    if start <= P[2] and P[3] <= stop:
        call_native(P[NATIVE_AT + 1], reg)
    if start <= P[3] and P[4] <= stop:
        call_native(P[NATIVE_AT + 2], reg)
    if start <= P[4] and P[0] <= stop:
        call_native(P[NATIVE_AT + 3], reg)


@njit(cache=True, error_model="numpy", inline="always")
def _load(reg: FloatArray, x: FloatArray, u: FloatArray, t: float, n: int, m: int,
          t_reg: int) -> None:  # pragma: no cover - compiled
    for i in range(n):
        reg[i] = x[i]
    for i in range(m):
        reg[n + i] = u[i]
    reg[t_reg] = t


@njit(cache=True, error_model="numpy", inline="always")
def _values(P: Any, reg: FloatArray, x: FloatArray, u: FloatArray, t: float, n: int, m: int,
            t_reg: int, out: FloatArray) -> int:  # pragma: no cover - compiled
    """``out = F(x, u)``; the index of the first value that is not finite, or -1."""
    _load(reg, x, u, t, n, m, t_reg)
    call_native(P[NATIVE_AT + 1], reg)
    roots, n_roots = P[8], P[5]
    bad = -1
    for i in range(n_roots):
        v = reg[P[roots + i]]
        out[i] = v
        if bad < 0 and not math.isfinite(v):
            bad = i
    return bad


@njit(cache=True, error_model="numpy")
def _tangents(P: Any, reg: FloatArray, S: FloatArray, pcol: Any,
              dout: FloatArray) -> None:  # pragma: no cover - compiled
    """``dout = F_x S + F_p[:, pcol]`` at the point :func:`_values` left in ``reg``."""
    call_native(P[NATIVE_AT + 2], reg)
    rows, q = dout.shape
    for r in range(rows):
        for j in range(q):
            dout[r, j] = 0.0
    at, count = P[9], P[6]
    for e in range(count):
        g = reg[P[at + 2 * count + e]]
        r, col = P[at + e], P[at + count + e]
        for j in range(q):
            dout[r, j] += g * S[col, j]
    at, count = P[10], P[7]
    for e in range(count):
        j = pcol[P[at + count + e]]
        if j >= 0:
            dout[P[at + e], j] += reg[P[at + 2 * count + e]]


@njit(cache=True, error_model="numpy", inline="always")
def _evaluate(P: Any, reg: FloatArray, x: FloatArray, u: FloatArray, t: float, n: int,
              m: int, t_reg: int, S: FloatArray, pcol: Any, sens: bool, out: FloatArray,
              dout: FloatArray) -> int:  # pragma: no cover - compiled
    """``out = F(x, u)`` and, with ``sens``, ``dout = F_x S + F_p[:, pcol]``; returns the
    index of the first value that is not finite, or -1. Two functions, not one: with the
    sensitivities' loops beside it the values' path took five times as long (136 against
    25 ns for the longitudinal example's state equations)."""
    bad = _values(P, reg, x, u, t, n, m, t_reg, out)
    if sens:
        _tangents(P, reg, S, pcol, dout)
    return bad


@njit(cache=True, error_model="numpy")
def _interval(F: Any, rf: FloatArray, n: int, m: int, t_reg: int, x: FloatArray,
              S: FloatArray, pcol: Any, sens: bool, u0: FloatArray, u1: FloatArray,
              t0: float, t1: float, substeps: int, zoh: bool,
              work: Any) -> int:  # pragma: no cover - compiled
    """RK4 from ``t0`` to ``t1`` in ``substeps`` steps, ``x`` and (with ``sens``) ``S``
    updated in place; ``work`` the scratch arrays of :func:`_work`. Returns the index of
    the first state equation that is not finite, or -1."""
    xs, us, ua, ub, k1, k2, k3, k4, K1, K2, K3, K4, Ss = work
    q = S.shape[1]
    h = (t1 - t0) / substeps
    for s in range(substeps):
        fa, fb = s / substeps, (s + 1) / substeps
        for i in range(m):
            if zoh:
                ua[i] = u0[i]
                ub[i] = u0[i]
            else:
                ua[i] = u0[i] + (u1[i] - u0[i]) * fa
                ub[i] = u0[i] + (u1[i] - u0[i]) * fb
            us[i] = 0.5 * (ua[i] + ub[i])
        ta = t0 + s * h
        bad = _evaluate(F, rf, x, ua, ta, n, m, t_reg, S, pcol, sens, k1, K1)
        if bad >= 0:
            return bad
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k1[i]
            for j in range(q):
                Ss[i, j] = S[i, j] + 0.5 * h * K1[i, j]
        bad = _evaluate(F, rf, xs, us, ta + 0.5 * h, n, m, t_reg, Ss, pcol, sens, k2, K2)
        if bad >= 0:
            return bad
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k2[i]
            for j in range(q):
                Ss[i, j] = S[i, j] + 0.5 * h * K2[i, j]
        bad = _evaluate(F, rf, xs, us, ta + 0.5 * h, n, m, t_reg, Ss, pcol, sens, k3, K3)
        if bad >= 0:
            return bad
        for i in range(n):
            xs[i] = x[i] + h * k3[i]
            for j in range(q):
                Ss[i, j] = S[i, j] + h * K3[i, j]
        bad = _evaluate(F, rf, xs, ub, ta + h, n, m, t_reg, Ss, pcol, sens, k4, K4)
        if bad >= 0:
            return bad
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            for j in range(q):
                S[i, j] += h / 6.0 * (K1[i, j] + 2.0 * K2[i, j] + 2.0 * K3[i, j] + K4[i, j])
    return -1


@njit(cache=True)
def _work(n: int, m: int, q: int) -> Any:  # pragma: no cover - compiled
    """Scratch arrays for :func:`_interval`."""
    return (np.empty(n), np.empty(m), np.empty(m), np.empty(m), np.empty(n), np.empty(n),
            np.empty(n), np.empty(n), np.empty((n, q)), np.empty((n, q)), np.empty((n, q)),
            np.empty((n, q)), np.empty((n, q)))


@njit(cache=True, error_model="numpy")
def _prologue(P: Any, reg: FloatArray) -> None:  # pragma: no cover - compiled
    """The instructions of the parameters and constants only."""
    _run_segments(P, 0, P[2], reg)


@njit(cache=True, error_model="numpy")
def _set_parameters(rf: FloatArray, rh: FloatArray, base_p: int, base_k: int,
                    theta: FloatArray, konst: FloatArray) -> None:  # pragma: no cover
    for i in range(theta.shape[0]):
        rf[base_p + i] = theta[i]
        rh[base_p + i] = theta[i]
    for i in range(konst.shape[0]):
        rf[base_k + i] = konst[i]
        rh[base_k + i] = konst[i]


@njit(cache=True, error_model="numpy")
def simulate_kernel(F: Any, TF: FloatArray, H: Any, TH: FloatArray, n: int, m: int,
                    theta: FloatArray, konst: FloatArray,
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
    rf, rh = TF.copy(), TH.copy()
    _set_parameters(rf, rh, base_p, base_k, theta, konst)
    _prologue(F, rf)
    _prologue(H, rh)
    sens = q > 0
    stabilize = gain.shape[0] > 0
    x = x0.copy()
    S = np.zeros((n, q))
    for i in range(n):
        if xcol[i] >= 0:
            S[i, xcol[i]] = 1.0
    work = _work(n, m, q)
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
            copy_2d(dY[k], dy)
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
        bad = _interval(F, rf, n, m, t_reg, x, S, pcol, sens, u[k], u[k + 1], t[k],
                        t[k + 1], substeps, zoh, work)
        if bad >= 0:
            status[0], status[1], status[2] = 1, k, bad
            return


@njit(cache=True, error_model="numpy")
def _gain(P: FloatArray, Hm: FloatArray, R: FloatArray, K: FloatArray,
          Sm: FloatArray) -> bool:  # pragma: no cover - compiled
    """``K = P H' (H P H' + R)^-1`` by Cholesky of the innovation covariance ``Sm``
    (filled); False when it is not positive definite."""
    na, ny = P.shape[0], Hm.shape[0]
    PH = np.empty((na, ny))
    matmul(P, Hm.T, PH)
    matmul(Hm, PH, Sm)
    for i in range(ny):
        for j in range(ny):
            Sm[i, j] += R[i, j]
    L = np.zeros((ny, ny))
    for i in range(ny):
        for j in range(i + 1):
            acc = Sm[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return False
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    # K Sm = PH: solve row by row, Sm = L L'
    for r in range(na):
        w = np.empty(ny)
        for i in range(ny):
            acc = PH[r, i]
            for k in range(i):
                acc -= L[i, k] * w[k]
            w[i] = acc / L[i, i]
        for i in range(ny - 1, -1, -1):
            acc = w[i]
            for k in range(i + 1, ny):
                acc -= L[k, i] * K[r, k]
            K[r, i] = acc / L[i, i]
    return True


@njit(cache=True, error_model="numpy")
def ekf_kernel(F: Any, TF: FloatArray, H: Any, TH: FloatArray, n: int, m: int,
               theta: FloatArray, konst: FloatArray,
               free: Any, t: FloatArray, u: FloatArray, z: FloatArray, substeps: int,
               zoh: bool, xa0: FloatArray, P0: FloatArray, Qd: FloatArray, R: FloatArray,
               xs: FloatArray, variances: FloatArray, innovations: FloatArray,
               P_last: FloatArray, status: Any) -> None:  # pragma: no cover - compiled
    """The augmented-state EKF over a record: the state ``(x, theta[free])`` predicted by
    RK4 with its transition matrix from the exact sensitivities of the step
    (:func:`_interval`), ``P <- Phi P Phi' + diag(Qd) dt``; updated with the measurement
    Jacobian ``[h_x, h_theta]`` (Joseph form). ``xs``, ``variances`` (N, na), the innovations
    (N, ny) and the last covariance are written; ``status`` as :func:`simulate_kernel`'s
    (code 3: the innovation covariance is not positive definite)."""
    count, ny = t.shape[0], z.shape[1]
    nfree = free.shape[0]
    na = n + nfree
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    t_reg = base_k + nk
    rf, rh = TF.copy(), TH.copy()
    th = theta.copy()
    _set_parameters(rf, rh, base_p, base_k, th, konst)
    pcol = np.full(npar, -1, dtype=np.int64)
    for j in range(nfree):
        pcol[free[j]] = n + j
    xa, P = xa0.copy(), P0.copy()
    x = np.empty(n)
    S = np.zeros((n, na))
    Phi = np.eye(na)
    Ix = np.zeros((n, na))
    for i in range(n):
        Ix[i, i] = 1.0
    work = _work(n, m, na)
    y, Hm = np.empty(ny), np.empty((ny, na))
    K, Sm = np.empty((na, ny)), np.empty((ny, ny))
    left, right, KR = np.empty((na, na)), np.empty((na, na)), np.empty((na, ny))
    # a runtime bool, not the literal True: the callees then share simulate_kernel's
    # compiled (and cached) specialisation instead of compiling one for Literal[bool]
    with_sens = na >= 0
    status[0] = 0
    for k in range(count):
        for j in range(nfree):
            rf[base_p + free[j]] = xa[n + j]
            rh[base_p + free[j]] = xa[n + j]
        _prologue(F, rf)
        _prologue(H, rh)
        copy_1d(x, xa[:n])
        if k > 0:
            copy_2d(S, Ix)
            bad = _interval(F, rf, n, m, t_reg, x, S, pcol, with_sens, u[k - 1], u[k], t[k - 1],
                            t[k], substeps, zoh, work)
            if bad >= 0:
                status[0], status[1], status[2] = 1, k, bad
                return
            copy_2d(Phi[:n, :], S)
            dt = t[k] - t[k - 1]
            matmul(Phi, P, left)
            matmul(left, Phi.T, P)
            for i in range(na):
                P[i, i] += Qd[i] * dt
            copy_1d(xa[:n], x)
        bad = _evaluate(H, rh, x, u[k], t[k], n, m, t_reg, Ix, pcol, with_sens, y, Hm)
        if bad >= 0:
            status[0], status[1], status[2] = 2, k, bad
            return
        if not _gain(P, Hm, R, K, Sm):
            status[0], status[1], status[2] = 3, k, 0
            return
        for o in range(ny):
            innovations[k, o] = z[k, o] - y[o]
        for i in range(na):
            for o in range(ny):
                xa[i] += K[i, o] * innovations[k, o]
        # Joseph form: P = (I - K H) P (I - K H)' + K R K', then symmetrised
        matmul(K, Hm, left)
        for i in range(na):
            for j in range(na):
                left[i, j] = (1.0 if i == j else 0.0) - left[i, j]
        matmul(left, P, right)
        matmul(right, left.T, P)
        matmul(K, R, KR)
        matmul(KR, K.T, right)
        for i in range(na):
            for j in range(i + 1):
                value = 0.5 * (P[i, j] + P[j, i] + right[i, j] + right[j, i])
                P[i, j] = value
                P[j, i] = value
        for i in range(na):
            if P[i, i] < 1e-300:
                P[i, i] = 1e-300
        copy_1d(xs[k], xa)
        for i in range(na):
            variances[k, i] = P[i, i]
    copy_2d(P_last, P)


@njit(cache=True, error_model="numpy")
def propagate_points_kernel(F: Any, TF: FloatArray, n: int, m: int, theta: FloatArray,
                            konst: FloatArray,
                            free: Any, sigmas: FloatArray, u0: FloatArray, u1: FloatArray,
                            t0: float, t1: float, substeps: int, zoh: bool, out: FloatArray,
                            status: Any) -> None:  # pragma: no cover - compiled
    """Each augmented point ``(x, theta[free])`` of ``sigmas`` (S, na) carried over one
    sample interval by RK4 into ``out``; ``status`` code 1 names a state equation that was
    not finite."""
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    t_reg = base_k + nk
    rf = TF.copy()
    _set_parameters(rf, rf, base_p, base_k, theta, konst)
    pcol = np.full(npar, -1, dtype=np.int64)
    work = _work(n, m, 0)
    S = np.zeros((n, 0))
    x = np.empty(n)
    no_sens = n < 0  # a runtime bool (see ekf_kernel)
    status[0] = 0
    for p in range(sigmas.shape[0]):
        for j in range(free.shape[0]):
            rf[base_p + free[j]] = sigmas[p, n + j]
        _prologue(F, rf)
        copy_1d(x, sigmas[p, :n])
        bad = _interval(F, rf, n, m, t_reg, x, S, pcol, no_sens, u0, u1, t0, t1, substeps,
                        zoh, work)
        if bad >= 0:
            status[0], status[1], status[2] = 1, p, bad
            return
        copy_1d(out[p, :n], x)
        copy_1d(out[p, n:], sigmas[p, n:])


@njit(cache=True, error_model="numpy")
def measure_points_kernel(H: Any, TH: FloatArray, n: int, m: int, theta: FloatArray,
                          konst: FloatArray,
                          free: Any, sigmas: FloatArray, u: FloatArray, t: float,
                          out: FloatArray, status: Any) -> None:  # pragma: no cover
    """The outputs (S, ny) of each augmented point of ``sigmas`` (S, na)."""
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    t_reg = base_k + nk
    rh = TH.copy()
    _set_parameters(rh, rh, base_p, base_k, theta, konst)
    pcol = np.full(npar, -1, dtype=np.int64)
    S = np.zeros((n, 0))
    dy = np.zeros((out.shape[1], 0))
    x = np.empty(n)
    no_sens = n < 0  # a runtime bool (see ekf_kernel)
    status[0] = 0
    for p in range(sigmas.shape[0]):
        for j in range(free.shape[0]):
            rh[base_p + free[j]] = sigmas[p, n + j]
        _prologue(H, rh)
        copy_1d(x, sigmas[p, :n])
        bad = _evaluate(H, rh, x, u, t, n, m, t_reg, S, pcol, no_sens, out[p], dy)
        if bad >= 0:
            status[0], status[1], status[2] = 2, p, bad
            return


@njit(cache=True, error_model="numpy")
def point_kernel(F: Any, TF: FloatArray, n: int, m: int, x: FloatArray, u: FloatArray,
                 t: float,
                 theta: FloatArray, konst: FloatArray, stop: int,
                 reg: FloatArray) -> None:  # pragma: no cover - compiled
    """The register file ``reg`` after ``stop`` instructions at one point."""
    npar, nk = theta.shape[0], konst.shape[0]
    base_p, base_k = n + m, n + m + npar
    copy_1d(reg, TF)
    copy_1d(reg[base_p:base_k], theta)
    copy_1d(reg[base_k:base_k + nk], konst)
    _load(reg, x, u, t, n, m, base_k + nk)
    _run_segments(F, 0, stop, reg)


def _example() -> tuple[Any, Any, int, FloatArray, FloatArray, FloatArray, Any, Any]:
    """A one-state model's programs and arrays of the types the wrappers pass, and its
    machine code (which the caller keeps while it calls the kernels)."""
    from hp115id.model.build import compile_equations
    from hp115id.model.native import compile_tape
    from hp115id.model.spec import NonlinearModelSpec

    spec = NonlinearModelSpec.model_validate({"states": ["x"], "inputs": ["u"],
                                              "equations": {"x": "a*x + u"},
                                              "outputs": {"y": "x"}})
    eq = compile_equations(spec, "warm-up")
    konst = np.zeros(len(eq.constants))
    codes = [compile_tape(eq.f.tape), compile_tape(eq.h.tape)]
    return (eq.f.kernel_args(codes[0].addresses), eq.h.kernel_args(codes[1].addresses),
            eq.f.tape.size, konst, np.array([0.0, 0.1]), np.zeros((2, 1)),
            np.zeros(1, dtype=np.int64), codes)


def _warm_simulate() -> None:
    F, H, _, konst, t, u, pcol, _code = _example()
    status = np.zeros(3, dtype=np.int64)
    for q in (0, 2):
        simulate_kernel(F[0], F[1], H[0], H[1], 1, 1, np.zeros(1), konst, t, u, np.zeros(1),
                        1, False, np.zeros((0, 1)), np.zeros((2, 1)), pcol,
                        np.zeros(1, dtype=np.int64), q, np.empty((2, 1)), np.empty((2, 1, q)),
                        np.empty((2, 1)), status)


def _warm_point() -> None:
    F, _, size, konst, _t, _u, _p, _code = _example()
    point_kernel(F[0], F[1], 1, 1, np.zeros(1), np.zeros(1), 0.0, np.zeros(1), konst, 1,
                 np.empty(size))


def _warm_points() -> None:
    F, H, _, konst, _t, _u, pcol, _code = _example()
    status = np.zeros(3, dtype=np.int64)
    sig = np.zeros((3, 2))
    propagate_points_kernel(F[0], F[1], 1, 1, np.zeros(1), konst, pcol, sig, np.zeros(1),
                            np.zeros(1), 0.0, 0.1, 1, False, np.empty((3, 2)), status)
    measure_points_kernel(H[0], H[1], 1, 1, np.zeros(1), konst, pcol, sig, np.zeros(1), 0.0,
                          np.empty((3, 1)), status)


def _warm_ekf() -> None:
    F, H, _, konst, t, u, pcol, _code = _example()
    status = np.zeros(3, dtype=np.int64)
    na = 2
    ekf_kernel(F[0], F[1], H[0], H[1], 1, 1, np.zeros(1), konst, pcol, t, u,
               np.zeros((2, 1)), 1, False, np.zeros(na), np.eye(na), np.zeros(na), np.eye(1),
               np.empty((2, na)), np.empty((2, na)), np.empty((2, 1)), np.empty((na, na)), status)


#: kernel group -> its warm-up (each compiled on first use: a record's simulation needs
#: only the first, about 4.5 s of the first compilation on this machine; all four about 11 s)
WARM_UPS = {"simulate": _warm_simulate, "point": _warm_point, "points": _warm_points,
            "ekf": _warm_ekf}


def ready(group: str = "simulate") -> None:
    """Compile or load one group of this module's kernels (:data:`WARM_UPS`) once per
    machine and process (:mod:`hp115id.kernel_cache`)."""
    compiled(__file__, WARM_UPS[group])
