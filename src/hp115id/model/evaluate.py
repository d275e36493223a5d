"""Parsed expressions evaluated directly (numbers or numpy arrays), and walked without
recursion: constants and initial states of each record, the linear models' coefficients, and
the conversion of a parsed expression into graph nodes.

Every walk here is iterative (an explicit stack), so a long chain ``a + b + c + ...``, whose
tree is as deep as it is long, never reaches Python's recursion limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from hp115id.errors import ParameterError
from hp115id.model.expressions import Node, located

#: The parser's operator and function names -> the graph's (and the evaluators') names.
GRAPH_NAMES = {"+": "add", "-": "sub", "*": "mul", "/": "div", "**": "pow"}

_NUMPY: dict[str, Callable[..., Any]] = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
    "pow": np.power, "neg": np.negative, "sin": np.sin, "cos": np.cos, "tan": np.tan,
    "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "atan2": np.arctan2,
    "sqrt": np.sqrt, "exp": np.exp, "log": np.log, "tanh": np.tanh, "abs": np.abs,
    "sign": np.sign, "min": np.minimum, "max": np.maximum, "radians": np.radians,
    "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
    "==": np.equal, "!=": np.not_equal,
}


def operation(node: Node) -> str:
    """The graph's name of what a (non-leaf) node computes."""
    if node.kind == "negative":
        return "neg"
    return GRAPH_NAMES.get(str(node.value), str(node.value))


def walk(root: Node, leaf: Callable[[Node], Any], combine: Callable[[Node, list[Any]], Any]
         ) -> Any:
    """Post-order fold over a parsed expression: ``leaf(node)`` for numbers, names and
    record functions, ``combine(node, values_of_args)`` for the rest."""
    results: dict[int, Any] = {}
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, expanded = stack.pop()
        if node.kind in ("number", "name", "record"):
            results[id(node)] = leaf(node)
            continue
        if not expanded:
            stack.append((node, True))
            stack.extend((arg, False) for arg in node.args)
            continue
        results[id(node)] = combine(node, [results[id(arg)] for arg in node.args])
    return results[id(root)]


def evaluate(root: Node, values: Mapping[str, Any], where: str, text: str,
             record: Mapping[str, np.ndarray] | None = None) -> Any:
    """The value of an expression with ``values`` for its names (numbers or arrays that
    broadcast); ``first(CHANNEL)`` and ``mean(CHANNEL)`` read ``record``."""

    def leaf(node: Node) -> Any:
        if node.kind == "number":
            return float(node.value)
        if node.kind == "name":
            if node.value not in values:
                raise located(where, text, node.column, f"unknown name {node.value!r}")
            return values[str(node.value)]
        channel = str(node.args[0].value)
        if record is None:
            raise located(where, text, node.column, f"{node.value}({channel}) needs a record")
        if channel not in record:
            from hp115id.model.expressions import nearest

            raise located(where, text, node.args[0].column,
                          f"the record has no channel {channel!r}" + nearest(channel, record))
        column = np.asarray(record[channel], dtype=float)
        return float(np.mean(column)) if node.value == "mean" else float(column[0])

    def combine(node: Node, args: list[Any]) -> Any:
        name = operation(node)
        if name == "where":
            return np.where(np.asarray(args[0]) != 0, args[1], args[2])
        result = _NUMPY[name](*args)
        if node.kind == "binary" and name in ("<", "<=", ">", ">=", "==", "!="):
            return np.asarray(result, dtype=float)
        return result

    with np.errstate(all="ignore"):
        out = walk(root, leaf, combine)
    if np.ndim(out) == 0:
        return np.asarray(out).item()  # a Python float (or complex, for complex steps)
    return out


def evaluate_number(root: Node, values: Mapping[str, float], where: str, text: str,
                    record: Mapping[str, np.ndarray] | None = None) -> float:
    """:func:`evaluate` to one finite number, or an error naming ``where``."""
    value = evaluate(root, values, where, text, record)
    if np.ndim(value) != 0 or not math.isfinite(float(value)):
        raise ParameterError(f"{where}: {text!r} evaluates to {value!r}, not a finite number "
                             "(a division by zero, a log or square root of a negative?)")
    return float(value)
