"""The Dutch-roll root of a small-amplitude record, with its uncertainty, for Fig. 12: by the
time-vector method's phasor fit (:func:`~hp115id.estimation.time_vector.free_oscillation_root`)
or by output error on the paper's linear model (this module: the seven linear derivatives and
the initial state fitted to the whole record, input and free oscillation (the free oscillation
alone does not determine them all), the root of the estimated model's state matrix, its
standard deviations by the delta method from the Cramer-Rao covariance, corrected for
coloured residuals)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from hp115id.aircraft import FlightCondition
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.state_space import StateSpaceModel

LINEAR = ("y1", "l1", "n1", "lp", "lr", "np", "nr")


def dutch_roll_root(model: StateSpaceModel, theta: np.ndarray) -> complex:
    """The complex root with the largest imaginary part of ``A(theta)`` (the Dutch roll)."""
    Ceq, _ = model.matrices(theta)
    values = np.linalg.eigvals(Ceq[0][:, :len(model.states)])
    return complex(values[int(np.argmax(values.imag))])


def output_error_root(record: pd.DataFrame, fc: FlightCondition) -> dict[str, float]:
    """The Dutch-roll root of a record (its input and the free oscillation after it) by output
    error on the paper's linear model at ``fc``: real part (1/s) and frequency (Hz) with
    their standard deviations."""
    piece = record
    spec = hp115_spec(fc, linear=True)
    free = [*LINEAR, "beta0", "p0", "r0", "phi0"]
    fit = StateSpaceOutputError(spec, free, hold="zoh").fit(piece)
    model = StateSpaceModel.build(spec, piece)
    theta = np.array([fit.params_.get(p, model.start.get(p, 0.0)) for p in model.parameters])
    names = list(LINEAR)
    cov = np.asarray(fit.fit_.cov_corrected if fit.fit_ is not None else np.nan)
    index = [list(fit.params_).index(n) for n in names]
    C = cov[np.ix_(index, index)]
    root = dutch_roll_root(model, theta)
    J = np.empty((2, len(names)))
    for j, name in enumerate(names):
        k = model.parameters.index(name)
        h = 1e-6 * max(abs(theta[k]), 1e-3)
        step = theta.copy()
        step[k] += h
        d = (dutch_roll_root(model, step) - root) / h
        J[:, j] = d.real, d.imag / (2 * math.pi)
    sd = np.sqrt(np.diag(J @ C @ J.T))
    return {"real_part": root.real, "real_part_sd": float(sd[0]),
            "frequency_hz": root.imag / (2 * math.pi), "frequency_hz_sd": float(sd[1])}
