"""Expressions as one shared graph, their exact derivatives, and the tape the kernels run.

A model's state and output equations (and the ``define``\\ s they use) become nodes of one
:class:`Graph`: every distinct subexpression is stored once (hash-consing), so a define used
in five equations is computed once, and a derivative that repeats a subexpression of the
equation (``d tanh(a)/da = 1 - tanh(a)**2``) reuses it. Constants and numbers are folded and
``x*1``, ``x+0``, ``x*0`` simplified as nodes are made.

Derivatives are symbolic, by the chain rule on this graph (:meth:`Graph.derivative`): exact,
and sparse (a derivative that is zero is the number 0 and never computed). The non-smooth
functions take the derivative of the branch they are on: ``d|a| = sign(a) da``, ``d sign(a) =
0``, ``d min(a, b) = where(a <= b, da, db)``, ``d where(c, a, b) = where(c, da, db)``, a
comparison's derivative is 0.

:meth:`Graph.tape` orders the nodes that some roots need into a :class:`Tape`: flat integer
arrays that :mod:`hp115id.model.native` compiles to machine code for the kernels of
:mod:`hp115id.model.kernels`, and :func:`run_tape` interprets in numpy (the reference).
The roots come in groups, and the tape is laid out group by group, so running
its first ``stops[0]`` instructions gives the first group (the equations) without their
Jacobians.

Why our own differentiation, not sympy, CasADi or JAX: the kernels that integrate the
equations with their sensitivities and run the Kalman filters are numba loops, and neither a
CasADi nor a JAX function can be called from them; sympy would add its import time and its
``lambdify`` turns expressions into source code for ``exec``. The chain rule for the
seventeen functions of the language is a few lines each, and the tests check every rule
against complex-step differences and sympy's own derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Leaf kinds, in the order their registers are laid out: states, inputs, parameters,
#: constants, time.
LEAVES = ("x", "u", "p", "k", "t")
#: Instruction op codes (the kernels' numbering; do not reorder).
OPS = ("add", "sub", "mul", "div", "neg", "square", "pow", "sin", "cos", "tan", "asin",
       "acos", "atan", "atan2", "sqrt", "exp", "log", "tanh", "abs", "sign", "min", "max",
       "where", "<", "<=", ">", ">=", "==", "!=")
OPCODE = {name: i for i, name in enumerate(OPS)}
_COMMUTATIVE = {"add", "mul", "min", "max", "==", "!="}
_UNARY_FLOAT: dict[str, Callable[[float], float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
    "atan": math.atan, "sqrt": math.sqrt, "exp": math.exp, "log": math.log,
    "tanh": math.tanh, "abs": abs, "sign": lambda v: float(np.sign(v)),
    "neg": lambda v: -v, "square": lambda v: v * v,
}
#: The ops of one operand (the others take two, ``where`` three).
UNARY_OPS = frozenset(_UNARY_FLOAT)
_BINARY_FLOAT: dict[str, Callable[[float, float], float]] = {
    "add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
    "div": lambda a, b: a / b, "pow": lambda a, b: a**b, "atan2": math.atan2,
    "min": min, "max": max,
    "<": lambda a, b: float(a < b), "<=": lambda a, b: float(a <= b),
    ">": lambda a, b: float(a > b), ">=": lambda a, b: float(a >= b),
    "==": lambda a, b: float(a == b), "!=": lambda a, b: float(a != b),
}


@dataclass(frozen=True)
class Tape:
    """Instructions over a register file.

    Registers ``0 .. n_leaves - 1`` hold the leaves (states, inputs, parameters, constants,
    time, in :data:`LEAVES` order), the next ``len(numbers)`` the numbers, then one register
    per instruction: instruction ``i`` computes ``op[i]`` of registers ``a[i], b[i], c[i]``
    into register ``first + i``. The first ``prologue`` instructions depend on the parameters
    and constants only (not on the states, inputs or time): a simulation computes them once.
    ``stops[g]`` instructions compute every root of groups ``0..g``; ``roots[g]`` are the
    registers of group ``g``'s roots.
    """

    op: IntArray
    a: IntArray
    b: IntArray
    c: IntArray
    numbers: FloatArray
    n_leaves: int
    stops: tuple[int, ...]
    roots: tuple[IntArray, ...]
    prologue: int = 0

    @property
    def first(self) -> int:
        """The register of the first instruction's result."""
        return self.n_leaves + len(self.numbers)

    @property
    def size(self) -> int:
        """Registers needed."""
        return self.first + len(self.op)


