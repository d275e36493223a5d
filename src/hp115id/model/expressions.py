"""The expression language of model files, and its parser (the project's own: no string is
ever handed to ``eval``, ``exec``, :func:`ast.parse` or ``sympy.sympify``).

An expression is what a model file writes as a string: ``"0.5*rho*V**2"``,
``"where(alpha_dot > 0, tau1, tau2)"``, ``"-qbar*S/m*CD + thrust*cos(alpha)/m"``. Allowed:

- numbers (``2``, ``0.5``, ``1e-3``) and names (letters, digits and ``_``, not starting with a
  digit);
- ``+ - * / **`` and unary ``-`` / ``+`` with Python's precedence (``-x**2`` is ``-(x**2)``,
  ``**`` groups to the right), parentheses;
- comparisons ``< <= > >= == !=`` (1 where true, 0 where false; not chained);
- the functions of :data:`FUNCTIONS` (``sin cos tan asin acos atan atan2 sqrt exp log tanh abs
  sign min max where``, and ``radians``), with their number of arguments checked;
- where a record is at hand (constants and initial states), ``first(CHANNEL)`` and
  ``mean(CHANNEL)``: the channel's first sample and its mean.

Limits, checked before anything is built: at most :data:`MAX_LENGTH` characters and
:data:`MAX_DEPTH` levels of nesting (parentheses, calls, unary signs and powers), so that no
input can exhaust the interpreter's stack or memory. Every error is a
:class:`~hp115id.errors.ParameterError` naming where the expression was written (``where``),
the column and what to change.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from dataclasses import dataclass

from hp115id.errors import ParameterError

#: Longest expression accepted (characters).
MAX_LENGTH = 20_000
#: Deepest nesting accepted (parentheses, calls, unary signs, powers).
MAX_DEPTH = 100

#: function name -> number of arguments
FUNCTIONS: dict[str, int] = {
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2, "sqrt": 1,
    "exp": 1, "log": 1, "tanh": 1, "abs": 1, "sign": 1, "min": 2, "max": 2, "where": 3,
    "radians": 1,
}
#: functions of a record channel (constants and initial states only)
RECORD_FUNCTIONS = ("first", "mean")
COMPARISONS = ("<", "<=", ">", ">=", "==", "!=")
_OPERATORS = ("**", "<=", ">=", "==", "!=", "+", "-", "*", "/", "(", ")", ",", "<", ">")


@dataclass(frozen=True)
class Node:
    """One node of a parsed expression.

    Attributes
    ----------
    kind : str
        ``"number"``, ``"name"``, ``"call"`` (``value`` the function), ``"binary"`` (``value``
        one of ``+ - * / **`` or a comparison), ``"negative"`` or ``"record"`` (``value`` the
        record function, ``args[0]`` the channel's name node).
    value : float or str
        The number, name, function or operator.
    args : tuple of Node
        Operands.
    column : int
        Where the node starts in the text (0-based).
    """

    kind: str
    value: float | str
    args: tuple[Node, ...] = ()
    column: int = 0

    def names(self) -> set[str]:
        """Every name the expression uses (not function names, not record channels)."""
        found: set[str] = set()
        stack = [self]
        while stack:
            node = stack.pop()
            if node.kind == "name":
                found.add(str(node.value))
            elif node.kind != "record":
                stack.extend(node.args)
        return found

    def name_columns(self) -> dict[str, int]:
        """Each name used and the column of its first use."""
        found: dict[str, int] = {}
        stack = [self]
        while stack:
            node = stack.pop()
            if node.kind == "name":
                name = str(node.value)
                found[name] = min(found.get(name, node.column), node.column)
            elif node.kind != "record":
                stack.extend(node.args)
        return found

    def channels(self) -> set[str]:
        """The record channels used by ``first(...)`` and ``mean(...)``."""
        found: set[str] = set()
        stack = [self]
        while stack:
            node = stack.pop()
            if node.kind == "record":
                found.add(str(node.args[0].value))
            else:
                stack.extend(node.args)
        return found


@dataclass(frozen=True)
class Token:
    kind: str  # "number", "name", "op", "end"
    text: str
    column: int


def located(where: str, text: str, column: int, problem: str) -> ParameterError:
    """A one-line error: ``WHERE: PROBLEM at column C of 'TEXT'``."""
    shown = text if len(text) <= 120 else text[:117] + "..."
    return ParameterError(f"{where}: {problem} at column {column + 1} of {shown!r}")


def nearest(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'X'?)`` for the nearest known name, or nothing."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def tokens(text: str, where: str) -> list[Token]:
    """The tokens of ``text``; an error names the first character that is not allowed."""
    out: list[Token] = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch.isspace():
            i += 1
            continue
        if ch.isdigit() or (ch == "." and i + 1 < n and text[i + 1].isdigit()):
            j = i
            while j < n and (text[j].isdigit() or text[j] == "."):
                j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k < n and text[k].isdigit():
                    j = k
                    while j < n and text[j].isdigit():
                        j += 1
            number = text[i:j]
            if number.count(".") > 1:
                raise located(where, text, i, f"{number!r} is not a number")
            if j < n and (text[j].isalpha() or text[j] == "_"):
                raise located(where, text, i, f"{text[i:j + 1]!r} is not a number or a name "
                              "(a name cannot start with a digit; write 2*x for a product)")
            out.append(Token("number", number, i))
            i = j
            continue
        if ch.isalpha() or ch == "_":
            j = i
            while j < n and (text[j].isalnum() or text[j] == "_") and text[j].isascii():
                j += 1
            out.append(Token("name", text[i:j], i))
            i = j
            continue
        for op in _OPERATORS:
            if text.startswith(op, i):
                out.append(Token("op", op, i))
                i += len(op)
                break
        else:
            hint = {"^": " (write ** for a power)", "=": " (write == to compare)",
                    "&": " (use where() and comparisons)", "|": " (use where() and comparisons)",
                    "[": " (no indexing: name each value)", ".": ""}.get(ch, "")
            raise located(where, text, i, f"{ch!r} is not allowed{hint}")
    out.append(Token("end", "", n))
    return out


class _Parser:
    """Recursive descent over :func:`tokens`, its depth bounded by :data:`MAX_DEPTH`."""

    def __init__(self, text: str, where: str, record_functions: bool) -> None:
        self.text, self.where = text, where
        self.toks = tokens(text, where)
        self.i = 0
        self.depth = 0
        self.record_functions = record_functions

    # -- helpers
    def peek(self) -> Token:
        return self.toks[self.i]

    def take(self) -> Token:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def error(self, tok: Token, problem: str) -> ParameterError:
        return located(self.where, self.text, tok.column, problem)

    def expect(self, op: str) -> Token:
        tok = self.take()
        if tok.kind != "op" or tok.text != op:
            found = "the end" if tok.kind == "end" else repr(tok.text)
            raise self.error(tok, f"expected {op!r}, found {found}")
        return tok

    def deeper(self, tok: Token) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.error(tok, f"nested more than {MAX_DEPTH} levels deep (split it into "
                             "defines)")

    # -- grammar
    def parse(self) -> Node:
        node = self.comparison()
        tok = self.peek()
        if tok.kind != "end":
            raise self.error(tok, f"unexpected {tok.text!r}")
        return node

    def comparison(self) -> Node:
        left = self.additive()
        tok = self.peek()
        if tok.kind == "op" and tok.text in COMPARISONS:
            self.take()
            right = self.additive()
            after = self.peek()
            if after.kind == "op" and after.text in COMPARISONS:
                raise self.error(after, "comparisons cannot be chained (a < b < c): "
                                 "write where(a < b, where(b < c, 1, 0), 0)")
            return Node("binary", tok.text, (left, right), left.column)
        return left

    def additive(self) -> Node:
        node = self.term()
        while self.peek().kind == "op" and self.peek().text in "+-":
            tok = self.take()
            node = Node("binary", tok.text, (node, self.term()), node.column)
        return node

    def term(self) -> Node:
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in ("*", "/"):
            tok = self.take()
            node = Node("binary", tok.text, (node, self.unary()), node.column)
        return node

    def unary(self) -> Node:
        tok = self.peek()
        if tok.kind == "op" and tok.text in "+-":
            self.take()
            self.deeper(tok)
            operand = self.unary()
            self.depth -= 1
            return operand if tok.text == "+" else Node("negative", "-", (operand,), tok.column)
        return self.power()

    def power(self) -> Node:
        base = self.primary()
        tok = self.peek()
        if tok.kind == "op" and tok.text == "**":
            self.take()
            self.deeper(tok)
            exponent = self.unary()
            self.depth -= 1
            return Node("binary", "**", (base, exponent), base.column)
        return base

    def primary(self) -> Node:
        tok = self.take()
        if tok.kind == "number":
            value = float(tok.text)
            if not math.isfinite(value):
                raise self.error(tok, f"{tok.text} is too large for a number")
            return Node("number", value, (), tok.column)
        if tok.kind == "name":
            after = self.peek()
            if after.kind == "op" and after.text == "(":
                return self.call(tok)
            return Node("name", tok.text, (), tok.column)
        if tok.kind == "op" and tok.text == "(":
            self.deeper(tok)
            node = self.comparison()
            self.expect(")")
            self.depth -= 1
            return node
        found = "the end" if tok.kind == "end" else repr(tok.text)
        raise self.error(tok, f"expected a number, a name or '(', found {found}")

    def call(self, name: Token) -> Node:
        function = name.text
        self.expect("(")
        self.deeper(name)
        if function in RECORD_FUNCTIONS:
            channel = self.take()
            if channel.kind != "name":
                raise self.error(channel, f"{function}() takes a record channel's name")
            self.expect(")")
            self.depth -= 1
            if not self.record_functions:
                raise self.error(name, f"{function}({channel.text}) is allowed only in "
                                 "constants and initial states (it reads the record)")
            return Node("record", function, (Node("name", channel.text, (), channel.column),),
                        name.column)
        if function not in FUNCTIONS:
            raise self.error(name, f"unknown function {function!r}"
                             + nearest(function, [*FUNCTIONS, *RECORD_FUNCTIONS]))
        args = [self.comparison()]
        while self.peek().kind == "op" and self.peek().text == ",":
            self.take()
            args.append(self.comparison())
        self.expect(")")
        self.depth -= 1
        if len(args) != FUNCTIONS[function]:
            count = FUNCTIONS[function]
            raise self.error(name, f"{function}() takes {count} argument"
                             f"{'s' if count > 1 else ''}, not {len(args)}")
        return Node("call", function, tuple(args), name.column)


def parse(value: object, where: str, record_functions: bool = False) -> Node:
    """Parse a model file's value (a number or an expression string).

    Parameters
    ----------
    value : float, int or str
        What the file holds. Booleans are refused (``true`` is not 1).
    where : str
        Where it was written (``"model longitudinal, equations.alpha"``), for messages.
    record_functions : bool
        Whether ``first(CHANNEL)`` and ``mean(CHANNEL)`` are allowed (constants, initial
        states).

    Raises
    ------
    hp115id.errors.ParameterError
        Naming ``where``, the column and what to change.
    """
    if isinstance(value, bool):
        raise ParameterError(f"{where}: {str(value).lower()} is a boolean; a number or an "
                             "expression is expected")
    if isinstance(value, int | float):
        if not math.isfinite(float(value)):
            raise ParameterError(f"{where}: {value!r} is not a finite number")
        return Node("number", float(value))
    if not isinstance(value, str):
        raise ParameterError(f"{where}: a number or an expression string is expected, not "
                             f"{type(value).__name__}")
    if len(value) > MAX_LENGTH:
        raise ParameterError(f"{where}: the expression is {len(value)} characters long; at "
                             f"most {MAX_LENGTH} are accepted (split it into defines)")
    if not value.strip():
        raise ParameterError(f"{where}: the expression is empty")
    return _Parser(value, where, record_functions).parse()


def to_text(node: Node) -> str:
    """The expression written back (fully parenthesised where precedence needs it)."""
    if node.kind == "number":
        value = float(node.value)
        return repr(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    if node.kind == "name":
        return str(node.value)
    if node.kind == "negative":
        return f"-({to_text(node.args[0])})"
    if node.kind in ("call", "record"):
        return f"{node.value}({', '.join(to_text(a) for a in node.args)})"
    left, right = node.args
    return f"({to_text(left)} {node.value} {to_text(right)})"
