"""Nonlinear models of our own, with known parameters, and records simulated from them: the
truth that the nonlinear estimators are tested against (``tests/test_nonlinear_truth.py``),
the benchmarks and the user guide's examples use.

- :func:`longitudinal`: point-mass longitudinal motion with a rigid pitch degree of freedom,
  the dynamic pressure ``0.5 rho V^2``, thrust along ``alpha + sigma_T``, gravity through
  ``sin(theta - alpha)``, lift and drag rotated to body axes for the accelerometers (4 states,
  7 outputs, 11 parameters: the benchmark's model);
- :func:`wing_rock`: a slender wing's roll-only wing rock (Hsu and Lan's form, with the
  cross terms ``|phi| p`` and ``|p| p`` and a cubic stiffness): unstable about wings level,
  it settles into a limit cycle of 14.7 deg within about 10 s;
- :func:`stall`: the lift coefficient through stall by Kirchhoff's flow-separation point,
  quasi-steady (``X = X0(alpha - tau2 alpha')``, an output-only model, nonlinear in its
  parameters) or with the separation point as a state relaxing with a time constant that
  switches on the sign of alpha' (``where(alpha_dot > 0, ...)``).

The numbers are ours, chosen to be representative; nothing here is a published model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.model.model import Model

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Example:
    """A model with its true parameters and a record-design to simulate.

    Attributes
    ----------
    model : Model
        The model.
    truth : dict
        True parameter values (every parameter of the model).
    noise_sd : dict
        Measurement-noise standard deviation of each output.
    free : tuple of str
        The parameters an estimate frees: every parameter and the initial states
        (``<state>0``; the records' first samples are noisy, so fixing the initial state at
        them would bias the estimates).
    """

    model: Model
    truth: dict[str, float]
    noise_sd: dict[str, float]
    free: tuple[str, ...]

    def record(self, inputs: Mapping[str, FloatArray], t: FloatArray, seed: int | None = 0,
               initial: Mapping[str, float] | None = None) -> pd.DataFrame:
        """A record: the inputs, the outputs of the true model with white noise of
        ``noise_sd`` (``seed`` None: none), the initial states as the channels' first
        samples where the model's ``initial`` reads them."""
        frame = pd.DataFrame({"time": t, **{k: np.asarray(v, float) for k, v in inputs.items()}})
        for name, value in (initial or {}).items():
            frame[name] = float(value)
        for output in self.model.outputs:
            if output not in frame:
                frame[output] = 0.0
        clean = self.model.simulate(self.truth, frame).frame
        rng = np.random.default_rng(seed)
        for output in self.model.outputs:
            noise = rng.standard_normal(len(t)) * self.noise_sd[output] if seed is not None \
                else 0.0
            frame[output] = clean[output].to_numpy() + noise
        return frame


def multistep(t: FloatArray, start_s: float, widths_s: Sequence[float],
              amplitude: float) -> FloatArray:
    """A 3-2-1-1 style input: alternating steps of ``widths_s`` from ``start_s``."""
    out = np.zeros_like(t, dtype=float)
    edge, sign = start_s, 1.0
    for width in widths_s:
        out[(t >= edge) & (t < edge + width)] = sign * amplitude
        edge += width
        sign = -sign
    return out


def longitudinal() -> Example:
    """Longitudinal motion of a 7.5-t aircraft at about 100 m/s (see the module docstring)."""
    model = Model(
        states=["V", "alpha", "theta", "q"], inputs=["de", "thrust"],
        constants={"rho": 1.225, "S": 30.0, "c": 1.2, "m": 7500.0, "Iy": 40000.0,
                   "sigT": 0.05},
        define={"qbar": "0.5*rho*V**2", "CL": "CL0 + CLa*alpha + CLde*de",
                "CD": "CD0 + k*CL**2",
                "Cm": "Cm0 + Cma*alpha + Cmq*q*c/(2*V) + Cmde*de",
                "L": "qbar*S*CL", "D": "qbar*S*CD"},
        equations={
            "V": "(thrust*cos(alpha + sigT) - D)/m - g0*sin(theta - alpha)",
            "alpha": "q - (L + thrust*sin(alpha + sigT))/(m*V) + g0*cos(theta - alpha)/V",
            "theta": "q",
            "q": "qbar*S*c*Cm/Iy"},
        outputs={"V": "V", "alpha": "alpha", "theta": "theta", "q": "q",
                 "ax": "(L*sin(alpha) - D*cos(alpha) + thrust*cos(sigT))/m + bias_ax",
                 "az": "-(L*cos(alpha) + D*sin(alpha) + thrust*sin(sigT))/m + bias_az",
                 "qdot": "qbar*S*c*Cm/Iy"},
        initial={"V": "first(V)", "alpha": "first(alpha)", "theta": "first(theta)",
                 "q": "first(q)"},
        start={"CL0": 0.15, "CLa": 4.5, "CLde": 0.4, "CD0": 0.03, "k": 0.05,
               "Cm0": 0.02, "Cma": -0.6, "Cmq": -12.0, "Cmde": -1.2},
        name="longitudinal")
    truth = {"CL0": 0.12, "CLa": 5.2, "CLde": 0.35, "CD0": 0.025, "k": 0.06, "Cm0": 0.035,
             "Cma": -0.7, "Cmq": -15.0, "Cmde": -1.1, "bias_ax": 0.05, "bias_az": -0.1}
    noise = {"V": 0.1, "alpha": 0.002, "theta": 0.001, "q": 0.002, "ax": 0.05, "az": 0.1,
             "qdot": 0.01}
    return Example(model, truth, noise, (*truth, "V0", "alpha0", "theta0", "q0"))


