"""``hp115id.Model``: a nonlinear model of any aircraft, written as its equations or given as
Python functions, that the estimators identify and the analysis flies.

::

    model = hp115id.Model(
        states=["alpha", "q"], inputs=["de"],
        constants={"Za": -1.2, "Ma": -4.0},
        equations={"alpha": "q + Za*alpha", "q": "Ma*alpha + Mq*q + Mde*de"},
        outputs={"alpha": "alpha", "q": "q", "az": "Za*alpha*V0"},
        initial={"alpha": "first(alpha)", "q": "first(q)"},
        start={"Mq": -1.0, "Mde": -5.0})
    model.parameters                  # ('Mq', 'Mde', 'V0') in order of first use
    model.simulate({"Mq": -2.0}, record)   # a TimeHistory of the outputs
    A, B, C, D = model.linearize(x, u, theta)

Conventions: the state equations ``x' = f(x, u, theta)`` and outputs ``y = h(x, u, theta)`` in
SI units and radians; a record's inputs linear between samples (or held, ``hold="zoh"``),
classical RK4 over each sample interval in ``substeps`` steps; the initial state of each
record from ``initial`` (or estimated as ``<state>0``); ``perturbation="first"`` fits every
input and output as its change from the first sample.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.model.backend import Backend, ExpressionBackend
from hp115id.model.build import compile_equations
from hp115id.model.expressions import nearest
from hp115id.model.integrate import Simulation
from hp115id.model.spec import NonlinearModelSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Linearization(NamedTuple):
    """``x' = A x + B u``, ``y = C x + D u`` about a point (perturbations)."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray


@dataclass(frozen=True)
class BoundRecord:
    """A record as a model sees it.

    Attributes
    ----------
    name : str
        The record's name (in messages and results).
    t : ndarray
        Time (N,), s.
    u : ndarray
        Inputs (N, m), perturbations when the model says so.
    z : ndarray
        Measured outputs (N, ny), likewise.
    constants : ndarray
        The constants' values for this record.
    initial : dict
        The initial states that the model's ``initial`` gives (the others start at 0 unless
        estimated).
    offsets : dict
        Channel -> the first sample subtracted (``perturbation = "first"``), else empty.
    """

    name: str
    t: FloatArray
    u: FloatArray
    z: FloatArray
    constants: FloatArray
    initial: dict[str, float]
    offsets: dict[str, float]


