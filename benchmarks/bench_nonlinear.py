"""Nonlinear models (hp115id.Model): output error to convergence on a 600-sample record of a
4-state, 7-output, 11-parameter longitudinal model against scipy.optimize.least_squares on a
plain-Python RK4 of the same model (the baseline, in this process), filter error, and the EKF
per sample (targets of the nonlinear-model issue: output error <= 0.2 s and >= 100 times the
baseline, filter error <= 1 s, the EKF <= 50 us per sample; FVSysID's ml_oem in GNU Octave
takes about 17 s of CPU on such a record, its ml_fem about 52 s).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from benchmarks.timing import best_of
from hp115id.estimation.filter_error import FilterError
from hp115id.estimation.model_kalman import ModelExtendedKalman
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.model import examples as ex

PARAMETERS = ("CL0", "CLa", "CLde", "CD0", "k", "Cm0", "Cma", "Cmq", "Cmde", "bias_ax",
              "bias_az")


def _plain_model(theta: np.ndarray, x0: list[float], de: np.ndarray, thrust: np.ndarray,
                 dt: float) -> np.ndarray:
    """The longitudinal model in plain Python (math, one sample at a time): RK4 with the
    inputs linear between samples, the 7 outputs at every sample."""
    CL0, CLa, CLde, CD0, k, Cm0, Cma, Cmq, Cmde, bax, baz = (float(v) for v in theta)
    rho, S, c, m, Iy, sigT, g = 1.225, 30.0, 1.2, 7500.0, 40000.0, 0.05, 9.80665

    def forces(V: float, alpha: float, q: float, e: float, T: float) -> tuple[float, ...]:
        qbar = 0.5 * rho * V * V
        CL = CL0 + CLa * alpha + CLde * e
        CD = CD0 + k * CL * CL
        Cm = Cm0 + Cma * alpha + Cmq * q * c / (2 * V) + Cmde * e
        return qbar * S * CL, qbar * S * CD, qbar * S * c * Cm / Iy

    def f(x: list[float], e: float, T: float) -> list[float]:
        V, alpha, theta_, q = x
        L, D, qdot = forces(V, alpha, q, e, T)
        return [(T * math.cos(alpha + sigT) - D) / m - g * math.sin(theta_ - alpha),
                q - (L + T * math.sin(alpha + sigT)) / (m * V) + g * math.cos(theta_ - alpha)
                / V, q, qdot]

    out = np.empty((len(de), 7))
    x = list(x0)
    for i in range(len(de)):
        V, alpha, theta_, q = x
        L, D, qdot = forces(V, alpha, q, de[i], thrust[i])
        out[i] = (V, alpha, theta_, q,
                  (L * math.sin(alpha) - D * math.cos(alpha) + thrust[i] * math.cos(sigT)) / m
                  + bax,
                  -(L * math.cos(alpha) + D * math.sin(alpha) + thrust[i] * math.sin(sigT)) / m
                  + baz, qdot)
        if i == len(de) - 1:
            break
        em, tm = 0.5 * (de[i] + de[i + 1]), 0.5 * (thrust[i] + thrust[i + 1])
        k1 = f(x, de[i], thrust[i])
        k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1, strict=True)], em, tm)
        k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2, strict=True)], em, tm)
        k4 = f([a + dt * b for a, b in zip(x, k3, strict=True)], de[i + 1], thrust[i + 1])
        x = [a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
             for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]
    return out


def _numpy_functions() -> tuple[Any, Any]:
    """The same model as python-control style functions ``f(t, x, u, p)``, ``h(t, x, u, p)``
    written with numpy, as a model ported from FVSysID's or SIDPAC's model files is."""
    rho, S, c, m, Iy, sigT, g = 1.225, 30.0, 1.2, 7500.0, 40000.0, 0.05, 9.80665

    def aero(x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> tuple[Any, ...]:
        V, alpha, _, q = x
        qbar = 0.5 * rho * V**2
        CL = p["CL0"] + p["CLa"] * alpha + p["CLde"] * u[0]
        CD = p["CD0"] + p["k"] * CL**2
        Cm = p["Cm0"] + p["Cma"] * alpha + p["Cmq"] * q * c / (2 * V) + p["Cmde"] * u[0]
        return qbar * S * CL, qbar * S * CD, qbar * S * c * Cm / Iy

    def f(t: float, x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> np.ndarray:
        V, alpha, theta, q = x
        L, D, qdot = aero(x, u, p)
        return np.array([(u[1] * np.cos(alpha + sigT) - D) / m - g * np.sin(theta - alpha),
                         q - (L + u[1] * np.sin(alpha + sigT)) / (m * V)
                         + g * np.cos(theta - alpha) / V, q, qdot])

    def h(t: float, x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> np.ndarray:
        V, alpha, theta, q = x
        L, D, qdot = aero(x, u, p)
        return np.array([V, alpha, theta, q,
                         (L * np.sin(alpha) - D * np.cos(alpha) + u[1] * np.cos(sigT)) / m
                         + p["bias_ax"],
                         -(L * np.cos(alpha) + D * np.sin(alpha) + u[1] * np.sin(sigT)) / m
                         + p["bias_az"], qdot])

    return f, h


def _numpy_rk4(f: Any, h: Any, p: dict[str, float], x0: np.ndarray, u: np.ndarray,
               dt: float) -> np.ndarray:
    """RK4 over the record with the inputs linear between samples, in a Python loop."""
    x, out = np.array(x0, dtype=float), np.empty((len(u), 7))
    for i in range(len(u)):
        out[i] = h(0.0, x, u[i], p)
        if i == len(u) - 1:
            break
        um = 0.5 * (u[i] + u[i + 1])
        k1 = f(0.0, x, u[i], p)
        k2 = f(0.0, x + 0.5 * dt * k1, um, p)
        k3 = f(0.0, x + 0.5 * dt * k2, um, p)
        k4 = f(0.0, x + dt * k3, u[i + 1], p)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return out


def _scipy_baseline(example: ex.Example, record: Any, style: str
                    ) -> tuple[float, np.ndarray, int]:
    """scipy.optimize.least_squares (its defaults: trust region, forward differences) on a
    plain-Python RK4 of the model, weighted by the noise sd: in floats and the math module
    (``style="floats"``, the fastest plain Python) or with numpy functions in
    python-control's convention (``"numpy"``, as a ported model file is)."""
    from scipy.optimize import least_squares

    outputs = ["V", "alpha", "theta", "q", "ax", "az", "qdot"]
    z = record[outputs].to_numpy()
    weights = 1.0 / np.array([example.noise_sd[o] for o in outputs])
    x0 = [float(record[s].iloc[0]) for s in ("V", "alpha", "theta", "q")]
    de, thrust = record["de"].to_numpy(), record["thrust"].to_numpy()
    dt = float(record["time"].iloc[1] - record["time"].iloc[0])

    f, h = _numpy_functions()
    u = np.column_stack([de, thrust])

    def residuals(theta: np.ndarray) -> np.ndarray:
        if style == "numpy":
            y = _numpy_rk4(f, h, dict(zip(PARAMETERS, theta, strict=True)), np.array(x0), u,
                           dt)
        else:
            y = _plain_model(theta, x0, de, thrust, dt)
        return ((y - z) * weights).ravel()

    start = np.array([example.model.start[p] for p in PARAMETERS])
    begin = time.perf_counter()
    fit = least_squares(residuals, start)
    simulations = int(fit.nfev) + int(fit.njev or 0) * len(PARAMETERS)
    return time.perf_counter() - begin, fit.x, simulations