def longitudinal_record(example: Example, seed: int | None = 0, duration_s: float = 12.0,
                        dt_s: float = 0.02) -> pd.DataFrame:
    """An elevator 3-2-1-1 and a thrust step from near trim at 100 m/s (600 samples)."""
    t = np.arange(0.0, duration_s, dt_s)
    de = multistep(t, 1.0, (1.5, 1.0, 0.5, 0.5), 0.03)
    thrust = np.where(t >= 6.0, 12000.0, 9000.0)
    return example.record({"de": de, "thrust": thrust}, t, seed,
                          {"V": 100.0, "alpha": 0.045, "theta": 0.045, "q": 0.0})


def wing_rock() -> Example:
    """Roll-only wing rock of a slender wing (see the module docstring). The start values are
    a few per cent from the truth in the frequency (``a1``): output error on the record's 16
    cycles follows a phase error of about a radian at most, so the frequency must start
    within a few per cent (equation error or the record's own frequency give it so); 10 %
    off, 4 fits in 50 end in another minimum."""
    pdot = "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p + a5*phi**3 + b*da"
    model = Model(states=["phi", "p"], inputs=["da"],
                  equations={"phi": "p", "p": pdot},
                  outputs={"phi": "phi", "p": "p"},
                  initial={"phi": "first(phi)", "p": "first(p)"},
                  start={"a1": -26.0, "a2": 0.7, "a3": -2.6, "a4": -0.35, "a5": 7.0,
                         "b": 9.0},
                  name="wing_rock")
    truth = {"a1": -26.7, "a2": 0.765, "a3": -2.92, "a4": -0.4, "a5": 8.0, "b": 10.0}
    return Example(model, truth, {"phi": 0.005, "p": 0.02}, (*truth, "phi0", "p0"))


def wing_rock_record(example: Example, seed: int | None = 0, duration_s: float = 20.0,
                     dt_s: float = 0.02) -> pd.DataFrame:
    """Released at 5 deg of bank with an aileron doublet: the motion grows into the cycle."""
    t = np.arange(0.0, duration_s, dt_s)
    da = multistep(t, 2.0, (0.3, 0.3), 0.05)
    return example.record({"da": da}, t, seed, {"phi": np.radians(5.0), "p": 0.0})


def stall(state: bool = False) -> Example:
    """The lift coefficient through stall by the flow-separation point ``X``: quasi-steady
    (outputs only) or, with ``state``, ``X`` a state relaxing to its static value with a
    time constant ``tau_up`` while alpha rises and ``tau_down`` while it falls."""
    cl = "CLa*((1 + sqrt(max(X, 0)))/2)**2*alpha"
    static = "0.5*(1 - tanh(a1*(alpha - tau2*alpha_dot - astar)))"
    if not state:
        model = Model(inputs=["alpha", "alpha_dot"], define={"X": static},
                      outputs={"CL": cl + " + CL0"},
                      start={"CLa": 4.0, "a1": 20.0, "astar": 0.3, "tau2": 0.0, "CL0": 0.0},
                      name="stall")
        truth = {"CLa": 4.8, "a1": 28.0, "astar": 0.33, "tau2": 0.08, "CL0": 0.02}
        return Example(model, truth, {"CL": 0.01}, tuple(truth))
    model = Model(states=["X"], inputs=["alpha", "alpha_dot"],
                  define={"X0": static, "tau1": "where(alpha_dot > 0, tau_up, tau_down)"},
                  equations={"X": "(X0 - X)/tau1"},
                  outputs={"CL": cl + " + CL0"}, initial={"X": 1.0},
                  start={"CLa": 4.0, "a1": 20.0, "astar": 0.3, "tau2": 0.0, "CL0": 0.0,
                         "tau_up": 0.2, "tau_down": 0.2},
                  name="stall_dynamic")
    truth = {"CLa": 4.8, "a1": 28.0, "astar": 0.33, "tau2": 0.05, "CL0": 0.02,
             "tau_up": 0.35, "tau_down": 0.12}
    return Example(model, truth, {"CL": 0.01}, (*truth, "X0"))


def stall_record(example: Example, seed: int | None = 0, duration_s: float = 30.0,
                 dt_s: float = 0.02) -> pd.DataFrame:
    """Pitch oscillations through stall: alpha from 0.05 to 0.55 rad at 0.2-0.5 Hz."""
    t = np.arange(0.0, duration_s, dt_s)
    w = 2 * np.pi * (0.2 + 0.3 * t / duration_s)
    phase = np.cumsum(w) * dt_s
    alpha = 0.3 - 0.25 * np.cos(phase)
    alpha_dot = 0.25 * np.sin(phase) * w
    return example.record({"alpha": alpha, "alpha_dot": alpha_dot}, t, seed)