class Model:
    """A nonlinear state-space model: state equations, outputs, constants and parameters.

    Parameters
    ----------
    states, inputs : sequence of str
        State names and the record channels read as inputs.
    outputs : mapping
        Record channel -> expression of what the model says it measures.
    equations : mapping
        State -> expression of its time derivative.
    constants, define, initial, start : mapping, optional
        As the keys of a ``[models.NAME]`` section
        (:class:`~hp115id.model.spec.NonlinearModelSpec`).
    perturbation : {"none", "first"}
        Channels as recorded, or as changes from their first sample.
    hold : {"linear", "zoh"}
        Inputs between samples.
    substeps : int
        RK4 steps per sample interval.
    name : str
        The model's name in messages.

    Raises
    ------
    hp115id.errors.ParameterError
        Naming the model, the key and the column of what is wrong.
    """

    def __init__(self, states: Sequence[str] = (), inputs: Sequence[str] = (),
                 outputs: Mapping[str, float | str] | None = None,
                 equations: Mapping[str, float | str] | None = None, *,
                 constants: Mapping[str, float | str] | None = None,
                 define: Mapping[str, float | str] | None = None,
                 initial: Mapping[str, float | str] | None = None,
                 start: Mapping[str, float] | None = None, perturbation: str = "none",
                 hold: str = "linear", substeps: int = 1, name: str = "model") -> None:
        from hp115id.config_files import validate

        raw = {"states": list(states), "inputs": list(inputs), "outputs": dict(outputs or {}),
               "equations": dict(equations or {}), "constants": dict(constants or {}),
               "define": dict(define or {}), "initial": dict(initial or {}),
               "start": dict(start or {}), "perturbation": perturbation, "hold": hold,
               "substeps": substeps}
        spec = validate(NonlinearModelSpec, raw, f"model {name}")
        equations_ = compile_equations(spec, name)
        self._setup(ExpressionBackend(equations_, spec.start), spec, spec.hold,
                    spec.substeps, spec.perturbation)

    def _setup(self, backend: Backend, spec: NonlinearModelSpec | None, hold: str,
               substeps: int, perturbation: str) -> None:
        self.backend = backend
        self.spec = spec
        self.name = backend.name
        self.hold, self.substeps, self.perturbation = hold, int(substeps), perturbation

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec: NonlinearModelSpec, name: str = "model") -> Model:
        """The model of a validated section."""
        return cls(spec.states, spec.inputs, spec.outputs, spec.equations,
                   constants=spec.constants, define=spec.define, initial=spec.initial,
                   start=spec.start, perturbation=spec.perturbation, hold=spec.hold,
                   substeps=spec.substeps, name=name)

    @classmethod
    def from_file(cls, path: str | Path, name: str) -> Model:
        """The ``[models.NAME]`` section of a pipeline or model file (TOML)."""
        from hp115id.config_files import read_toml, validate
        from hp115id.errors import InputFileError

        data = read_toml(path, "model")
        models = data.get("models", {})
        if name not in models:
            raise InputFileError(f"{path}: no [models.{name}] section"
                                 + nearest(name, models) + f" (models: {sorted(models)})")
        spec = validate(NonlinearModelSpec, models[name], f"{path}: models.{name}")
        return cls.from_spec(spec, name)

    @classmethod
    def from_functions(cls, f: Callable[..., Any] | Any, h: Callable[..., Any] | None = None,
                       *, states: Sequence[str] | None = None,
                       inputs: Sequence[str] | None = None,
                       outputs: Sequence[str] | None = None,
                       params: Mapping[str, float] | Sequence[str] | None = None,
                       initial: Mapping[str, float | str] | None = None,
                       hold: str = "linear", substeps: int = 1, perturbation: str = "none",
                       differences: str = "central", name: str = "model") -> Model:
        """A model of Python functions in python-control's convention, ``f(t, x, u, params)``
        (state derivatives) and ``h(t, x, u, params)`` (outputs), ``params`` a dict of the
        parameters by name; or a ``control.NonlinearIOSystem`` (its ``updfcn``, ``outfcn``,
        names and ``params``). Jacobians by ``differences``: ``"central"`` or
        ``"complex-step"`` (the functions must then take complex arrays).

        Parameters
        ----------
        params : mapping or sequence
            Parameter names (with start values when a mapping).
        initial : mapping
            State -> a number or an expression of ``first(CHANNEL)`` / ``mean(CHANNEL)``.
        """
        from hp115id.model.functions import FunctionBackend

        backend = FunctionBackend.create(f, h, states, inputs, outputs, params, initial,
                                         differences, name)
        model = cls.__new__(cls)
        model._setup(backend, None, hold, substeps, perturbation)
        return model

    def with_integration(self, hold: str | None = None, substeps: int | None = None
                         ) -> Model:
        """The same model integrated otherwise: inputs between samples (``hold``) or RK4
        steps per sample (``substeps``)."""
        if hold not in (None, "linear", "zoh"):
            raise ParameterError(f"model {self.name}: hold must be 'linear' or 'zoh', not "
                                 f"{hold!r}")
        if substeps is not None and not (isinstance(substeps, int) and 1 <= substeps <= 1000):
            raise ParameterError(f"model {self.name}: substeps must be an integer from 1 to "
                                 f"1000, not {substeps!r}")
        other = Model.__new__(Model)
        other._setup(self.backend, self.spec, hold or self.hold,
                     substeps or self.substeps, self.perturbation)
        return other

    def with_state_outputs(self) -> Model:
        """The same equations with every state as an output (and nothing else): what the
        limit-cycle analysis integrates, the output sensitivities then being the states'."""
        cached = getattr(self, "_state_view", None)
        if cached is not None:
            return cached
        if self.spec is not None:
            spec = self.spec.model_copy(update={"outputs": {s: s for s in self.states}})
            view = Model.from_spec(spec, self.name).with_integration(self.hold, self.substeps)
        else:
            from hp115id.model.functions import FunctionBackend

            backend = self.backend
            assert isinstance(backend, FunctionBackend)
            view = Model.__new__(Model)
            view._setup(FunctionBackend(backend.f, lambda t, x, u, p: x, self.states,
                                        self.inputs, self.states, backend.start, {},
                                        backend.differences, self.name),
                        None, self.hold, self.substeps, self.perturbation)
        self._state_view = view
        return view

    def with_parameter(self, name: str, value: float | None = None) -> Model:
        """The model with a constant or an input made a parameter (``name``, starting at its
        constant value or ``value``), so that it can be varied with exact derivatives; a
        parameter's model is itself. Constants that use it become defines."""
        if name in self.parameters:
            return self
        if self.spec is None:
            raise ParameterError(f"model {self.name}: {name!r} is not a parameter, and a model "
                                 "given as functions can vary only its parameters (params)")
        spec = self.spec
        if name in spec.inputs:
            if value is None:
                raise ParameterError(f"model {self.name}: give the value of input {name!r}")
            start = {**spec.start, name: float(value)}
            made = spec.model_copy(update={"inputs": [i for i in spec.inputs if i != name],
                                           "start": start})
        elif name in spec.constants:
            made = self._constant_as_parameter(name, value)
        else:
            raise ParameterError(f"model {self.name}: {name!r} is not a parameter, a constant or "
                                 "an input" + nearest(name, [*self.parameters, *spec.constants,
                                                             *spec.inputs]))
        return Model.from_spec(made, self.name).with_integration(self.hold, self.substeps)

    def _constant_as_parameter(self, name: str, value: float | None) -> NonlinearModelSpec:
        """The section with constant ``name`` a parameter, the constants after it that use it
        (directly or not) moved to the front of the defines."""
        from hp115id.model.expressions import parse

        assert self.spec is not None
        spec = self.spec
        if value is None:
            konst = self.backend.constants_of(None) if not any(
                isinstance(v, str) and ("first(" in v or "mean(" in v)
                for v in spec.constants.values()) else None
            if konst is None:
                raise ParameterError(f"model {self.name}: give the value of {name!r} (its "
                                     "constants read a record)")
            value = float(dict(zip(self.backend.equations.constants, konst,  # type: ignore
                                   strict=True))[name])
        moved, kept = [name], {}
        for key, expr in spec.constants.items():
            if key == name:
                continue
            uses = parse(expr, f"model {self.name}, constants.{key}", True).names() \
                if isinstance(expr, str) else set()
            if uses & set(moved):
                if isinstance(expr, str) and ("first(" in expr or "mean(" in expr):
                    raise ParameterError(f"model {self.name}: constants.{key} reads the record "
                                         f"and uses {name!r}: it cannot be varied")
                moved.append(key)
            else:
                kept[key] = expr
        define = {k: spec.constants[k] for k in moved[1:]}
        define.update(spec.define)
        return spec.model_copy(update={"constants": kept, "define": define,
                                       "start": {**spec.start, name: float(value)}})

    # ------------------------------------------------------------------ names
    @property
    def states(self) -> tuple[str, ...]:
        """State names."""
        return self.backend.states

    @property
    def inputs(self) -> tuple[str, ...]:
        """Input channels."""
        return self.backend.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        """Output channels."""
        return self.backend.outputs

    @property
    def parameters(self) -> tuple[str, ...]:
        """Parameter names, in order of first use."""
        return self.backend.parameters

    @property
    def start(self) -> dict[str, float]:
        """Start values of every parameter (0 where none is given)."""
        return {p: float(self.backend.start.get(p, 0.0)) for p in self.parameters}

    @property
    def exact_derivatives(self) -> bool:
        """Whether the Jacobians are exact (written as equations) or differences."""
        return self.backend.exact_derivatives

    def theta(self, values: Mapping[str, float] | Sequence[float] | FloatArray | None = None,
              where: str = "theta") -> FloatArray:
        """The full parameter vector: a mapping by name (the others at their start values)
        or a vector in :attr:`parameters` order."""
        if values is None:
            return np.array(list(self.start.values()), dtype=float)
        if isinstance(values, Mapping):
            unknown = [k for k in values if k not in self.parameters]
            if unknown:
                raise ParameterError(f"{where}: {unknown[0]!r} is not a parameter of model "
                                     f"{self.name}" + nearest(unknown[0], self.parameters)
                                     + f" (parameters: {list(self.parameters)})")
            return np.array([float(values.get(p, s)) for p, s in self.start.items()])
        vector = np.asarray(values, dtype=float).ravel()
        if vector.shape != (len(self.parameters),):
            raise ParameterError(f"{where}: {vector.size} values for the "
                                 f"{len(self.parameters)} parameters of model {self.name}")
        return vector

    # ------------------------------------------------------------------ records
    def bind(self, record: Any, name: str | None = None) -> BoundRecord:
        """A record (a TimeHistory or a frame with ``time``) as the model reads it."""
        frame = record.frame if hasattr(record, "frame") else record
        if not isinstance(frame, pd.DataFrame):
            raise ParameterError(f"model {self.name}: a record must be a TimeHistory or a "
                                 f"DataFrame, not {type(record).__name__}")
        label = name or str(getattr(record, "provenance", {}).get("source", "record"))
        for kind, channels in (("input", self.inputs), ("output", self.outputs)):
            for channel in channels:
                if channel not in frame:
                    raise ParameterError(
                        f"model {self.name}: {kind} {channel!r} is not a channel of record "
                        f"{label}" + nearest(channel, [str(c) for c in frame.columns])
                        + f" (channels: {[c for c in frame.columns if c != 'time']})")
        if "time" not in frame:
            raise ParameterError(f"record {label}: no 'time' column")
        columns = {str(c): frame[c].to_numpy(dtype=float) for c in frame.columns}
        t = columns["time"]
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ParameterError(f"record {label}: time must increase (at least 2 samples)")
        u = np.column_stack([columns[c] for c in self.inputs]) if self.inputs \
            else np.zeros((len(t), 0))
        z = np.column_stack([columns[c] for c in self.outputs])
        offsets: dict[str, float] = {}
        if self.perturbation == "first":
            offsets = {c: float(columns[c][0]) for c in (*self.inputs, *self.outputs)}
            u = u - u[:1]
            z = z - z[:1]
        konst = self.backend.constants_of(columns)
        return BoundRecord(label, t, u, z, konst, self.backend.initial_of(columns, konst),
                           offsets)

    def initial_state(self, bound: BoundRecord,
                      given: Mapping[str, float] | None = None) -> FloatArray:
        """The initial state of a record: ``given`` by state, then the model's ``initial``,
        else 0."""
        given = given or {}
        return np.array([float(given.get(s, bound.initial.get(s, 0.0))) for s in self.states])

    # ------------------------------------------------------------------ simulation
    def run(self, theta: FloatArray, bound: BoundRecord, x0: FloatArray,
            sensitivities: tuple[IntArray, IntArray, int] | None = None,
            gain: FloatArray | None = None, kernel: str = "compiled") -> Simulation:
        """Integrate a bound record: outputs, states and (with ``sensitivities = (pcol,
        xcol, q)``: each parameter's and initial state's column of ``q``, -1 for none) the
        sensitivities; ``gain`` (n, ny) corrects the state towards the measurements
        (artificial stabilization). A value that is not finite is an error naming the
        equation and the time."""
        n, ny = len(self.states), len(self.outputs)
        pcol, xcol, q = sensitivities if sensitivities is not None else (
            np.full(len(self.parameters), -1, dtype=np.int64), np.full(n, -1, dtype=np.int64),
            0)
        g = np.zeros((0, ny)) if gain is None else np.asarray(gain, dtype=float)
        sim = self.backend.simulate(np.asarray(theta, dtype=float), bound.constants, bound.t,
                                    bound.u, np.asarray(x0, dtype=float), self.substeps,
                                    self.hold == "zoh", g, bound.z, pcol, xcol, q, kernel)
        if sim.status[0]:
            at = float(bound.t[int(sim.status[1])])
            raise ParameterError(f"{self.backend.describe_failure(sim.status)} is not finite "
                                 f"at t = {at:g} s of record {bound.name} (a division by zero, "
                                 "an overflow or a function outside its domain)")
        if q and not np.all(np.isfinite(sim.dY)):
            raise ParameterError(f"model {self.name}: the outputs' derivatives are not "
                                 f"finite on record {bound.name} (a square root, log or power "
                                 "at 0?)")
        return sim

    def simulate(self, theta: Mapping[str, float] | Sequence[float] | None, record: Any,
                 x0: Mapping[str, float] | None = None, kernel: str = "compiled") -> Any:
        """The outputs (and the states, as ``state_<name>``) over a record's time and inputs.

        Parameters
        ----------
        theta : mapping or sequence, optional
            Parameter values (by name, the others at their start values; or a vector).
        record : TimeHistory or DataFrame
            Time, the inputs, and the channels the constants and ``initial`` read.
        x0 : mapping, optional
            Initial states by name (over the model's ``initial``).

        Returns
        -------
        TimeHistory
            ``time``, the inputs and the outputs (as recorded: the first samples added back
            under ``perturbation = "first"``) and the states.
        """
        from hp115id.records.timehistory import TimeHistory

        bound = self.bind(record)
        sim = self.run(self.theta(theta), bound, self.initial_state(bound, x0), kernel=kernel)
        frame = pd.DataFrame({"time": bound.t})
        for i, c in enumerate(self.inputs):
            frame[c] = bound.u[:, i] + bound.offsets.get(c, 0.0)
        for i, c in enumerate(self.outputs):
            frame[c] = sim.Y[:, i] + bound.offsets.get(c, 0.0)
        for i, s in enumerate(self.states):
            frame[f"state_{s}"] = sim.X[:, i]
        units = dict(getattr(record, "units", {}))
        units = {c: units.get(c, "") for c in frame.columns}
        units["time"] = "s"
        return TimeHistory(frame, units, {"source": f"model {self.name}", "simulated": True,
                                          "record": bound.name})

    # ------------------------------------------------------------------ at a point
    def _point_args(self, x: Any, u: Any, theta: Any, record: Any
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        xv = self._vector(x, self.states, "x")
        uv = self._vector(u, self.inputs, "u")
        columns = None if record is None else {
            str(c): (record.frame if hasattr(record, "frame") else record)[c].to_numpy(float)
            for c in (record.frame if hasattr(record, "frame") else record).columns}
        return xv, uv, self.theta(theta), self.backend.constants_of(columns)

    def _vector(self, value: Any, names: Sequence[str], what: str) -> FloatArray:
        if value is None:
            return np.zeros(len(names))
        if isinstance(value, Mapping):
            unknown = [k for k in value if k not in names]
            if unknown:
                raise ParameterError(f"{what}: {unknown[0]!r} is not one of {list(names)}")
            return np.array([float(value.get(n, 0.0)) for n in names])
        vector = np.asarray(value, dtype=float).ravel()
        if vector.shape != (len(names),):
            raise ParameterError(f"{what}: {vector.size} values for {list(names)}")
        return vector

    def evaluate(self, x: Any = None, u: Any = None, theta: Any = None, record: Any = None
                 ) -> tuple[FloatArray, FloatArray]:
        """``(x', y)`` at a point (``x``, ``u`` by name or in order; ``record`` for the
        constants that read one)."""
        xv, uv, th, konst = self._point_args(x, u, theta, record)
        p = self.backend.point(xv, uv, 0.0, th, konst)
        return p.f, p.h

    def linearize(self, x: Any = None, u: Any = None, theta: Any = None, record: Any = None
                  ) -> Linearization:
        """``A, B, C, D`` about a point: exact where the model is written as equations."""
        xv, uv, th, konst = self._point_args(x, u, theta, record)
        p = self.backend.point(xv, uv, 0.0, th, konst, jacobians=True)
        assert p.fx is not None and p.fu is not None and p.hx is not None and p.hu is not None
        return Linearization(p.fx, p.fu, p.hx, p.hu)

    def __repr__(self) -> str:
        kind = "equations" if self.exact_derivatives else "functions"
        return (f"Model({self.name}: {kind}; states {list(self.states)}, inputs "
                f"{list(self.inputs)}, outputs {list(self.outputs)}, "
                f"{len(self.parameters)} parameters)")
