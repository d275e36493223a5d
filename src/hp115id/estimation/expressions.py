"""Arithmetic expressions in linear model files, on the model layer's parser
(:mod:`hp115id.model.expressions`: no ``eval``, limits on length and depth, errors that name
the key and the column).

A coefficient in a linear state-space model file is a number or a string such as
``"qbar*S/(m*V) * CY_r * b/(2*V)"`` or ``"-cos(alpha0)"``: numbers, names, ``+ - * / **``,
unary minus, comparisons and the functions of the expression language; constants may also use
``mean(CHANNEL)`` and ``first(CHANNEL)`` of the record being fitted. A name is a constant if
the model file defines it, otherwise a parameter.

Values may be numpy arrays (one entry per parameter set), so one evaluation serves a batch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hp115id.model.evaluate import evaluate
from hp115id.model.expressions import Node, located, nearest, parse


@dataclass(frozen=True)
class Expression:
    """A parsed coefficient expression.

    Attributes
    ----------
    text : str
        As written in the file.
    tree : Node
        The parsed expression.
    names : frozenset of str
        Every name it uses (constants and parameters).
    where : str
        Where it was written (for messages).
    """

    text: str
    tree: Node
    names: frozenset[str]
    where: str = "expression"

    @classmethod
    def parse(cls, value: float | str, where: str, record: bool = False) -> Expression:
        """Parse a number or expression string; ``where`` names it in error messages;
        ``record`` allows ``mean(CHANNEL)`` and ``first(CHANNEL)``."""
        tree = parse(value, where, record_functions=record)
        text = value if isinstance(value, str) else repr(float(value))
        return cls(text, tree, frozenset(tree.names()), where)

    def evaluate(self, values: Mapping[str, Any],
                 record: Mapping[str, np.ndarray] | None = None) -> Any:
        """Value with ``values`` for every name (arrays broadcast)."""
        return evaluate(self.tree, values, self.where, self.text, record)


def evaluate_constants(spec: Mapping[str, float | str],
                       record: Mapping[str, np.ndarray] | None, where: str
                       ) -> dict[str, float]:
    """Constants in file order; each may use the ones before it and the record."""
    out: dict[str, float] = {"pi": math.pi, "g0": 9.80665}
    for name, value in spec.items():
        expr = Expression.parse(value, f"{where}.{name}", record=True)
        columns = expr.tree.name_columns()
        for unknown in sorted(expr.names - set(out), key=lambda n: columns[n]):
            raise located(expr.where, expr.text, columns[unknown],
                          f"{unknown!r} is not a constant defined above it"
                          + nearest(unknown, out))
        out[name] = float(expr.evaluate(out, record))
    return out
