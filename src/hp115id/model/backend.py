"""How a model is evaluated: :class:`ExpressionBackend` for a model written as equations (the
compiled tape, or its numpy reference), beside
:class:`~hp115id.model.functions.FunctionBackend` for one given as Python functions. Both give
:class:`~hp115id.model.integrate.Point` evaluations and whole-record simulations with
sensitivities; :class:`hp115id.model.Model` and the estimators use only that.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from hp115id.kernel_cache import check_kernel, kernel_array
from hp115id.model.build import Equations, TapeFunction
from hp115id.model.evaluate import evaluate_number
from hp115id.model.filters import FilterPass, ReferenceFilters
from hp115id.model.graph import run_tape
from hp115id.model.integrate import Point, Simulation, integrate
from hp115id.model.native import NativeTape, NativeUnavailable, compile_tape

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Backend(Protocol):
    """What a model's evaluation offers (see the module docstring)."""

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[str, ...]
    start: dict[str, float]
    exact_derivatives: bool

    def constants_of(self, record: Mapping[str, FloatArray] | None) -> FloatArray: ...

    def initial_of(self, record: Mapping[str, FloatArray] | None, konst: FloatArray
                   ) -> dict[str, float]: ...

    def point(self, x: FloatArray, u: FloatArray, t: float, theta: FloatArray,
              konst: FloatArray, jacobians: bool = False, which: str = "fh",
              kernel: str = "compiled") -> Point: ...

    def simulate(self, theta: FloatArray, konst: FloatArray, t: FloatArray, u: FloatArray,
                 x0: FloatArray, substeps: int, zoh: bool, gain: FloatArray, z: FloatArray,
                 pcol: IntArray, xcol: IntArray, q: int, kernel: str = "compiled"
                 ) -> Simulation: ...

    def describe_failure(self, status: IntArray) -> str: ...


