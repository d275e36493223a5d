"""Nonlinear models of our own with known parameters (:mod:`hp115id.model.examples`): output
error finds the truth within three standard errors, and over 50 noise seeds its scatter is
what the Cramer-Rao bounds say (0.7 to 1.4 of them); the EKF, the UKF and filter error find
it too, filter error where turbulence biases output error.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest

from hp115id.estimation.filter_error import FilterError
from hp115id.estimation.model_kalman import ModelExtendedKalman, ModelUnscentedKalman
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.model import Model
from hp115id.model import examples as ex

CASES: dict[str, tuple[Callable[[], ex.Example], Callable[..., pd.DataFrame],
                       dict[str, float]]] = {
    "longitudinal": (ex.longitudinal, ex.longitudinal_record,
                     {"V0": 100.0, "alpha0": 0.045, "theta0": 0.045, "q0": 0.0}),
    "wing rock": (ex.wing_rock, ex.wing_rock_record, {"phi0": np.radians(5.0), "p0": 0.0}),
    "stall": (ex.stall, ex.stall_record, {}),
    "stall with a separation state": (lambda: ex.stall(True), ex.stall_record, {"X0": 1.0}),
}


def fit(example: ex.Example, record: pd.DataFrame) -> StateSpaceOutputError:
    return StateSpaceOutputError(example.model, list(example.free), max_iter=100).fit(record)


@pytest.mark.parametrize("case", list(CASES))
def test_output_error_finds_the_truth(case: str) -> None:
    make, record, x0 = CASES[case]
    example = make()
    est = fit(example, record(example, seed=1))
    truth = {**example.truth, **x0}
    z = {k: (v - truth[k]) / est.stderr_[k] for k, v in est.params_.items()}
    print(case, {k: round(v, 2) for k, v in z.items()})
    assert est.fit_ is not None and est.fit_.converged
    assert max(abs(v) for v in z.values()) < 3.0
    assert not est.warnings_


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_scatter_over_50_seeds_is_the_cramer_rao_bound(case: str) -> None:
    """The standard deviation of 50 estimates (seeds 100-149) over the mean of their
    Cramer-Rao bounds: within 0.7-1.4 for every parameter (the measurement noise is white,
    so the conventional bound is the right one)."""
    make, record, _ = CASES[case]
    example = make()
    values, bounds = [], []
    for seed in range(100, 150):
        est = fit(example, record(example, seed=seed))
        values.append(list(est.params_.values()))
        bounds.append(list(est.stderr_.values()))
    ratio = np.std(values, axis=0, ddof=1) / np.mean(bounds, axis=0)
    names = list(est.params_)
    print(case, dict(zip(names, np.round(ratio, 2).tolist(), strict=True)))
    assert np.all((ratio > 0.7) & (ratio < 1.4)), dict(zip(names, ratio, strict=True))


@pytest.mark.parametrize("filter_class", [ModelExtendedKalman, ModelUnscentedKalman])
def test_kalman_filters_find_the_wing_rock_parameters(filter_class: type) -> None:
    """Both filters, with the parameters as augmented states, started 10 % off (the cubic
    stiffness a5 held at its value): within three of their own final standard deviations of
    the truth."""
    example = ex.wing_rock()
    record = ex.wing_rock_record(example, seed=2)
    names = ["a1", "a2", "a3", "a4", "b"]
    start = {**example.truth, **{n: 1.1 * example.truth[n] for n in names}}
    est = filter_class(example.model, names, start,
                       start_sd={n: 0.3 * abs(example.truth[n]) for n in names},
                       measurement_sd=example.noise_sd).fit(record)
    z = {k: (v - example.truth[k]) / est.stderr_[k] for k, v in est.params_.items()}
    print(filter_class.__name__, {k: round(v, 2) for k, v in z.items()})
    assert max(abs(v) for v in z.values()) < 3.0


def test_compiled_ekf_is_its_reference() -> None:
    example = ex.longitudinal()
    record = ex.longitudinal_record(example, seed=3, duration_s=4.0)
    names = ["CLa", "Cma", "Cmq", "Cmde"]
    fast = ModelExtendedKalman(example.model, names, measurement_sd=example.noise_sd
                               ).fit(record)
    slow = ModelExtendedKalman(example.model, names, measurement_sd=example.noise_sd,
                               kernel="reference").fit(record)
    for n in names:
        assert fast.params_[n] == pytest.approx(slow.params_[n], rel=1e-9)
        assert fast.stderr_[n] == pytest.approx(slow.stderr_[n], rel=1e-7)


def turbulent_wing_rock(seed: int) -> tuple[ex.Example, pd.DataFrame]:
    """The wing rock record with a random rolling moment (white, held over each 0.02-s
    sample, sd 1.5 rad/s^2) that the model does not know of."""
    example = ex.wing_rock()
    spec = example.model.spec
    assert spec is not None
    gusty = Model.from_spec(spec.model_copy(update={
        "inputs": ["da", "gust"], "equations": {**spec.equations,
                                                "p": f"{spec.equations['p']} + gust"}}))
    t = np.arange(0.0, 20.0, 0.02)
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({"time": t, "da": ex.multistep(t, 2.0, (0.3, 0.3), 0.05),
                          "gust": 1.5 * rng.standard_normal(t.size),
                          "phi": np.radians(5.0), "p": 0.0})
    clean = gusty.with_integration(hold="zoh").simulate(example.truth, frame).frame
    for o in ("phi", "p"):
        frame[o] = clean[o] + example.noise_sd[o] * rng.standard_normal(t.size)
    return example, frame.drop(columns="gust")


def test_filter_error_on_a_nonlinear_model_in_turbulence() -> None:
    """With a rolling-moment disturbance in the record, filter error on the nonlinear model
    (process noise on p) finds the derivatives within three standard errors, and nearer the
    truth than output error, which takes the disturbance for the parameters' doing."""
    example, record = turbulent_wing_rock(seed=4)
    names = ["a1", "a2", "a3", "a4", "b"]
    start = {n: example.truth[n] * 1.1 for n in names}
    fe = FilterError(example.model, names, ["p"], start,
                     measurement_sd=example.noise_sd).fit(record)
    oe = StateSpaceOutputError(example.model, [*names, "phi0", "p0"], start=start).fit(record)
    z_fe = {n: (fe.params_[n] - example.truth[n]) / fe.stderr_[n] for n in names}
    miss_fe = sum(abs(fe.params_[n] / example.truth[n] - 1) for n in names)
    miss_oe = sum(abs(oe.params_[n] / example.truth[n] - 1) for n in names)
    print("filter error z:", {k: round(v, 2) for k, v in z_fe.items()},
          f"relative misses: filter error {miss_fe:.3f}, output error {miss_oe:.3f}")
    assert max(abs(v) for v in z_fe.values()) < 3.0
    assert miss_fe < miss_oe