class Graph:
    """A hash-consed expression graph over the leaves of one model.

    Parameters
    ----------
    sizes : mapping
        Number of leaves of each kind of :data:`LEAVES` (``{"x": 4, "u": 2, ...}``).
    """

    def __init__(self, sizes: Mapping[str, int]) -> None:
        self.sizes = {kind: int(sizes.get(kind, 0)) for kind in LEAVES}
        self.sizes["t"] = 1
        self.nodes: list[tuple[str, tuple[int, ...], float]] = []
        self._index: dict[tuple[str, tuple[int, ...], float], int] = {}
        self._derivatives: dict[tuple[int, int], int] = {}

    # ------------------------------------------------------------------ making nodes
    def _node(self, op: str, args: tuple[int, ...] = (), value: float = 0.0) -> int:
        key = (op, args, value)
        found = self._index.get(key)
        if found is not None:
            return found
        self.nodes.append(key)
        self._index[key] = len(self.nodes) - 1
        return len(self.nodes) - 1

    def leaf(self, kind: str, index: int) -> int:
        """The node of leaf ``index`` of ``kind`` (``"x"``, ``"u"``, ``"p"``, ``"k"``,
        ``"t"``)."""
        if kind not in LEAVES or not 0 <= index < self.sizes[kind]:
            raise ValueError(f"no leaf {kind}[{index}]")
        return self._node(kind, (), float(index))

    def number(self, value: float) -> int:
        """The node of a number (``-0.0`` is 0)."""
        return self._node("num", (), float(value) + 0.0)

    def value_of(self, node: int) -> float | None:
        """The number a node is, or None."""
        op, _, value = self.nodes[node]
        return value if op == "num" else None

    def op(self, name: str, *args: int) -> int:
        """The node of ``name`` applied to ``args``, simplified: numbers folded (unless the
        result is not finite: ``1/0`` stays an instruction and is caught where it is
        evaluated), identities removed."""
        values = [self.value_of(a) for a in args]
        if all(v is not None for v in values) and name != "where":
            folded = _fold(name, [float(v) for v in values if v is not None])
            if folded is not None:
                return self.number(folded)
        simpler = self._simplified(name, args, values)
        if simpler is not None:
            return simpler
        if name in _COMMUTATIVE:
            args = tuple(sorted(args))
        return self._node(name, tuple(args))

    def _simplified(self, name: str, args: Sequence[int], values: Sequence[float | None]
                    ) -> int | None:
        a = args[0]
        va = values[0]
        b = args[1] if len(args) > 1 else -1
        vb = values[1] if len(values) > 1 else None
        if name == "add":
            return b if va == 0 else a if vb == 0 else None
        if name == "sub":
            if vb == 0:
                return a
            if va == 0:
                return self.op("neg", b)
            return self.number(0.0) if a == b else None
        if name == "mul":
            if va == 0 or vb == 0:
                return self.number(0.0)
            if va == 1 or vb == 1:
                return b if va == 1 else a
            if va == -1 or vb == -1:
                return self.op("neg", b if va == -1 else a)
            return None
        if name == "div":
            if vb == 1:
                return a
            return self.number(0.0) if va == 0 else None
        if name == "neg":
            inner_op, inner_args, _ = self.nodes[a]
            return inner_args[0] if inner_op == "neg" else None
        if name == "pow":
            if vb == 1:
                return a
            if vb == 0:
                return self.number(1.0)
            return self.op("square", a) if vb == 2 else None
        if name == "where":
            if va is not None:
                return args[1] if va != 0 else args[2]
            return args[1] if args[1] == args[2] else None
        return None

    # ------------------------------------------------------------------ derivatives
    def derivative(self, node: int, leaf: int) -> int:
        """The node of ``d node / d leaf`` (``leaf`` a leaf node)."""
        key = (node, leaf)
        found = self._derivatives.get(key)
        if found is not None:
            return found
        # iterative post-order: derivatives of the arguments first (deep graphs never
        # recurse in Python)
        stack = [node]
        while stack:
            top = stack[-1]
            if (top, leaf) in self._derivatives:
                stack.pop()
                continue
            pending = [a for a in self.nodes[top][1] if (a, leaf) not in self._derivatives]
            if pending:
                stack.extend(pending)
                continue
            stack.pop()
            self._derivatives[(top, leaf)] = self._rule(top, leaf)
        return self._derivatives[key]

    def _rule(self, node: int, leaf: int) -> int:
        op, args, _ = self.nodes[node]
        if op in LEAVES or op == "num":
            return self.number(1.0 if node == leaf else 0.0)
        d = [self._derivatives[(a, leaf)] for a in args]
        if all(self.value_of(di) == 0 for di in d):
            return self.number(0.0)
        o = self.op
        a = args[0]
        b = args[1] if len(args) > 1 else -1
        if op in ("add", "sub"):
            return o(op, d[0], d[1])
        if op == "mul":
            return o("add", o("mul", d[0], b), o("mul", a, d[1]))
        if op == "div":  # (da - (a/b) db) / b
            return o("div", o("sub", d[0], o("mul", node, d[1])), b)
        if op == "neg":
            return o("neg", d[0])
        if op == "square":
            return o("mul", o("mul", self.number(2.0), a), d[0])
        if op == "pow":
            return self._power_rule(node, a, b, d)
        if op in ("min", "max", "where", *OPS[OPS.index("<"):]):
            return self._branch_rule(op, args, d)
        return o("mul", self._unary_slope(op, node, a, b, d), d[0] if op != "atan2" else
                 self.number(1.0))

    def _power_rule(self, node: int, a: int, b: int, d: Sequence[int]) -> int:
        o = self.op
        exponent = self.value_of(b)
        if exponent is not None:  # c a**(c-1) da
            return o("mul", o("mul", self.number(exponent),
                              o("pow", a, self.number(exponent - 1.0))), d[0])
        # a**b (db log a + b da / a)
        return o("mul", node, o("add", o("mul", d[1], o("log", a)),
                                o("div", o("mul", b, d[0]), a)))

    def _branch_rule(self, op: str, args: Sequence[int], d: Sequence[int]) -> int:
        o = self.op
        if op == "min":
            return o("where", o("<=", args[0], args[1]), d[0], d[1])
        if op == "max":
            return o("where", o(">=", args[0], args[1]), d[0], d[1])
        if op == "where":
            return o("where", args[0], d[1], d[2])
        return self.number(0.0)  # a comparison

    def _unary_slope(self, op: str, node: int, a: int, b: int, d: Sequence[int]) -> int:
        """``d op(a) / da`` (for atan2, the whole derivative)."""
        o, one = self.op, self.number(1.0)
        if op == "sin":
            return o("cos", a)
        if op == "cos":
            return o("neg", o("sin", a))
        if op == "tan":
            return o("add", one, o("square", node))
        if op in ("asin", "acos"):
            slope = o("div", one, o("sqrt", o("sub", one, o("square", a))))
            return slope if op == "asin" else o("neg", slope)
        if op == "atan":
            return o("div", one, o("add", one, o("square", a)))
        if op == "atan2":  # atan2(y, x): (x dy - y dx) / (x^2 + y^2)
            return o("div", o("sub", o("mul", b, d[0]), o("mul", a, d[1])),
                     o("add", o("square", a), o("square", b)))
        if op == "sqrt":
            return o("div", self.number(0.5), node)
        if op == "exp":
            return node
        if op == "log":
            return o("div", one, a)
        if op == "tanh":
            return o("sub", one, o("square", node))
        if op == "abs":
            return o("sign", a)
        if op == "sign":
            return self.number(0.0)
        raise AssertionError(f"no derivative rule for {op}")

    # ------------------------------------------------------------------ the tape
    def _varying(self) -> list[bool]:
        """For each node, whether it depends on a state, an input or the time."""
        varying: list[bool] = []
        for op, args, _ in self.nodes:  # creation order is topological
            varying.append(op in ("x", "u", "t") or any(varying[a] for a in args))
        return varying

    def tape(self, groups: Sequence[Sequence[int]]) -> Tape:
        """The instructions computing ``groups`` of root nodes: first every instruction that
        depends on the parameters and constants only (the prologue), then group by group."""
        varying = self._varying()
        everything = self._needed([r for g in groups for r in g], set())
        order = sorted(i for i in everything if not varying[i])
        prologue = len(order)
        done: set[int] = set(order)
        stops: list[int] = []
        for group in groups:
            needed = self._needed(group, done)
            order.extend(sorted(needed))
            done |= needed
            stops.append(len(order))
        leaf_base = {}
        position = 0
        for kind in LEAVES:
            leaf_base[kind] = position
            position += self.sizes[kind]
        n_leaves = position
        numbers = sorted({i for i, (op, _, _) in enumerate(self.nodes) if op == "num"})
        register: dict[int, int] = {}
        for i, (op, _, value) in enumerate(self.nodes):
            if op in LEAVES:
                register[i] = leaf_base[op] + int(value)
        for j, i in enumerate(numbers):
            register[i] = n_leaves + j
        first = n_leaves + len(numbers)
        for j, i in enumerate(order):
            register[i] = first + j
        ops = np.zeros(len(order), dtype=np.int64)
        regs = np.zeros((3, len(order)), dtype=np.int64)
        for j, i in enumerate(order):
            op, args, _ = self.nodes[i]
            ops[j] = OPCODE[op]
            for slot, arg in enumerate(args):
                regs[slot, j] = register[arg]
        roots = tuple(np.array([register[r] for r in group], dtype=np.int64)
                      for group in groups)
        values = np.array([self.nodes[i][2] for i in numbers], dtype=float)
        return Tape(ops, regs[0].copy(), regs[1].copy(), regs[2].copy(), values, n_leaves,
                    tuple(stops), roots, prologue)

    def _needed(self, roots: Sequence[int], done: set[int]) -> set[int]:
        """Instruction nodes the roots depend on that are not in ``done``."""
        needed: set[int] = set()
        stack = list(roots)
        while stack:
            i = stack.pop()
            if i in needed or i in done:
                continue
            op, args, _ = self.nodes[i]
            if op in LEAVES or op == "num":
                continue
            needed.add(i)
            stack.extend(args)
        return needed

    def __len__(self) -> int:
        return len(self.nodes)