class ExpressionBackend(ReferenceFilters):
    """A model written as equations (:class:`~hp115id.model.build.Equations`).

    Parameters
    ----------
    equations : Equations
        The compiled equations (tapes and Jacobians).
    start : mapping
        Start values of the parameters.
    native : bool
        Run the compiled kernels on the tapes in machine code (:mod:`hp115id.model.native`,
        compiled on the first compiled evaluation in a process); False runs the numpy
        reference wherever the compiled kernels were asked for.
    """

    exact_derivatives = True

    def __init__(self, equations: Equations, start: Mapping[str, float],
                 native: bool = True) -> None:
        self.equations = equations
        self.name = equations.name
        self.states, self.inputs = equations.states, equations.inputs
        self.outputs, self.parameters = equations.outputs, equations.parameters
        self.start = dict(start)
        self.native = native
        self._programs: dict[str, tuple[IntArray, FloatArray]] = {}
        self._machine_code: list[NativeTape] = []

    def _kernel(self, kernel: str, where: str) -> str:
        """``"compiled"`` (the numba kernels on the model's tapes in machine code,
        :mod:`hp115id.model.native`, compiled here on first use, once per process) or
        ``"reference"`` (numpy): as asked, and the reference where ``native`` is False or
        llvmlite cannot compile the tapes (the kernels run machine code only)."""
        if check_kernel(kernel, where) == "reference" or not self.native:
            return "reference"
        for which, function in (("f", self.equations.f), ("h", self.equations.h)):
            if which in self._programs:
                continue
            try:
                code = compile_tape(function.tape)
            except NativeUnavailable as exc:
                warnings.warn(f"model {self.name}: its equations could not be compiled to "
                              f"machine code ({exc}); the numpy reference runs instead, tens "
                              "of times slower", RuntimeWarning, stacklevel=3)
                self.native = False
                return "reference"
            self._machine_code.append(code)
            self._programs[which] = function.kernel_args(code.addresses)
        return "compiled"

    @property
    def _f_args(self) -> tuple[IntArray, FloatArray]:
        """``(program, template)`` of ``f`` for the kernels (after :meth:`_kernel`)."""
        return self._programs["f"]

    @property
    def _h_args(self) -> tuple[IntArray, FloatArray]:
        return self._programs["h"]

    @property
    def machine_code(self) -> bool:
        """Whether this model's tapes have been compiled to machine code in this process
        (on its first compiled evaluation; False before it, with ``native = False``, and
        where llvmlite cannot, when the numpy reference runs instead)."""
        return len(self._machine_code) == 2

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the programs: their addresses belong to this process."""
        state = dict(self.__dict__)
        state["_programs"], state["_machine_code"] = {}, []
        return state

    # ------------------------------------------------------------------ per record
    def constants_of(self, record: Mapping[str, FloatArray] | None) -> FloatArray:
        """The constants' values (predefined first) with ``first``/``mean`` of ``record``."""
        from hp115id.model.build import PREDEFINED

        values: dict[str, float] = dict(PREDEFINED)
        for name, expr in self.equations.constant_expressions:
            values[name] = evaluate_number(expr.node, values, expr.where, expr.text, record)
        return np.array([values[c] for c in self.equations.constants])

    def initial_of(self, record: Mapping[str, FloatArray] | None, konst: FloatArray
                   ) -> dict[str, float]:
        """The initial states the model's ``initial`` gives."""
        values = dict(zip(self.equations.constants, konst.tolist(), strict=True))
        return {s: evaluate_number(e.node, values, e.where, e.text, record)
                for s, e in self.equations.initial.items()}

    # ------------------------------------------------------------------ evaluation
    def _registers(self, which: str, function: TapeFunction, x: FloatArray, u: FloatArray,
                   t: float, theta: FloatArray, konst: FloatArray, level: int, kernel: str
                   ) -> FloatArray:
        tape = function.tape
        stop = tape.stops[level]
        if kernel == "reference":
            leaves = np.concatenate([x, u, theta, konst, [t]])
            return run_tape(tape, leaves, stop)
        from hp115id.model.kernels import point_kernel, ready

        ready("point")
        reg = np.empty(tape.size)
        c = kernel_array
        program, template = self._programs[which]
        point_kernel(program, template, len(self.states), len(self.inputs), c(x), c(u),
                     float(t), c(theta), c(konst), stop, reg)
        return reg

    def point(self, x: FloatArray, u: FloatArray, t: float, theta: FloatArray,
              konst: FloatArray, jacobians: bool = False, which: str = "fh",
              kernel: str = "compiled") -> Point:
        """``f`` and ``h`` at a point (``which`` limits it to one), with their Jacobians in
        the states, inputs and parameters when ``jacobians``."""
        n, m, ny, k = (len(self.states), len(self.inputs), len(self.outputs),
                       len(self.parameters))
        level = 2 if jacobians else 0
        kernel = self._kernel(kernel, "point")
        parts: dict[str, FloatArray | None] = {}
        for name, function, rows in (("f", self.equations.f, n), ("h", self.equations.h, ny)):
            if name not in which:
                parts[name] = np.zeros(rows)
                continue
            reg = self._registers(name, function, x, u, t, theta, konst, level, kernel)
            parts[name] = reg[function.tape.roots[0]]
            if jacobians:
                parts[f"{name}x"] = function.jx.dense(reg, (rows, n))
                parts[f"{name}u"] = function.ju.dense(reg, (rows, m))
                parts[f"{name}p"] = function.jp.dense(reg, (rows, k))
        return Point(**parts)  # type: ignore[arg-type]

    def simulate(self, theta: FloatArray, konst: FloatArray, t: FloatArray, u: FloatArray,
                 x0: FloatArray, substeps: int, zoh: bool, gain: FloatArray, z: FloatArray,
                 pcol: IntArray, xcol: IntArray, q: int, kernel: str = "compiled"
                 ) -> Simulation:
        """A record integrated (see :func:`~hp115id.model.kernels.simulate_kernel`)."""
        n, ny = len(self.states), len(self.outputs)
        if self._kernel(kernel, "simulate") == "reference":
            def at(x: FloatArray, uu: FloatArray, tt: float, which: str, jac: bool) -> Point:
                return self.point(x, uu, tt, theta, konst, jac, which, "reference")

            return integrate(at, n, t, u, x0, substeps, zoh, gain, z, pcol, xcol, q, ny)
        from hp115id.model.kernels import ready, simulate_kernel

        ready()
        count = len(t)
        Y, dY, X = np.empty((count, ny)), np.empty((count, ny, q)), np.empty((count, n))
        status = np.zeros(3, dtype=np.int64)
        c = kernel_array
        (pf, tf), (ph, th) = self._f_args, self._h_args
        simulate_kernel(pf, tf, ph, th, n, len(self.inputs), c(theta), c(konst),
                        c(t), c(u.reshape(count, -1)), c(x0), int(substeps), bool(zoh),
                        c(gain.reshape(-1, ny)), c(z.reshape(count, ny)), c(pcol, np.int64),
                        c(xcol, np.int64), int(q), Y, dY, X, status)
        return Simulation(Y, dY, X, status)

    # ------------------------------------------------------------------ filters
    def ekf(self, theta: FloatArray, konst: FloatArray, free: IntArray, t: FloatArray,
            u: FloatArray, z: FloatArray, substeps: int, zoh: bool, xa0: FloatArray,
            P0: FloatArray, Qd: FloatArray, R: FloatArray, kernel: str = "compiled"
            ) -> FilterPass:
        """The augmented-state EKF over a record (:func:`~hp115id.model.kernels.
        ekf_kernel`, or its numpy reference)."""
        if self._kernel(kernel, "ekf") == "reference":
            return super().ekf(theta, konst, free, t, u, z, substeps, zoh, xa0, P0, Qd, R)
        from hp115id.model.kernels import ekf_kernel, ready

        ready("ekf")
        count, na = len(t), len(xa0)
        ny = z.shape[1]
        xs, variances = np.empty((count, na)), np.empty((count, na))
        innovations, P_last = np.empty((count, ny)), np.empty((na, na))
        status = np.zeros(3, dtype=np.int64)
        c = kernel_array
        (pf, tf), (ph, th) = self._f_args, self._h_args
        ekf_kernel(pf, tf, ph, th, len(self.states), len(self.inputs), c(theta),
                   c(konst), c(free, np.int64), c(t), c(u.reshape(count, -1)),
                   c(z), int(substeps), bool(zoh), c(xa0), c(P0), c(Qd), c(R), xs,
                   variances, innovations, P_last, status)
        return FilterPass(xs, variances, innovations, P_last, status)

    def propagate_points(self, theta: FloatArray, konst: FloatArray, free: IntArray,
                         sigmas: FloatArray, u0: FloatArray, u1: FloatArray, t0: float,
                         t1: float, substeps: int, zoh: bool, kernel: str = "compiled"
                         ) -> tuple[FloatArray, IntArray]:
        """Augmented points over one interval, compiled unless ``kernel="reference"``."""
        if self._kernel(kernel, "ukf") == "reference":
            return super().propagate_points(theta, konst, free, sigmas, u0, u1, t0, t1,
                                            substeps, zoh)
        from hp115id.model.kernels import propagate_points_kernel, ready

        ready("points")
        out = np.empty_like(sigmas, dtype=float)
        status = np.zeros(3, dtype=np.int64)
        c = kernel_array
        pf, tf = self._f_args
        propagate_points_kernel(pf, tf, len(self.states), len(self.inputs), c(theta),
                                c(konst), c(free, np.int64), c(sigmas), c(u0), c(u1),
                                float(t0), float(t1), int(substeps), bool(zoh), out, status)
        return out, status

    def measure_points(self, theta: FloatArray, konst: FloatArray, free: IntArray,
                       sigmas: FloatArray, u: FloatArray, t: float, kernel: str = "compiled"
                       ) -> tuple[FloatArray, IntArray]:
        """The augmented points' outputs, compiled unless ``kernel="reference"``."""
        if self._kernel(kernel, "ukf") == "reference":
            return super().measure_points(theta, konst, free, sigmas, u, t)
        from hp115id.model.kernels import measure_points_kernel, ready

        ready("points")
        out = np.empty((len(sigmas), len(self.outputs)))
        status = np.zeros(3, dtype=np.int64)
        c = kernel_array
        ph, th = self._h_args
        measure_points_kernel(ph, th, len(self.states), len(self.inputs), c(theta),
                              c(konst), c(free, np.int64), c(sigmas), c(u), float(t), out,
                              status)
        return out, status

    def describe_failure(self, status: IntArray) -> str:
        """What a failed simulation's ``status`` means, naming the equation."""
        code, _, index = (int(v) for v in status)
        if code == 1:
            return (f"model {self.name}: equations.{self.states[index]} "
                    f"({self.equations.equation_text[index]!r})")
        return (f"model {self.name}: outputs.{self.outputs[index]} "
                f"({self.equations.output_text[index]!r})")
