"""Records with known truth for checking the estimators: the paper's linear model flown with
orthogonal multisines, every state and ``ay`` recorded, and instrument noise added by seed.
The tests and ``make bench`` (the Monte Carlo scatter against the standard errors) use them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from hp115id.aircraft import FlightCondition
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.state_space import StateSpaceModel, StateSpaceSpec
from hp115id.input_design import design_multisine

#: white measurement noise (sd, SI) the checks add
INSTRUMENT_NOISE = {"beta": 0.002, "p": 0.005, "r": 0.003, "phi": 0.003, "psi": 0.003,
                    "ay": 0.05}


@dataclass(frozen=True)
class SyntheticRecord:
    """A noiseless record, the model spec that made it and the truth of its parameters."""

    spec: StateSpaceSpec
    frame: pd.DataFrame
    truth: dict[str, float]

    def noisy(self, seed: int, noise_sd: dict[str, float] | None = None) -> pd.DataFrame:
        """The record with noise (:func:`with_noise`)."""
        return with_noise(self.frame, seed, noise_sd)


def with_noise(frame: pd.DataFrame, seed: int, noise_sd: dict[str, float] | None = None
               ) -> pd.DataFrame:
    """``frame`` with white noise of ``noise_sd`` (default :data:`INSTRUMENT_NOISE`) drawn
    from ``seed``."""
    rng = np.random.default_rng(seed)
    out = frame.copy()
    for channel, sd in (noise_sd or INSTRUMENT_NOISE).items():
        out[channel] = out[channel] + sd * rng.standard_normal(len(out))
    return out


def multisine_record(fc: FlightCondition, duration_s: float = 30.0, dt_s: float = 0.05,
                     amplitude_deg: float = 3.0) -> SyntheticRecord:
    """The paper's linear model at ``fc`` flown with orthogonal multisines on aileron and
    rudder (0.1-1.5 Hz), noiseless; flown on a time base 5 times finer than it is recorded
    (inputs linear in between), as an aircraft flies between its samples."""
    spec = hp115_spec(fc, linear=True)
    fine = 5
    design = design_multisine(("aileron", "rudder"), (0.1, 1.5), duration_s, dt_s / fine,
                              amplitude_deg)
    t = np.arange(0.0, duration_s + 1e-9, dt_s / fine)
    u = np.vstack([np.interp(t, design.time_s, s, period=duration_s)
                   for s in design.signals_rad])
    outputs = {s: {s: 1.0} for s in spec.states} | {"ay": spec.outputs["ay"]}
    model = StateSpaceModel.build(spec.model_copy(update={"outputs": outputs}))
    theta = np.array([model.start.get(p, 0.0) for p in model.parameters])
    y = model.simulate(theta, t, np.vstack([u, np.ones(len(t))]))[0][:, ::fine]
    frame = pd.DataFrame({"time": t[::fine], **{o: y[i] for i, o in enumerate(model.outputs)},
                          "da": u[0, ::fine], "dr": u[1, ::fine]})
    return SyntheticRecord(spec, frame, dict(zip(model.parameters, theta.tolist(), strict=True)))