def run() -> None:
    example = ex.longitudinal()
    record = ex.longitudinal_record(example, seed=1)
    model = example.model
    oe = StateSpaceOutputError(model, list(PARAMETERS))
    oe.fit(record)  # compile (or load) the kernels first
    ours_s, fitted = best_of(lambda: StateSpaceOutputError(model, list(PARAMETERS)).fit(record))
    assert fitted.fit_ is not None
    print(f"   output error, {len(record)} samples, 4 states, 7 outputs, {len(PARAMETERS)} "
          f"parameters: {ours_s:.3f} s, {fitted.fit_.iterations} iterations (target <= 0.2 s)")
    ours = np.array([fitted.params_[p] for p in PARAMETERS])
    se = np.array([fitted.stderr_[p] for p in PARAMETERS])
    for style, what in (("numpy", "numpy functions f(t, x, u, params), as ported model "
                                  "files are"),
                        ("floats", "floats and the math module, the fastest plain Python")):
        base_s, base_theta, simulations = _scipy_baseline(example, record, style)
        gap = np.max(np.abs(base_theta - ours) / se)
        print(f"   baseline: scipy least_squares on a plain-Python RK4 in {what}: "
              f"{base_s:.2f} s, {simulations} simulations; ratio {base_s / ours_s:.0f} "
              f"(target >= 100); estimates {gap:.2g} se from ours")
    fem_names = ["CLa", "Cma", "Cmq", "Cmde", "CD0", "k"]
    start = dict(example.truth)
    FilterError(model, fem_names, ["q"], start, measurement_sd=example.noise_sd).fit(record)
    fem_s, fem = best_of(lambda: FilterError(model, fem_names, ["q"], start,
                                             measurement_sd=example.noise_sd).fit(record))
    assert fem.fit_ is not None
    print(f"   filter error, {len(fem_names)} parameters and q_q: {fem_s:.3f} s, "
          f"{fem.fit_.iterations} iterations (target <= 1 s)")
    ekf_names = list(PARAMETERS)
    ekf = ModelExtendedKalman(model, ekf_names, start, measurement_sd=example.noise_sd)
    ekf.fit(record)
    ekf_s, _ = best_of(lambda: ModelExtendedKalman(model, ekf_names, start,
                                                   measurement_sd=example.noise_sd).fit(record))
    print(f"   EKF, 4 states + {len(ekf_names)} parameters: "
          f"{1e6 * ekf_s / len(record):.1f} us per sample (target <= 50 us)")