def _fold(name: str, values: Sequence[float]) -> float | None:
    """A function of numbers, or None when it is not a finite number (left to run time)."""
    try:
        if name in _UNARY_FLOAT:
            result = float(_UNARY_FLOAT[name](values[0]))
        else:
            result = float(_BINARY_FLOAT[name](values[0], values[1]))
    except (ValueError, ZeroDivisionError, OverflowError, TypeError):
        return None
    return result if math.isfinite(result) else None


# ---------------------------------------------------------------------- numpy reference
_NUMPY_UNARY: dict[str, Callable[[FloatArray], FloatArray]] = {
    "neg": np.negative, "square": np.square, "sin": np.sin, "cos": np.cos, "tan": np.tan,
    "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "sqrt": np.sqrt, "exp": np.exp,
    "log": np.log, "tanh": np.tanh, "abs": np.abs, "sign": np.sign,
}
_NUMPY_BINARY: dict[str, Callable[[FloatArray, FloatArray], FloatArray]] = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
    "pow": np.power, "atan2": np.arctan2, "min": np.minimum, "max": np.maximum,
    "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
    "==": np.equal, "!=": np.not_equal,
}


def run_tape(tape: Tape, leaves: FloatArray, stop: int | None = None) -> FloatArray:
    """The registers (size, ...) after the first ``stop`` instructions (default all), in
    numpy: ``leaves`` (n_leaves, ...) may carry trailing batch dimensions. The reference
    of the tape's machine code (:mod:`hp115id.model.native`)."""
    leaves = np.asarray(leaves, dtype=float)
    shape = leaves.shape[1:]
    reg = np.empty((tape.size, *shape))
    reg[:tape.n_leaves] = leaves
    reg[tape.n_leaves:tape.first] = tape.numbers.reshape(-1, *([1] * len(shape)))
    count = len(tape.op) if stop is None else stop
    with np.errstate(all="ignore"):
        for j in range(count):
            op = OPS[tape.op[j]]
            a = reg[tape.a[j]]
            if op in _NUMPY_UNARY:
                reg[tape.first + j] = _NUMPY_UNARY[op](a)
            elif op == "where":
                reg[tape.first + j] = np.where(a != 0, reg[tape.b[j]], reg[tape.c[j]])
            else:
                reg[tape.first + j] = _NUMPY_BINARY[op](a, reg[tape.b[j]])
    return reg
