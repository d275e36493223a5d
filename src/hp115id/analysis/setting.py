"""A model held at fixed parameters, constants and inputs: the autonomous field ``x' = f(x)``
the limit-cycle analysis works on, its exact Jacobian, and its flow with the variational
equations (the monodromy matrix) by the model layer's compiled RK4.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.model import BoundRecord, Model
from hp115id.model.expressions import nearest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Flow:
    """The flow over one interval: the end state, the monodromy matrix ``M = dx(T)/dx0``, the
    end state's derivative in the varied parameter (if any) and the states at the steps."""

    end: FloatArray
    monodromy: FloatArray
    d_parameter: FloatArray | None
    samples: FloatArray


def _columns(record: Any) -> dict[str, FloatArray] | None:
    if record is None:
        return None
    frame = record.frame if hasattr(record, "frame") else record
    if not isinstance(frame, pd.DataFrame):
        raise ParameterError(f"record: a TimeHistory or a DataFrame, not {type(record).__name__}")
    return {str(c): frame[c].to_numpy(dtype=float) for c in frame.columns}


@dataclass(frozen=True)
class Setting:
    """A model at fixed parameters ``theta``, constants and inputs (see the module docstring).

    Build with :meth:`of`.
    """

    model: Model
    theta: FloatArray
    constants: FloatArray
    inputs: FloatArray

    @classmethod
    def of(cls, model: Model, theta: Mapping[str, float] | Any = None,
           inputs: Mapping[str, float] | None = None,
           constants: Mapping[str, float] | None = None, record: Any = None) -> Setting:
        """The model at ``theta`` (by name, the others at their start values), the ``inputs``
        held (by name, default 0) and the constants from ``record`` (for those that read one)
        overridden by ``constants`` (by name)."""
        if not isinstance(model, Model):
            raise ParameterError(f"model: an hp115id.Model, not {type(model).__name__}")
        vector = model.theta(_values(theta, model.parameters), "theta")
        u = np.zeros(len(model.inputs))
        for name, value in (inputs or {}).items():
            if name not in model.inputs:
                raise ParameterError(f"inputs: {name!r} is not an input of model {model.name}"
                                     + nearest(name, model.inputs)
                                     + f" (inputs: {list(model.inputs)})")
            u[model.inputs.index(name)] = float(value)
        try:
            konst = model.backend.constants_of(_columns(record))
        except ParameterError as exc:
            if record is None and "needs a record" in str(exc):
                raise ParameterError(f"model {model.name}: its constants read a record "
                                     "(first(), mean()): give record= or constants=") from None
            raise
        names = list(getattr(getattr(model.backend, "equations", None), "constants", ()))
        for name, value in (constants or {}).items():
            if name not in names:
                raise ParameterError(f"constants: {name!r} is not a constant of model "
                                     f"{model.name}" + nearest(name, names))
            konst[names.index(name)] = float(value)
        return cls(model, vector, konst, u)

    @property
    def states(self) -> tuple[str, ...]:
        return self.model.states

    def field(self, x: FloatArray) -> FloatArray:
        """``f(x)`` at the setting."""
        return self.model.backend.point(np.asarray(x, dtype=float), self.inputs, 0.0,
                                        self.theta, self.constants, which="f").f

    def jacobians(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``f(x)``, ``f_x``, ``f_u`` and ``f_theta`` (exact for a model written as
        equations)."""
        p = self.model.backend.point(np.asarray(x, dtype=float), self.inputs, 0.0, self.theta,
                                     self.constants, jacobians=True, which="f")
        assert p.fx is not None and p.fu is not None and p.fp is not None
        return p.f, p.fx, p.fu, p.fp

    def with_theta(self, name: str, value: float) -> Setting:
        """The setting with one parameter changed."""
        theta = self.theta.copy()
        theta[self.model.parameters.index(name)] = float(value)
        return Setting(self.model, theta, self.constants, self.inputs)

    def flow(self, x0: FloatArray, period_s: float, steps: int,
             parameter: str | None = None) -> Flow:
        """Integrate ``x' = f(x)`` from ``x0`` over ``period_s`` in ``steps`` RK4 steps, with
        the variational equations (and the derivative in ``parameter``)."""
        view = self.model.with_state_outputs().with_integration(hold="zoh", substeps=1)
        n = len(self.states)
        t = np.linspace(0.0, float(period_s), int(steps) + 1)
        u = np.tile(self.inputs, (len(t), 1))
        bound = BoundRecord("orbit", t, u, np.zeros((len(t), n)), self.constants, {}, {})
        pcol = np.full(len(self.theta), -1, dtype=np.int64)
        if parameter is not None:
            pcol[self.model.parameters.index(parameter)] = n
        q = n + (parameter is not None)
        sim = view.run(self.theta, bound, np.asarray(x0, dtype=float),
                       (pcol, np.arange(n, dtype=np.int64), q))
        end = sim.dY[-1]
        return Flow(sim.Y[-1].copy(), end[:, :n].copy(),
                    end[:, n].copy() if parameter is not None else None, sim.X)


def _values(theta: Any, parameters: tuple[str, ...]) -> Any:
    """An estimate result's values of the model's parameters by name (its initial states and
    per-record biases left out), or what was given."""
    estimates = getattr(theta, "estimates", None)
    if isinstance(estimates, Mapping):
        return {k: p["value"] for k, p in estimates.items() if k in parameters}
    return theta


def named_values(theta: Any, model: Model) -> dict[str, float]:
    """Parameter values by name: of a mapping, a vector in the model's order or an estimate
    result (its values of the model's parameters); none for None."""
    if theta is None:
        return {}
    estimates = getattr(theta, "estimates", None)
    if isinstance(estimates, Mapping):
        return {k: p["value"] for k, p in estimates.items() if k in model.parameters}
    if isinstance(theta, Mapping):
        return dict(theta)
    return dict(zip(model.parameters, np.asarray(theta, dtype=float).tolist(), strict=True))
