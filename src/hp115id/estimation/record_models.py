"""One record as output error simulates it, for either kind of model.

:class:`LinearRecord` is a linear state-space model (a ``[models.NAME]`` section of
coefficient tables, :class:`~hp115id.estimation.state_space.StateSpaceModel`): exactly
discretised, batched over parameter sets, its sensitivities forward differences.
:class:`NonlinearRecord` is an :class:`hp115id.Model` (equations or functions): RK4 with the
exact sensitivities of the discrete solution. :func:`record_model` makes the right one, so
the estimator (:mod:`hp115id.estimation.output_error`) never asks which.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.estimation.model_spec import StateSpaceSpec
from hp115id.estimation.state_space import StateSpaceModel
from hp115id.model import Model, NonlinearModelSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: What output error accepts as a model.
AnyModel = StateSpaceSpec | NonlinearModelSpec | Model


class RecordModel(Protocol):
    """A model bound to one record (see the module docstring)."""

    stabilized: dict[str, float | str]

    @property
    def states(self) -> tuple[str, ...]: ...

    @property
    def outputs(self) -> tuple[str, ...]: ...

    @property
    def parameters(self) -> tuple[str, ...]: ...

    @property
    def start(self) -> dict[str, float]: ...

    @property
    def t(self) -> FloatArray: ...

    @property
    def z(self) -> FloatArray: ...

    @property
    def exact(self) -> bool: ...

    def predict(self, theta: FloatArray, x0: FloatArray) -> FloatArray: ...

    def sensitivities(self, theta: FloatArray, x0: FloatArray, pcol: IntArray, xcol: IntArray,
                      q: int) -> tuple[FloatArray, FloatArray]: ...

    def initial(self, state: str) -> float | None: ...

    def growth_warning(self, theta: FloatArray, outputs: FloatArray | None = None
                       ) -> str | None: ...


class _ModelNames:
    """The names a record model takes from its model (states, outputs, parameters, start)."""

    model: Any

    @property
    def states(self) -> tuple[str, ...]:
        return self.model.states

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.model.outputs

    @property
    def parameters(self) -> tuple[str, ...]:
        return self.model.parameters

    @property
    def start(self) -> dict[str, float]:
        return self.model.start


@dataclass
class LinearRecord(_ModelNames):
    """A linear state-space model on one record (perturbations as the model says)."""

    model: StateSpaceModel
    t: FloatArray
    w: FloatArray
    z: FloatArray
    hold: str
    kernel: str
    stabilized: dict[str, float | str] = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        return False

    def predict(self, theta: FloatArray, x0: FloatArray) -> FloatArray:
        """Outputs (P, n_out, N)."""
        return self.model.simulate(theta, self.t, self.w, x0, self.hold, kernel=self.kernel)

    def sensitivities(self, theta: FloatArray, x0: FloatArray, pcol: IntArray, xcol: IntArray,
                      q: int) -> tuple[FloatArray, FloatArray]:
        raise NotImplementedError("linear models use forward differences")

    def initial(self, state: str) -> float | None:
        """The first measured sample of a state that is an output, else None."""
        if state in self.model.outputs:
            return float(self.z[self.model.outputs.index(state), 0])
        return None

    def growth_warning(self, theta: FloatArray, outputs: FloatArray | None = None
                       ) -> str | None:
        """Whether the model at ``theta`` is unstable over the record (its eigenvalues;
        ``outputs`` is not needed)."""
        from hp115id.estimation.stabilization import growth_warning

        return growth_warning(self.model, theta, float(self.t[-1] - self.t[0]))


@dataclass
class NonlinearRecord(_ModelNames):
    """An :class:`hp115id.Model` on one record, with an artificial stabilization gain."""

    model: Model
    bound: Any
    gain: FloatArray | None
    kernel: str
    stabilized: dict[str, float | str] = field(default_factory=dict)

    @property
    def exact(self) -> bool:
        return True

    @property
    def t(self) -> FloatArray:
        return np.asarray(self.bound.t)

    @property
    def z(self) -> FloatArray:
        return np.asarray(self.bound.z).T

    def predict(self, theta: FloatArray, x0: FloatArray) -> FloatArray:
        """Outputs (P, n_out, N), one simulation per parameter set."""
        return np.stack([self.model.run(th, self.bound, x, gain=self.gain,
                                        kernel=self.kernel).Y.T
                         for th, x in zip(theta, x0, strict=True)])

    def sensitivities(self, theta: FloatArray, x0: FloatArray, pcol: IntArray, xcol: IntArray,
                      q: int) -> tuple[FloatArray, FloatArray]:
        """Outputs (n_out, N) and sensitivities (q, n_out, N)."""
        sim = self.model.run(theta, self.bound, x0, (pcol, xcol, q), self.gain, self.kernel)
        return sim.Y.T, np.transpose(sim.dY, (2, 1, 0))

    def initial(self, state: str) -> float | None:
        """The model's ``initial`` value, else the first sample of a same-named output."""
        if state in self.bound.initial:
            return float(self.bound.initial[state])
        if state in self.model.outputs:
            return float(self.bound.z[0, self.model.outputs.index(state)])
        return None

    def largest_real_part(self, theta: FloatArray) -> float:
        """The largest real part (1/s) of the model linearised at the record's start."""
        x0 = self.model.initial_state(self.bound)
        p = self.model.backend.point(x0, self.bound.u[0], float(self.t[0]), theta,
                                     self.bound.constants, jacobians=True)
        if p.fx is None or not len(self.model.states):
            return -math.inf
        return float(np.max(np.linalg.eigvals(p.fx).real))

    def growth_warning(self, theta: FloatArray, outputs: FloatArray | None = None
                       ) -> str | None:
        """A nonlinear model may be unstable about its start and bounded (a limit cycle):
        warn only when its simulation leaves the measurements' range tenfold. ``outputs``
        (N, n_out): the model's outputs at ``theta`` where the caller has them (a fit's
        residuals), else the record is simulated from the model's initial state."""
        if outputs is not None:
            y = np.asarray(outputs, dtype=float)
        else:
            x0 = self.model.initial_state(self.bound)
            try:
                y = self.model.run(theta, self.bound, x0, gain=self.gain,
                                   kernel=self.kernel).Y
            except ParameterError as exc:
                return f"the model's simulation fails ({exc})"
        z = np.asarray(self.bound.z)
        reach = np.max(np.abs(y - z[:1]), axis=0)
        measured = np.max(np.abs(z - z[:1]), axis=0) + 1e-12
        worst = int(np.argmax(reach / measured))
        if reach[worst] <= 10 * measured[worst]:
            return None
        return (f"the model's {self.model.outputs[worst]} departs from its start "
                f"{reach[worst] / measured[worst]:.3g} times as far as the measured one (an "
                "unstable model): use stabilization = \"artificial\", filter error or a "
                "Kalman filter")


