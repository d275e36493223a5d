"""Models given as Python functions, in python-control's convention: ``f(t, x, u, params)``
returns the state derivatives and ``h(t, x, u, params)`` the outputs, ``params`` a dict of
the parameters by name (as ``control.nlsys(updfcn, outfcn, ...)`` takes them). A
``control.NonlinearIOSystem`` is read for its functions, names and ``params``.

Their Jacobians are differences: central (step ``1e-6 max(|v|, 1e-3)``, error of order the
step squared) or complex-step (``Im f(v + i h) / h`` with ``h = 1e-30``: exact to rounding,
for functions written with numpy operations that accept complex numbers). The record is
integrated by the reference integrator (:mod:`hp115id.model.integrate`) in Python: such a
model is slower than one written as equations, which runs compiled.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.model.evaluate import evaluate_number
from hp115id.model.expressions import parse
from hp115id.model.filters import ReferenceFilters
from hp115id.model.integrate import Point, Simulation, integrate

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
DIFFERENCES = ("central", "complex-step")


def _names(value: Any, what: str, where: str) -> tuple[str, ...]:
    if value is None:
        raise ParameterError(f"{where}: give the {what} names")
    if isinstance(value, str):
        value = [value]
    names = tuple(str(v) for v in value)
    if len(set(names)) != len(names):
        raise ParameterError(f"{where}: {what} names repeat: {list(names)}")
    return names


def _is_io_system(value: Any) -> bool:
    return all(hasattr(value, a) for a in ("updfcn", "outfcn", "state_labels",
                                           "input_labels", "output_labels"))


class FunctionBackend(ReferenceFilters):
    """A model of Python functions (see the module docstring)."""

    exact_derivatives = False

    def __init__(self, f: Callable[..., Any], h: Callable[..., Any], states: Sequence[str],
                 inputs: Sequence[str], outputs: Sequence[str], start: Mapping[str, float],
                 initial: Mapping[str, float | str], differences: str, name: str) -> None:
        if differences not in DIFFERENCES:
            raise ParameterError(f"model {name}: differences must be one of "
                                 f"{', '.join(DIFFERENCES)}, not {differences!r}")
        self.f, self.h = f, h
        self.name = name
        self.states, self.inputs = tuple(states), tuple(inputs)
        self.outputs = tuple(outputs)
        self.parameters = tuple(start)
        self.start = {k: float(v) for k, v in start.items()}
        self.differences = differences
        unknown = [s for s in initial if s not in self.states]
        if unknown:
            raise ParameterError(f"model {name}: initial.{unknown[0]} is not a state "
                                 f"(states: {list(self.states)})")
        self._initial = {s: (parse(v, f"model {name}, initial.{s}", True),
                             v if isinstance(v, str) else repr(v)) for s, v in initial.items()}

    @classmethod
    def create(cls, f: Any, h: Callable[..., Any] | None, states: Sequence[str] | None,
               inputs: Sequence[str] | None, outputs: Sequence[str] | None,
               params: Mapping[str, float] | Sequence[str] | None,
               initial: Mapping[str, float | str] | None, differences: str, name: str
               ) -> FunctionBackend:
        """From functions, or from a ``control.NonlinearIOSystem`` as ``f``."""
        where = f"model {name}"
        if _is_io_system(f):
            system = f
            f, h = system.updfcn, system.outfcn
            states = states or list(system.state_labels)
            inputs = inputs if inputs is not None else list(system.input_labels)
            outputs = outputs or list(system.output_labels)
            params = params if params is not None else dict(getattr(system, "params", {}))
        if not callable(f) or (h is not None and not callable(h)):
            raise ParameterError(f"{where}: f and h must be functions f(t, x, u, params)")
        state_names = _names(states if states is not None else [], "state", where)
        output_names = _names(outputs, "output", where)
        if h is None:
            if set(output_names) - set(state_names):
                raise ParameterError(f"{where}: without h, the outputs must be states")
            picks = [state_names.index(o) for o in output_names]

            def h(t: float, x: Any, u: Any, params: Any) -> Any:
                return np.asarray(x)[picks]
        start = dict(params) if isinstance(params, Mapping) else \
            dict.fromkeys(_names(params or [], "parameter", where), 0.0)
        return cls(f, h, state_names, _names(inputs or [], "input", where), output_names,
                   start, dict(initial or {}), differences, name)

    # ------------------------------------------------------------------ per record
    def constants_of(self, record: Mapping[str, FloatArray] | None) -> FloatArray:
        """No constants: the functions hold their own."""
        return np.zeros(0)

    def initial_of(self, record: Mapping[str, FloatArray] | None, konst: FloatArray
                   ) -> dict[str, float]:
        """The initial states ``initial`` gives."""
        return {s: evaluate_number(node, {}, f"model {self.name}, initial.{s}", text, record)
                for s, (node, text) in self._initial.items()}

    # ------------------------------------------------------------------ evaluation
    def _call(self, function: Callable[..., Any], which: str, t: float, x: Any, u: Any,
              theta: Any, size: int) -> Any:
        params = dict(zip(self.parameters, theta, strict=True))
        try:
            with np.errstate(all="ignore"):
                value = np.asarray(function(t, x, u, params))
        except (ArithmeticError, FloatingPointError):
            return np.full(size, np.nan)
        if value.shape not in ((size,), (size, 1)):
            raise ParameterError(f"model {self.name}: {which}(t, x, u, params) returned shape "
                                 f"{value.shape}, expected ({size},)")
        return value.reshape(size)

    def _jacobian(self, function: Callable[..., Any], which: str, t: float, x: FloatArray,
                  u: FloatArray, theta: FloatArray, size: int, slot: int) -> FloatArray:
        """The Jacobian in argument ``slot`` (0 states, 1 inputs, 2 parameters)."""
        args: list[Any] = [x, u, theta]
        base = args[slot]
        out = np.zeros((size, len(base)))

        def at(moved: Any) -> Any:
            trial = [moved if i == slot else a for i, a in enumerate(args)]
            return self._call(function, which, t, trial[0], trial[1], trial[2], size)

        for j in range(len(base)):
            if self.differences == "complex-step":
                step = 1e-30
                moved = base.astype(complex)
                moved[j] += 1j * step
                out[:, j] = np.imag(at(moved)) / step
                continue
            step = 1e-6 * max(abs(float(base[j])), 1e-3)
            plus, minus = base.copy(), base.copy()
            plus[j] += step
            minus[j] -= step
            out[:, j] = (at(plus) - at(minus)) / (2 * step)
        return out

    def point(self, x: FloatArray, u: FloatArray, t: float, theta: FloatArray,
              konst: FloatArray, jacobians: bool = False, which: str = "fh",
              kernel: str = "compiled") -> Point:
        """``f`` and ``h`` at a point, with difference Jacobians when asked."""
        n, ny = len(self.states), len(self.outputs)
        parts: dict[str, FloatArray] = {}
        for key, function, size in (("f", self.f, n), ("h", self.h, ny)):
            if key not in which:
                parts[key] = np.zeros(size)
                continue
            parts[key] = np.asarray(self._call(function, key, t, x, u, theta, size), float)
            if jacobians:
                for slot, suffix in enumerate("xup"):
                    parts[f"{key}{suffix}"] = self._jacobian(function, key, t, x, u, theta,
                                                             size, slot)
        return Point(**parts)

    def simulate(self, theta: FloatArray, konst: FloatArray, t: FloatArray, u: FloatArray,
                 x0: FloatArray, substeps: int, zoh: bool, gain: FloatArray, z: FloatArray,
                 pcol: IntArray, xcol: IntArray, q: int, kernel: str = "compiled"
                 ) -> Simulation:
        """A record integrated by the reference integrator."""

        def at(x: FloatArray, uu: FloatArray, tt: float, which: str, jac: bool) -> Point:
            return self.point(x, uu, tt, theta, konst, jac, which)

        return integrate(at, len(self.states), t, u, x0, substeps, zoh, gain, z, pcol, xcol,
                         q, len(self.outputs))

    def describe_failure(self, status: IntArray) -> str:
        """Which function gave a value that is not finite."""
        code, _, index = (int(v) for v in status)
        if code == 1:
            return f"model {self.name}: f(t, x, u, params) for state {self.states[index]!r}"
        return f"model {self.name}: h(t, x, u, params) for output {self.outputs[index]!r}"
