"""From a model section to its equations on the graph: names resolved, every error named by
model, key and column, the Jacobians taken and the tapes laid out.

Names in the equations are, in this order of lookup: states, inputs, constants (with the
predefined ``pi`` and ``g0``), defines, and otherwise parameters (in order of first use:
defines, then equations in state order, then outputs). A define may use only the defines
before it. A name that is not in ``start`` and differs by little from a state, input,
constant or define (``qbr`` for ``qbar``, not ``CL0`` for ``CL``, which extends it) is taken
for a typo and refused; give it a start value to make it a parameter.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.model.evaluate import operation, walk
from hp115id.model.expressions import FUNCTIONS, RECORD_FUNCTIONS, Node, located, nearest, parse
from hp115id.model.graph import Graph, Tape
from hp115id.model.spec import NonlinearModelSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Constants every model has (each may be redefined in ``constants``).
PREDEFINED: dict[str, float] = {"pi": math.pi, "g0": 9.80665}
#: Largest graph a model may make (nodes, derivatives included).
MAX_NODES = 2_000_000
#: Length of a program's header (:meth:`TapeFunction.program`).
HEADER = 16
#: Where in a program's header the addresses of its compiled segments start
#: (:mod:`hp115id.model.native`; the kernels run only programs that have them), one per
#: segment to the header's end.
NATIVE_AT = 12


@dataclass(frozen=True)
class Jacobian:
    """The nonzero entries of one Jacobian: ``rows``, ``cols`` and the tape registers that
    hold them."""

    rows: IntArray
    cols: IntArray
    regs: IntArray

    def dense(self, registers: FloatArray, shape: tuple[int, int]) -> FloatArray:
        """The Jacobian as a dense array from a register file (size,) or (size, P)."""
        tail = registers.shape[1:]
        out = np.zeros((*shape, *tail))
        if len(self.rows):
            np.add.at(out, (self.rows, self.cols), registers[self.regs])
        return out


@dataclass(frozen=True)
class TapeFunction:
    """One vector function (the state equations or the outputs) on a tape: its values are
    the registers ``roots`` after ``tape.stops[0]`` instructions, its Jacobians in the states
    and parameters after ``stops[1]``, in the inputs after ``stops[2]``; the first
    ``tape.prologue`` of them depend on the parameters and constants only."""

    tape: Tape
    jx: Jacobian
    jp: Jacobian
    ju: Jacobian

    def template(self) -> FloatArray:
        """A register file with the numbers in place."""
        reg = np.zeros(self.tape.size)
        reg[self.tape.n_leaves:self.tape.first] = self.tape.numbers
        return reg

    def program(self, native: IntArray) -> IntArray:
        """The function as one integer array, what the compiled kernels take
        (:mod:`hp115id.model.kernels`, which names its layout): a header of counts, offsets
        and ``native``, the addresses of the tape's segments in machine code
        (:func:`hp115id.model.native.compile_tape`, valid in this process only: the kernels
        run nothing else), then the roots' registers and the Jacobians' entries. One array,
        not sixteen: numba counts references to every array a call passes, and that, not
        the arithmetic, was most of a call's cost."""
        native = np.asarray(native, dtype=np.int64)
        if native.shape != (HEADER - NATIVE_AT,) or not np.all(native != 0):
            raise ValueError(f"a program needs the addresses of its {HEADER - NATIVE_AT} "
                             f"compiled segments, not {native!r}")
        t = self.tape
        roots = t.roots[0]
        header = np.zeros(HEADER, dtype=np.int64)
        body = [roots, self.jx.rows, self.jx.cols, self.jx.regs, self.jp.rows, self.jp.cols,
                self.jp.regs]
        header[:8] = (len(t.op), t.first, t.prologue, t.stops[0], t.stops[1], len(roots),
                      len(self.jx.rows), len(self.jp.rows))
        header[8] = HEADER                                  # the roots
        header[9] = header[8] + len(roots)                  # jx rows, cols, regs
        header[10] = header[9] + 3 * len(self.jx.rows)      # jp rows, cols, regs
        header[NATIVE_AT:] = native
        return np.concatenate([header, *(np.asarray(b, dtype=np.int64) for b in body)])

    def kernel_args(self, native: IntArray) -> tuple[IntArray, FloatArray]:
        """``(program, template)``: what the compiled kernels take."""
        return self.program(native), self.template()


@dataclass(frozen=True)
class Expression:
    """A parsed expression and where it was written (for messages)."""

    node: Node
    text: str
    where: str


