"""A tape compiled to machine code (LLVM, through llvmlite, which numba is built on).

The compiled kernels (:mod:`hp115id.model.kernels`) run a model's tape as straight-line
machine code: :func:`compile_tape` writes each segment of the tape (the prologue, the values,
the Jacobians in the states and parameters, the Jacobians in the inputs: the ranges the
kernels run) as a function ``void segment(double *registers)`` and compiles it, a few tens of
milliseconds for each model. The kernels call a segment through :func:`call_native` (a numba
intrinsic: an indirect call of an address they receive as data, the program's header), so
they are compiled once for every model and stay in numba's cache. An interpreter of the tape
in the kernels (a branch on each op code) cost about 2.5 ns an instruction, three to five
times the machine code, and a third of the kernels' compilation; a kernel specialised to each
model would cost numba seconds to compile for every model.

The functions do exactly the operations of the numpy reference
(:func:`hp115id.model.graph.run_tape`) in its order, with its answers to the edge cases
(``asin`` outside [-1, 1], ``sqrt`` and ``log`` of negatives, ``min``/``max`` of a NaN,
``where`` of a NaN), and call the C library's functions (as numba's ``math`` does); the tests
compare the two at every operation's domain edges.

An address is valid only in the process that compiled it: a program with addresses is never
written anywhere, and :class:`hp115id.model.backend.ExpressionBackend` compiles its tapes
again when it is unpickled; where llvmlite cannot compile them the model warns once and runs
the reference.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types
from numba.extending import intrinsic

#: Segments of a tape, as the kernels run them: [0, prologue), [prologue, stops[0]),
#: [stops[0], stops[1]), [stops[1], stops[2]).
SEGMENTS = 4
#: LLVM's code generation level for the segments. They are straight-line code already in
#: their final form (no IR passes run), so level 1 runs them as fast as 2 (the coupled HP 115
#: model's simulation with sensitivities, 6001 samples: 75.3-75.6 ms at 1, 75.8-77.9 ms at
#: 2, 81.5-82.0 ms at 0) and generates them in 0.24 s instead of 0.56 s (its coupling-study
#: form: about 170 defines).
CODEGEN_OPT = 1
_BINARY = {"add": "fadd", "sub": "fsub", "mul": "fmul", "div": "fdiv"}
_COMPARE = {"<": "olt", "<=": "ole", ">": "ogt", ">=": "oge", "==": "oeq", "!=": "une"}
_INTRINSIC = {"abs": "llvm.fabs.f64", "sqrt": "llvm.sqrt.f64"}
#: the C library's functions the IR calls: directly, or (asin, acos, log) inside the
#: reference's domain test
_GUARDED = ("asin", "acos", "log")
_LIBM_UNARY = ("sin", "cos", "tan", "atan", "exp", "tanh", *_GUARDED)
_LIBM_BINARY = ("atan2", "pow")


class NativeUnavailable(RuntimeError):
    """llvmlite cannot compile a tape on this machine (the reason is the message)."""


def _call_native(typingctx: Any, address: Any, registers: Any) -> Any:  # pragma: no cover
    """Call the compiled segment at ``address`` (int64) on the register file (a float64
    array): what :func:`compile_tape` made, inside a numba kernel."""
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        from llvmlite import ir

        array = context.make_array(signature.args[1])(context, builder, args[1])
        function_type = ir.FunctionType(ir.VoidType(), [array.data.type])
        target = builder.inttoptr(args[0], function_type.as_pointer())
        builder.call(target, [array.data])
        return context.get_dummy_value()

    return types.void(address, registers), codegen


#: ``call_native(address, registers)`` in a numba kernel (typed ``Any``: the intrinsic's
#: call signature is numba's typing context first, which the kernels never pass).
call_native: Any = intrinsic(_call_native)


def _literal(value: float) -> str:
    """A double as LLVM writes it exactly (its bits in hexadecimal)."""
    bits = struct.unpack("<Q", struct.pack("<d", float(value)))[0]
    return f"0x{bits:016X}"


class _Segment:
    """The LLVM IR of one segment: SSA values for what it computes, loads (each once) for
    the registers it reads, the numbers as literals."""

    def __init__(self, tape: Any, start: int, stop: int, name: str) -> None:
        self.tape, self.start, self.stop, self.name = tape, start, stop, name
        self.lines: list[str] = []
        self.values: dict[int, str] = {}
        self.counter = 0

    def _fresh(self) -> str:
        self.counter += 1
        return f"%t{self.counter}"

    def _emit(self, text: str) -> str:
        name = self._fresh()
        self.lines.append(f"  {name} = {text}")
        return name

    def operand(self, register: int) -> str:
        found = self.values.get(register)
        if found is not None:
            return found
        tape = self.tape
        if tape.n_leaves <= register < tape.first:
            return _literal(tape.numbers[register - tape.n_leaves])
        pointer = self._emit(f"getelementptr inbounds double, ptr %reg, i64 {register}")
        value = self._emit(f"load double, ptr {pointer}, align 8")
        self.values[register] = value
        return value

    def _select(self, condition: str, a: str, b: str) -> str:
        return self._emit(f"select i1 {condition}, double {a}, double {b}")

    def _compare(self, kind: str, a: str, b: str) -> str:
        return self._emit(f"fcmp {kind} double {a}, {b}")

    def _call(self, function: str, *args: str) -> str:
        listed = ", ".join(f"double {a}" for a in args)
        return self._emit(f"call double @{function}({listed})")

    def instruction(self, op: str, x: str, y: str, z: str) -> str:
        """The IR of one instruction on operands ``x, y, z`` (as the numpy reference does it)."""
        nan, one = _literal(math.nan), _literal(1.0)
        if op in _BINARY:
            return self._emit(f"{_BINARY[op]} double {x}, {y}")
        if op == "neg":
            return self._emit(f"fneg double {x}")
        if op == "square":
            return self._emit(f"fmul double {x}, {x}")
        if op == "abs":
            return self._call(_INTRINSIC[op], x)
        if op in _LIBM_UNARY and op not in _GUARDED:
            return self._call(f"hp115id_{op}", x)
        if op in _LIBM_BINARY:
            return self._call(f"hp115id_{op}", x, y)
        if op in ("asin", "acos"):
            inside = self._emit("and i1 " + self._compare("oge", x, _literal(-1.0)) + ", "
                                + self._compare("ole", x, one))
            return self._select(inside, self._call(f"hp115id_{op}", x), nan)
        if op == "sqrt":
            return self._select(self._compare("oge", x, _literal(0.0)),
                                self._call(_INTRINSIC["sqrt"], x), nan)
        if op == "log":
            negative = self._select(self._compare("oeq", x, _literal(0.0)),
                                    _literal(-math.inf), nan)
            return self._select(self._compare("ogt", x, _literal(0.0)),
                                self._call("hp115id_log", x), negative)
        if op == "sign":
            below = self._select(self._compare("olt", x, _literal(0.0)), _literal(-1.0), x)
            return self._select(self._compare("ogt", x, _literal(0.0)), one, below)
        if op in ("min", "max"):
            keep, other = ("ole", "olt") if op == "min" else ("oge", "ogt")
            second = self._select(self._compare(other, y, x), y, nan)
            return self._select(self._compare(keep, x, y), x, second)
        if op == "where":
            return self._select(self._compare("une", x, _literal(0.0)), y, z)
        if op in _COMPARE:
            return self._select(self._compare(_COMPARE[op], x, y), one, _literal(0.0))
        raise AssertionError(f"no native form for {op}")

    def text(self) -> str:
        from hp115id.model.graph import OPS, UNARY_OPS

        tape = self.tape
        for j in range(self.start, self.stop):
            op = OPS[int(tape.op[j])]
            x = self.operand(int(tape.a[j]))
            y = self.operand(int(tape.b[j])) if op not in UNARY_OPS else ""
            z = self.operand(int(tape.c[j])) if op == "where" else ""
            value = self.instruction(op, x, y, z)
            register = tape.first + j
            self.values[register] = value
            pointer = self._emit(f"getelementptr inbounds double, ptr %reg, i64 {register}")
            self.lines.append(f"  store double {value}, ptr {pointer}, align 8")
        body = "\n".join(self.lines)
        return (f"define void @{self.name}(ptr noalias nocapture %reg) nounwind {{\n"
                f"entry:\n{body}\n  ret void\n}}\n")


def tape_ir(tape: Any) -> str:
    """The LLVM IR module of a tape's :data:`SEGMENTS` segments (``segment0`` ..)."""
    bounds = (0, tape.prologue, *tape.stops)
    declarations = [f"declare double @{f}(double)" for f in
                    (*_INTRINSIC.values(), *(f"hp115id_{g}" for g in _LIBM_UNARY))]
    declarations += [f"declare double @hp115id_{g}(double, double)" for g in _LIBM_BINARY]
    functions = [_Segment(tape, bounds[s], bounds[s + 1], f"segment{s}").text()
                 for s in range(SEGMENTS)]
    return "\n".join(declarations) + "\n\n" + "\n".join(functions)


