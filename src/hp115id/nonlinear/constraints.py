"""Constraints on a fit, stated by name: ``n3>=1e-4``, ``n1<=0.1``, ``y1==-0.2``, and a slope
bound over a sideslip range, ``slope>=0[0:0.35]`` (d(coefficient)/d(beta) >= 0 for beta in
[0, 0.35] rad, paper normalisation)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from hp115id.errors import ParameterError

_PATTERN = re.compile(
    r"^\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*(?P<op>>=|<=|==|>|<)\s*(?P<value>[-+0-9.eE]+)"
    r"\s*(?:\[\s*(?P<lo>[-+0-9.eE]+)\s*:\s*(?P<hi>[-+0-9.eE]+)\s*\])?\s*$"
)


@dataclass(frozen=True)
class Constraint:
    """``name op value`` (``op`` one of >=, <=, ==); ``beta_range`` for ``slope``."""

    text: str
    name: str
    op: str
    value: float
    beta_range: tuple[float, float] | None = None


def parse_constraint(text: str, allowed: list[str]) -> Constraint:
    """Parse one constraint; ``allowed`` are the coefficient names of the fit."""
    match = _PATTERN.match(text)
    if not match:
        raise ParameterError(f"constraint {text!r}: expected NAME>=VALUE, NAME<=VALUE, "
                             "NAME==VALUE or slope>=VALUE[BETA0:BETA1]")
    name, op = match["name"], match["op"]
    op = {">": ">=", "<": "<="}.get(op, op)
    try:
        value = float(match["value"])
    except ValueError:
        raise ParameterError(f"constraint {text!r}: {match['value']!r} is not a number") \
            from None
    beta_range = None
    if name == "slope":
        if match["lo"] is None:
            raise ParameterError(f"constraint {text!r}: a slope bound needs a beta range "
                                 "[BETA0:BETA1] (rad)")
        lo, hi = float(match["lo"]), float(match["hi"])
        if not lo < hi:
            raise ParameterError(f"constraint {text!r}: empty beta range")
        beta_range = (lo, hi)
    elif name not in allowed:
        raise ParameterError(f"constraint {text!r}: unknown coefficient {name!r}; this fit "
                             f"has {allowed}")
    return Constraint(text.strip(), name, op, value, beta_range)
