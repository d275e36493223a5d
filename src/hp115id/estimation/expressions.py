"""Arithmetic expressions in model files, evaluated safely (no ``eval``).

A coefficient in a state-space model file is a number or a string such as
``"qbar*S/(m*V) * CY_r * b/(2*V)"`` or ``"-cos(alpha0)"``. Allowed: numbers, names, ``+ - * /
**``, unary minus, and the functions ``sin cos tan sqrt exp radians`` and, for constants only,
``mean(CHANNEL)`` and ``first(CHANNEL)`` of the record being fitted. A name is a constant if the
model file defines it, otherwise a parameter.

Values may be numpy arrays (one entry per parameter set), so one evaluation serves a batch.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hp115id.errors import ParameterError

FUNCTIONS: dict[str, Callable[[Any], Any]] = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "sqrt": np.sqrt, "exp": np.exp,
    "radians": np.radians,
}
RECORD_FUNCTIONS = ("mean", "first")
_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow,
}


@dataclass(frozen=True)
class Expression:
    """A parsed coefficient expression.

    Attributes
    ----------
    text : str
        As written in the file.
    names : frozenset of str
        Every name it uses (constants and parameters).
    """

    text: str
    tree: ast.expr
    names: frozenset[str]

    @classmethod
    def parse(cls, value: float | str, where: str) -> Expression:
        """Parse a number or expression string; ``where`` names it in error messages."""
        text = repr(float(value)) if isinstance(value, int | float) else str(value)
        try:
            tree = ast.parse(text, mode="eval").body
        except SyntaxError as exc:
            raise ParameterError(f"{where}: {text!r} is not an expression ({exc.msg})") from None
        names: set[str] = set()
        _check(tree, text, where, names)
        return cls(text, tree, frozenset(names))

    def evaluate(self, values: Mapping[str, Any],
                 record: Mapping[str, np.ndarray] | None = None) -> Any:
        """Value with ``values`` for every name (arrays broadcast)."""
        return _evaluate(self.tree, values, record, self.text)


def _check(node: ast.expr, text: str, where: str, names: set[str]) -> None:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return
    if isinstance(node, ast.Name):
        names.add(node.id)
        return
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        _check(node.left, text, where, names)
        _check(node.right, text, where, names)
        return
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        _check(node.operand, text, where, names)
        return
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and len(node.args) == 1
            and not node.keywords):
        if node.func.id in FUNCTIONS:
            _check(node.args[0], text, where, names)
            return
        if node.func.id in RECORD_FUNCTIONS and isinstance(node.args[0], ast.Name):
            return
    raise ParameterError(f"{where}: {text!r}: only numbers, names, + - * / **, "
                         f"{', '.join(FUNCTIONS)} and mean(CHANNEL), first(CHANNEL) are allowed")


def _evaluate(node: ast.expr, values: Mapping[str, Any],
              record: Mapping[str, np.ndarray] | None, text: str) -> Any:
    if isinstance(node, ast.Constant):
        assert isinstance(node.value, int | float)
        return float(node.value)
    if isinstance(node, ast.Name):
        if node.id not in values:
            raise ParameterError(f"{text!r}: unknown name {node.id!r}")
        return values[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_evaluate(node.left, values, record, text),
                                      _evaluate(node.right, values, record, text))
    if isinstance(node, ast.UnaryOp):
        operand = _evaluate(node.operand, values, record, text)
        return -operand if isinstance(node.op, ast.USub) else operand
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    name = node.func.id
    if name in FUNCTIONS:
        return FUNCTIONS[name](_evaluate(node.args[0], values, record, text))
    channel = node.args[0].id  # type: ignore[attr-defined]
    if record is None:
        raise ParameterError(f"{text!r}: {name}({channel}) needs a record")
    if channel not in record:
        raise ParameterError(f"{text!r}: the record has no channel {channel!r} "
                             f"(channels: {sorted(record)})")
    column = np.asarray(record[channel], dtype=float)
    return float(np.mean(column)) if name == "mean" else float(column[0])


def evaluate_constants(spec: Mapping[str, float | str],
                       record: Mapping[str, np.ndarray] | None, where: str
                       ) -> dict[str, float]:
    """Constants in file order; each may use the ones before it and the record."""
    out: dict[str, float] = {"pi": math.pi, "g0": 9.80665}
    for name, value in spec.items():
        expr = Expression.parse(value, f"{where}.{name}")
        unknown = sorted(expr.names - set(out))
        if unknown:
            raise ParameterError(f"{where}.{name}: {expr.text!r} uses {unknown}, which are "
                                 "not constants defined above it")
        out[name] = float(expr.evaluate(out, record))
    return out
