"""Output error on unstable systems (Jategaonkar, ch. 9): plain output error integrates the
model's equations, and an unstable model's simulation grows without bound, so the cost
surface is ill-conditioned and Gauss-Newton diverges or stalls. Three remedies, each a
transformation of the compiled model and the record's data before the usual fit (the
parameters keep their meaning):

``"decoupling"`` (equation decoupling)
    In each state equation the *other* states are replaced by their measurements, which enter
    as inputs: ``x_i' = a_ii x_i + sum_(j != i) a_ij z_j + b_i u``. Each equation is then a
    scalar system, stable when ``a_ii < 0``. Needs every state measured.
``"artificial"`` (stabilized output error)
    The measured states pull the simulation back:
    ``x' = A x + B u + K (z_x - x)``, ``K = k I`` with ``k`` fixed (default: twice the largest
    real part of the start model's eigenvalues, at least ``1/T``), so ``A - K`` is stable.
    Needs every state measured.
``"eigen"`` (eigenvalue transformation)
    With ``x~ = x exp(-s t)`` the model becomes ``x~' = (A - s I) x~ + B u~``, whose
    eigenvalues are shifted left by ``s`` (default: twice the start model's largest real part
    plus ``1/T``: the start model is usually less unstable than the aircraft); the outputs and
    inputs (and the constant of the biases) are transformed likewise, ``z~ = z exp(-s t)``.
    The residuals' weight then decays over the record.

:func:`growth_warning` says when plain output error is on an unstable model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.estimation.state_space import StateSpaceModel

FloatArray = NDArray[np.float64]
STABILIZATIONS = ("decoupling", "artificial", "eigen")


@dataclass(frozen=True)
class Stabilized:
    """A model and data transformed for output error.

    Attributes
    ----------
    model : StateSpaceModel
        The transformed model (extra inputs ``<state>_measured`` for decoupling and
        artificial stabilization; the diagonal shifted for the eigenvalue transformation).
    w, z : ndarray
        Its inputs (with the constant) and measured outputs.
    detail : dict
        What was done (``method``, ``gain`` or ``shift`` in 1/s).
    """

    model: StateSpaceModel
    w: FloatArray
    z: FloatArray
    detail: dict[str, float | str]


def largest_real_part(model: StateSpaceModel, theta: FloatArray) -> float:
    """The largest real part (1/s) of the eigenvalues of ``A(theta)``."""
    Ceq, _ = model.matrices(theta)
    return float(np.max(np.linalg.eigvals(Ceq[0][:, :len(model.states)]).real))


def growth_warning(model: StateSpaceModel, theta: FloatArray, duration_s: float) -> str | None:
    """A warning when the model at ``theta`` is unstable enough to grow by more than a factor
    10 over the record, else None."""
    sigma = largest_real_part(model, theta)
    if sigma <= 0 or sigma * duration_s < math.log(10.0):
        return None
    return (f"the model is unstable (largest eigenvalue real part {sigma:.3g} 1/s): its "
            f"simulation grows by a factor {math.exp(min(sigma * duration_s, 700)):.3g} over "
            f"the {duration_s:g}-s record, and plain output error is ill-conditioned; use "
            "stabilization = \"decoupling\", \"artificial\" or \"eigen\" in [estimate.oe], "
            "filter error or a Kalman filter")


def stabilize(model: StateSpaceModel, record: pd.DataFrame, t: FloatArray, w: FloatArray,
              z: FloatArray, how: str, theta_start: FloatArray, value: float | None = None
              ) -> Stabilized:
    """Transform ``model`` and the record's data (``t, w, z`` from :meth:`StateSpaceModel.
    data`) by ``how`` (:data:`STABILIZATIONS`); ``value`` is the gain (artificial) or the
    shift (eigen) in 1/s, default from the start model ``theta_start``."""
    if how not in STABILIZATIONS:
        raise ParameterError(f"stabilization must be one of {', '.join(STABILIZATIONS)}, "
                             f"got {how!r}")
    if not model.is_linear:
        raise ParameterError(f"stabilization {how!r} needs a model linear in the states")
    duration = float(t[-1] - t[0])
    sigma = max(largest_real_part(model, theta_start), 0.0)
    if how == "eigen":
        shift = value if value is not None else 2.0 * sigma + 1.0 / duration
        return _eigen(model, t, w, z, shift)
    measured = _measured_states(model, record)
    if how == "decoupling":
        return _decoupled(model, w, z, measured)
    gain = value if value is not None else max(2.0 * sigma, 1.0 / duration)
    return _artificial(model, w, z, measured, gain)


def _measured_states(model: StateSpaceModel, record: pd.DataFrame) -> FloatArray:
    missing = [s for s in model.states if s not in record]
    if missing:
        raise ParameterError(f"stabilization: state(s) {missing} are not measured channels "
                             f"of the record (channels: {list(record.columns)})")
    x = np.stack([record[s].to_numpy(dtype=float) for s in model.states])
    return x - x[:, :1] if model.perturbation == "first" else x


def _with_measured_inputs(model: StateSpaceModel, eq_extra: FloatArray,
                          eq_grad_extra: FloatArray, eq0: FloatArray, eq_grad: FloatArray
                          ) -> StateSpaceModel:
    """The model with the measured states as inputs after the record's inputs (before the
    constant): ``eq_extra`` (n, n) and ``eq_grad_extra`` (P, n, n) are their columns."""
    n, m = len(model.states), len(model.inputs)
    cut = n + m

    def insert(C: FloatArray, extra: FloatArray) -> FloatArray:
        return np.concatenate([C[..., :cut], extra, C[..., cut:]], axis=-1)

    zeros_out = np.zeros((*model.out0.shape[:-1], n))
    zeros_out_grad = np.zeros((*model.out_grad.shape[:-1], n))
    names = tuple(f"{s}_measured" for s in model.states)
    return replace(model, inputs=(*model.inputs, *names),
                   signals=(*model.signals[:cut], *names, *model.signals[cut:]),
                   eq0=insert(eq0, eq_extra), eq_grad=insert(eq_grad, eq_grad_extra),
                   out0=insert(model.out0, zeros_out),
                   out_grad=insert(model.out_grad, zeros_out_grad))


def _extended_inputs(model: StateSpaceModel, w: FloatArray, measured: FloatArray
                     ) -> FloatArray:
    m = len(model.inputs)
    return np.vstack([w[:m], measured, w[m:]])


def _decoupled(model: StateSpaceModel, w: FloatArray, z: FloatArray, measured: FloatArray
               ) -> Stabilized:
    n = len(model.states)
    off = ~np.eye(n, dtype=bool)
    eq0, eq_grad = model.eq0.copy(), model.eq_grad.copy()
    extra = np.where(off, eq0[:, :n], 0.0)
    extra_grad = np.where(off, eq_grad[:, :, :n], 0.0)
    eq0[:, :n] = np.where(off, 0.0, eq0[:, :n])
    eq_grad[:, :, :n] = np.where(off, 0.0, eq_grad[:, :, :n])
    stabilized = _with_measured_inputs(model, extra, extra_grad, eq0, eq_grad)
    return Stabilized(stabilized, _extended_inputs(model, w, measured), z,
                      {"method": "decoupling"})


def _artificial(model: StateSpaceModel, w: FloatArray, z: FloatArray, measured: FloatArray,
                gain: float) -> Stabilized:
    n = len(model.states)
    eq0 = model.eq0.copy()
    eq0[:, :n] -= gain * np.eye(n)
    stabilized = _with_measured_inputs(model, gain * np.eye(n),
                                       np.zeros((len(model.parameters), n, n)), eq0,
                                       model.eq_grad)
    return Stabilized(stabilized, _extended_inputs(model, w, measured), z,
                      {"method": "artificial", "gain": gain})


def _eigen(model: StateSpaceModel, t: FloatArray, w: FloatArray, z: FloatArray,
           shift: float) -> Stabilized:
    n = len(model.states)
    eq0 = model.eq0.copy()
    eq0[:, :n] -= shift * np.eye(n)
    decay = np.exp(-shift * (t - t[0]))
    return Stabilized(replace(model, eq0=eq0), w * decay, z * decay,
                      {"method": "eigen", "shift": shift})