@dataclass
class NativeTape:
    """A tape's segments in machine code: ``addresses`` (:data:`SEGMENTS`,) int64, valid while
    this object (which holds the LLVM engine) lives, in this process."""

    addresses: np.ndarray
    engine: Any


def _libm_symbols(llvm: Any) -> None:
    """The C library's functions under the names the IR calls (the ones numba's ``math``
    functions call too, so the compiled segments and numba agree)."""
    library = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    for name in (*_LIBM_UNARY, *_LIBM_BINARY):
        address = ctypes.cast(getattr(library, name), ctypes.c_void_p).value
        llvm.add_symbol(f"hp115id_{name}", address)


def compile_tape(tape: Any) -> NativeTape:
    """The tape compiled (see the module docstring); :class:`NativeUnavailable` where
    llvmlite cannot (no native target, no C library, LLVM refusing the module). A fault in
    writing the IR is not caught: it is a bug here, not the machine's."""
    return _compile_ir(tape_ir(tape))


@functools.lru_cache(maxsize=64)
def _compile_ir(text: str) -> NativeTape:
    """:func:`compile_tape` of a tape's IR, once per process for each text: a pipeline stage
    builds the same model several times (the coupling study and the model fits, 16 tapes
    compiled of 5 different ones, 0.1 s each). Forked workers inherit the cache with the
    machine code it points to (the addresses stay valid there)."""
    try:
        import llvmlite.binding as llvm

        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        _libm_symbols(llvm)
        module = llvm.parse_assembly(text)
        module.verify()
        target = llvm.Target.from_default_triple()
        machine = target.create_target_machine(cpu=llvm.get_host_cpu_name(),
                                               features=llvm.get_host_cpu_features().flatten(),
                                               opt=CODEGEN_OPT)
        engine = llvm.create_mcjit_compiler(module, machine)
        engine.finalize_object()
        addresses = np.array([engine.get_function_address(f"segment{s}")
                              for s in range(SEGMENTS)], dtype=np.int64)
    except (ImportError, OSError, RuntimeError, AttributeError) as exc:
        raise NativeUnavailable(f"{type(exc).__name__}: {exc}") from exc
    addresses.flags.writeable = False  # shared by every caller of the cache
    return NativeTape(addresses, engine)