def as_model(model: AnyModel, name: str = "model") -> StateSpaceSpec | Model:
    """A nonlinear section compiled to a :class:`Model`; the others as they are."""
    if isinstance(model, NonlinearModelSpec):
        return Model.from_spec(model, name)
    return model


def stabilization_gain(model: Model, bound: Any, value: float | None, sigma: float
                       ) -> tuple[FloatArray, dict[str, float | str]]:
    """FVSysID's artificial stabilization (eq. 9.37) for a nonlinear model: after each output,
    ``x <- x + G (z - y)`` on every state measured by an output of its own name, with
    ``G = 1 - exp(-k dt)`` (what a continuous pull ``k (z - x)`` does over one sample), ``k``
    the given value (1/s) or the larger of twice the start model's largest real part and
    ``1/T``."""
    measured = [s for s in model.states if s in model.outputs]
    if not measured:
        raise ParameterError(f"model {model.name}: artificial stabilization needs states "
                             "measured by outputs of the same name (none are)")
    t = np.asarray(bound.t)
    duration = float(t[-1] - t[0])
    k = value if value is not None else max(2.0 * max(sigma, 0.0), 1.0 / duration)
    dt = float(np.median(np.diff(t)))
    G = np.zeros((len(model.states), len(model.outputs)))
    for s in measured:
        G[model.states.index(s), model.outputs.index(s)] = 1.0 - math.exp(-k * dt)
    return G, {"method": "artificial", "gain": k, "states": ", ".join(measured)}


def record_model(model: StateSpaceSpec | Model, frame: pd.DataFrame, name: str, hold: str,
                 kernel: str, stabilization: str | None, stabilization_value: float | None,
                 start: Mapping[str, float]) -> RecordModel:
    """The model bound to one record, stabilized if asked."""
    if isinstance(model, Model):
        bound = model.bind(frame, name)
        record = NonlinearRecord(model, bound, None, kernel)
        if stabilization is None:
            return record
        if stabilization != "artificial":
            raise ParameterError(f"stabilization {stabilization!r}: a nonlinear model takes "
                                 "\"artificial\" (the state corrected towards the measured "
                                 "outputs)")
        theta = model.theta({k: v for k, v in start.items() if k in model.parameters})
        gain, detail = stabilization_gain(model, bound, stabilization_value,
                                          record.largest_real_part(theta))
        return NonlinearRecord(model, bound, gain, kernel, detail)
    linear = StateSpaceModel.build(model, frame, f"model ({name})")
    t, w, z = linear.data(frame, f"record {name}")
    if stabilization is None:
        return LinearRecord(linear, t, w, z, hold, kernel)
    from hp115id.estimation.stabilization import stabilize

    base = np.array([start.get(p, linear.start.get(p, 0.0)) for p in linear.parameters])
    done = stabilize(linear, frame, t, w, z, stabilization, base, stabilization_value)
    return LinearRecord(done.model, t, done.w, done.z, hold, kernel, done.detail)