@dataclass(frozen=True)
class Equations:
    """A nonlinear model's equations, compiled.

    Attributes
    ----------
    name : str
        The model's name (in messages).
    states, inputs, outputs, parameters, constants : tuple of str
        Names in order (``constants`` includes the predefined ones).
    constant_expressions : tuple of (str, Expression)
        The constants the section defines, by name, in order.
    initial : dict
        State -> its initial-value expression.
    f, h : TapeFunction
        The state equations and the outputs with their Jacobians.
    equation_text, output_text : tuple of str
        What the file wrote, for messages.
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[str, ...]
    constants: tuple[str, ...]
    constant_expressions: tuple[tuple[str, Expression], ...]
    initial: dict[str, Expression]
    f: TapeFunction
    h: TapeFunction
    equation_text: tuple[str, ...]
    output_text: tuple[str, ...]
    graph_size: int


def _text(value: object) -> str:
    return value if isinstance(value, str) else repr(value)


def _check_names(spec: NonlinearModelSpec, where: str) -> None:
    """Every declared name an identifier, not a function, declared once."""
    seen: dict[str, str] = {}
    groups = (("state", spec.states), ("input", spec.inputs),
              ("constant", list(spec.constants)), ("define", list(spec.define)))
    for kind, names in groups:
        for name in names:
            if not (name.isidentifier() and name.isascii()):
                raise ParameterError(f"{where}: {kind} name {name!r} is not a plain name "
                                     "(letters, digits and _, not starting with a digit)")
            if name in FUNCTIONS or name in RECORD_FUNCTIONS:
                raise ParameterError(f"{where}: {kind} name {name!r} is a function's name")
            if name in seen and not (kind == "constant" and name in PREDEFINED):
                raise ParameterError(f"{where}: {name!r} is both a {seen[name]} and a {kind}")
            seen[name] = kind
    states = list(spec.states)
    missing = [s for s in states if s not in spec.equations]
    if missing:
        raise ParameterError(f"{where}: state {missing[0]!r} has no equation (add "
                             f"equations.{missing[0]})")
    for key in spec.equations:
        if key not in states:
            raise ParameterError(f"{where}: equations.{key}: {key!r} is not a state"
                                 + nearest(key, states) + f" (states: {states})")
    for key in spec.initial:
        if key not in states:
            raise ParameterError(f"{where}: initial.{key}: {key!r} is not a state"
                                 + nearest(key, states) + f" (states: {states})")


class _Resolver:
    """Turns parsed expressions into graph nodes, collecting the parameters."""

    def __init__(self, spec: NonlinearModelSpec, where: str) -> None:
        self.spec, self.where = spec, where
        self.states, self.inputs = list(spec.states), list(spec.inputs)
        self.constants = list(dict.fromkeys([*PREDEFINED, *spec.constants]))
        self.defines = list(spec.define)
        self.known = {*self.states, *self.inputs, *self.constants, *self.defines}
        self.parameters: list[str] = []
        self.graph: Graph | None = None
        self.define_nodes: dict[str, int] = {}

    def parameter_names(self, expressions: Sequence[tuple[int, Expression]]) -> None:
        """First pass: the parameters, in order of first use; defines used too early and
        likely typos refused. ``expressions`` pairs each with the number of defines it may
        use."""
        for allowed, expr in expressions:
            columns = expr.node.name_columns()
            for name in sorted(columns, key=lambda n: columns[n]):
                if name in self.defines and self.defines.index(name) >= allowed:
                    raise located(expr.where, expr.text, columns[name],
                                  f"define {name!r} is used before it is defined (defines "
                                  "are evaluated in order: move it up)")
                if name in self.known or name in self.parameters:
                    continue
                self._check_typo(name, expr, columns[name])
                self.parameters.append(name)

    def _check_typo(self, name: str, expr: Expression, column: int) -> None:
        if name in self.spec.start:
            return
        close = difflib.get_close_matches(name, sorted(self.known), n=1, cutoff=0.8)
        if close and not name.startswith(close[0]):
            raise located(expr.where, expr.text, column,
                          f"unknown name {name!r} (did you mean {close[0]!r}? if {name!r} is "
                          "a parameter, give it a start value)")

    def node(self, expr: Expression) -> int:
        """Second pass: the graph node of an expression."""
        graph = self.graph
        assert graph is not None

        def leaf(node: Node) -> int:
            if node.kind == "number":
                return graph.number(float(node.value))
            if node.kind == "record":
                raise located(expr.where, expr.text, node.column,
                              f"{node.value}() is allowed only in constants and initial states")
            name = str(node.value)
            for kind, names in (("x", self.states), ("u", self.inputs),
                                ("k", self.constants)):
                if name in names:
                    return graph.leaf(kind, names.index(name))
            if name in self.define_nodes:
                return self.define_nodes[name]
            return graph.leaf("p", self.parameters.index(name))

        def combine(node: Node, args: list[int]) -> int:
            name = operation(node)
            if len(graph) > MAX_NODES:
                raise ParameterError(f"{expr.where}: the model's equations and their "
                                     f"derivatives exceed {MAX_NODES} operations")
            if name == "radians":
                return graph.op("mul", args[0], graph.number(math.pi / 180.0))
            return graph.op(name, *args)

        return int(walk(expr.node, leaf, combine))


def _parsed(spec: NonlinearModelSpec, where: str) -> dict[str, list[Expression]]:
    def one(section: str, key: str, value: object, record: bool = False) -> Expression:
        at = f"{where}, {section}.{key}"
        return Expression(parse(value, at, record_functions=record), _text(value), at)

    return {
        "constants": [one("constants", k, v, True) for k, v in spec.constants.items()],
        "define": [one("define", k, v) for k, v in spec.define.items()],
        "equations": [one("equations", s, spec.equations[s]) for s in spec.states],
        "outputs": [one("outputs", o, v) for o, v in spec.outputs.items()],
        "initial": [one("initial", s, v, True) for s, v in spec.initial.items()],
    }


def _check_constant_names(parsed: dict[str, list[Expression]], spec: NonlinearModelSpec
                          ) -> None:
    """Constants use only constants before them; initial states only constants."""
    known = list(PREDEFINED)
    for name, expr in zip(spec.constants, parsed["constants"], strict=True):
        _only(expr, known, "constants defined above it")
        known.append(name)
    for expr in parsed["initial"]:
        _only(expr, known, "constants (an initial state is a number or an expression of "
              "constants, first(CHANNEL) and mean(CHANNEL))")


def _only(expr: Expression, allowed: Sequence[str], what: str) -> None:
    columns = expr.node.name_columns()
    for name in sorted(columns, key=lambda n: columns[n]):
        if name not in allowed:
            raise located(expr.where, expr.text, columns[name],
                          f"{name!r} is not one of the {what}" + nearest(name, allowed))


def compile_equations(spec: NonlinearModelSpec, name: str = "model") -> Equations:
    """Resolve, differentiate and lay out a model section (see the module docstring)."""
    where = f"model {name}"
    _check_names(spec, where)
    parsed = _parsed(spec, where)
    _check_constant_names(parsed, spec)
    resolver = _Resolver(spec, where)
    ordered = [(i, e) for i, e in enumerate(parsed["define"])]
    everything = len(parsed["define"])
    ordered += [(everything, e) for e in (*parsed["equations"], *parsed["outputs"])]
    resolver.parameter_names(ordered)
    unknown_start = [k for k in spec.start if k not in resolver.parameters
                     and k[:-1] not in spec.states]
    if unknown_start:
        raise ParameterError(f"{where}: start.{unknown_start[0]}: {unknown_start[0]!r} is not "
                             "a parameter of the model" + nearest(unknown_start[0],
                                                                  resolver.parameters)
                             + f" (parameters: {resolver.parameters})")
    sizes = {"x": len(spec.states), "u": len(spec.inputs), "p": len(resolver.parameters),
             "k": len(resolver.constants)}
    graph = Graph(sizes)
    resolver.graph = graph
    for define, expr in zip(spec.define, parsed["define"], strict=True):
        resolver.define_nodes[define] = resolver.node(expr)
    f_roots = [resolver.node(e) for e in parsed["equations"]]
    h_roots = [resolver.node(e) for e in parsed["outputs"]]
    f = _tape_function(graph, f_roots, sizes, where)
    h = _tape_function(graph, h_roots, sizes, where)
    return Equations(
        name, tuple(spec.states), tuple(spec.inputs), tuple(spec.outputs),
        tuple(resolver.parameters), tuple(resolver.constants),
        tuple(zip(spec.constants, parsed["constants"], strict=True)),
        dict(zip(spec.initial, parsed["initial"], strict=True)),
        f, h, tuple(e.text for e in parsed["equations"]),
        tuple(e.text for e in parsed["outputs"]), len(graph))


def _tape_function(graph: Graph, roots: Sequence[int], sizes: Mapping[str, int], where: str
                   ) -> TapeFunction:
    """The roots with their Jacobians in states and parameters (group 1) and inputs (2)."""
    entries: dict[str, list[tuple[int, int, int]]] = {"x": [], "p": [], "u": []}
    for kind in ("x", "p", "u"):
        for j in range(sizes[kind]):
            leaf = graph.leaf(kind, j)
            for i, root in enumerate(roots):
                d = graph.derivative(root, leaf)
                if graph.value_of(d) != 0:
                    entries[kind].append((i, j, d))
            if len(graph) > MAX_NODES:
                raise ParameterError(f"{where}: the model's equations and their derivatives "
                                     f"exceed {MAX_NODES} operations")
    tape = graph.tape([list(roots), [d for k in ("x", "p") for *_, d in entries[k]],
                       [d for *_, d in entries["u"]]])
    # the registers of the derivative nodes, in the order they were listed
    offsets = (0, len(entries["x"]), len(entries["x"]) + len(entries["p"]))

    def jacobian(kind: str, group: int, offset: int) -> Jacobian:
        rows = np.array([i for i, _, _ in entries[kind]], dtype=np.int64)
        cols = np.array([j for _, j, _ in entries[kind]], dtype=np.int64)
        regs = tape.roots[group][offset:offset + len(rows)]
        return Jacobian(rows, cols, np.asarray(regs, dtype=np.int64))

    return TapeFunction(tape, jacobian("x", 1, offsets[0]), jacobian("p", 1, offsets[1]),
                        jacobian("u", 2, 0))
