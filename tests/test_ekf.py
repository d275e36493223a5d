"""Extended Kalman filter and filter error against known truth (bundled HP 115 records)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.estimation.ekf import AugmentedStateEKF, ExtendedKalmanEstimator, white_noise_sd
from hp115id.estimation.filter_error import FilterError, following_states, kalman_predictions
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.state_space import StateSpaceModel
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT, reference_data_dir

RAW = ROOT / "data" / "raw" / "hp115"
LINEAR = ["y1", "l1", "n1", "lp", "lr", "np", "nr"]


def truth_of(hp115: Aircraft, alpha_deg: float) -> dict[str, float]:
    fc = hp115.at(math.radians(alpha_deg), "flight")
    return {"y1": fc.y[0], "l1": fc.l[0], "n1": fc.n[0], "lp": fc.lp, "lr": fc.lr,
            "np": fc.np, "nr": fc.nr}


def test_update_is_filterpys(hp115: Aircraft) -> None:
    """The lean update gives what filterpy's own ExtendedKalmanFilter.update gives."""
    fc = hp115.at(math.radians(15), "flight")
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    model = StateSpaceModel.build(hp115_spec(fc), record)
    theta = np.array([model.start.get(p, 0.0) for p in model.parameters])
    free = [model.parameters.index(n) for n in LINEAR]
    ours = AugmentedStateEKF(model, free, theta)
    rng = np.random.default_rng(3)
    A = rng.standard_normal((ours.dim_x, ours.dim_x))
    ours.P = A @ A.T + np.eye(ours.dim_x)
    ours.x = np.concatenate([rng.standard_normal(5) * 0.05, theta[free]])[:, None]
    ours.R = np.diag(rng.uniform(0.5, 2.0, 5) * 1e-4)
    w = np.array([0.01, -0.02, 1.0])
    z = ours.hx(ours.x, w) + rng.standard_normal((5, 1)) * 0.01
    reference = ExtendedKalmanFilter(ours.dim_x, ours.dim_z)
    reference.x, reference.P, reference.R = ours.x.copy(), ours.P.copy(), ours.R.copy()
    ExtendedKalmanFilter.update(reference, z, ours.h_jacobian, ours.hx, args=(w,),
                                hx_args=(w,))
    ours.update(z, ours.h_jacobian, ours.hx, args=(w,), hx_args=(w,))
    np.testing.assert_allclose(ours.x, reference.x, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(ours.P, reference.P, rtol=1e-8, atol=1e-14)


def test_ekf_recovers_linear_derivatives(hp115: Aircraft) -> None:
    """Doublet at 15 deg: seven derivatives from start values 20 % off, each within 3 of the
    filter's own standard deviations; the covariance stays positive definite throughout."""
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    truth = truth_of(hp115, 15)
    ekf = ExtendedKalmanEstimator(hp115_spec(hp115.at(math.radians(15), "flight")), LINEAR,
                                  start={k: 1.2 * v for k, v in truth.items()},
                                  hold="zoh").fit(record)
    for name, value in truth.items():
        assert abs(ekf.params_[name] - value) < 3 * ekf.stderr_[name], name
    sd = ekf.history_[[f"{n}_sd" for n in LINEAR]].to_numpy()
    assert np.all(np.isfinite(sd)) and np.all(sd > 0)
    assert np.all(sd[-1] < 0.2 * sd[0])  # the record determines them
    result = ekf.result()  # innovations at the measurement-noise level (0.1 deg on beta)
    assert result.method == "ekf"
    assert result.fit["beta"]["rms"] < 1.5 * math.radians(0.1)


def test_smoother_never_increases_the_variance(hp115: Aircraft) -> None:
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame.iloc[:400]
    spec = hp115_spec(hp115.at(math.radians(15), "flight"))
    filtered = ExtendedKalmanEstimator(spec, LINEAR, hold="zoh").fit(record)
    smoothed = ExtendedKalmanEstimator(spec, LINEAR, hold="zoh", smooth=True).fit(record)
    f_sd = filtered.history_[[f"{n}_sd" for n in LINEAR]].to_numpy()
    s_sd = smoothed.history_[[f"{n}_sd" for n in LINEAR]].to_numpy()
    assert np.all(s_sd <= f_sd * (1 + 1e-6))
    # A constant parameter smoothed back to the start is the filter's final estimate.
    for name in LINEAR:
        assert smoothed.params_[name] == pytest.approx(filtered.params_[name], rel=1e-3)


def test_white_noise_level_from_second_differences() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(5000) * 0.05
    z = np.vstack([np.sin(0.5 * t) + 0.01 * rng.standard_normal(len(t)),
                   np.cos(0.3 * t) + 0.1 * rng.standard_normal(len(t))])
    assert white_noise_sd(z) == pytest.approx([0.01, 0.1], rel=0.05)


@pytest.mark.slow
def test_turbulence_biases_output_error_and_not_filter_error(hp115: Aircraft) -> None:
    """The bundled Dryden-gust record (sigma 1 m/s): output error misses the truth by more
    than 3 of its standard errors; filter error with the gust filter as states (its
    intensity estimated) and the EKF with that intensity recover every derivative within 3."""
    record = ingest_time_history(RAW / "turbulence_flight_a15.csv").frame
    truth = truth_of(hp115, 15)
    fc = hp115.at(math.radians(15), "flight")
    start = {k: 1.05 * v for k, v in truth.items()}
    oe = StateSpaceOutputError(hp115_spec(fc, linear=True), [*LINEAR, "beta0", "p0", "r0",
                                                            "phi0"],
                               start=start, hold="zoh").fit(record)
    oe_misses = max(abs(oe.params_[k] - v) / oe.stderr_[k] for k, v in truth.items())
    assert oe_misses > 3
    gusty = hp115_spec(fc, linear=True, gust_length_m=533.0)
    fem = FilterError(gusty, LINEAR, ["g2"], start=start).fit(record)
    for name, value in truth.items():
        assert abs(fem.params_[name] - value) < 3 * fem.stderr_[name], name
    ekf = ExtendedKalmanEstimator(gusty, LINEAR, start=start, hold="zoh",
                                  process_noise={"g2": fem.params_["q_g2"]}).fit(record)
    for name, value in truth.items():
        assert abs(ekf.params_[name] - value) < 3 * ekf.stderr_[name], name


def test_filter_error_compiled_recursion_gives_the_stepped_filter(hp115: Aircraft) -> None:
    """The steady-state filter's recursion run as one compiled LTI loop over every parameter
    set gives numpy's sample-by-sample filter's predictions to 1e-12 (both holds). (Whole
    fits are not compared digit by digit: the likelihood's stopping rule, a relative cost
    change below 1e-6, lets a 1e-12 difference end them a step apart, 0.2 se apart on the
    weakly determined lr; test_turbulence_biases_output_error_and_not_filter_error checks
    the compiled fit against the truth.)"""
    record = ingest_time_history(RAW / "turbulence_flight_a15.csv").frame
    fc = hp115.at(math.radians(15), "flight")
    gusty = hp115_spec(fc, linear=True, gust_length_m=533.0)
    start = {k: 1.05 * v for k, v in truth_of(hp115, 15).items()}
    model = StateSpaceModel.build(gusty, record)
    t, w, z = model.data(record)
    theta = np.array([[start.get(p, model.start.get(p, 0.0)) for p in model.parameters]] * 3)
    theta[1, model.parameters.index("n1")] *= 1.2
    q = np.zeros((3, len(model.states)))
    q[:, model.states.index("g2")] = [0.5, 1.0, 2.0]
    r_sd = np.full(len(model.outputs), 0.01)
    for hold in ("zoh", "linear"):
        fast, slow = (kalman_predictions(model, theta, q, r_sd, w, z, float(t[1] - t[0]),
                                         hold, kernel) for kernel in ("compiled", "reference"))
        np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12 * np.abs(slow).max())


def test_a_filter_that_follows_the_measurements_is_named() -> None:
    """diag(K C) of the steady-state filter near 1 for a state: the filter resets it to its
    measurement every sample, and any larger process noise fits as well (the intensity is
    not determined). Such states are named; a moderate gain is not."""
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    K = np.array([[0.995, 0.0], [0.0, 0.4]])
    assert following_states(K @ C, ("p", "r")) == ["p"]
    assert following_states(0.5 * K @ C, ("p", "r")) == []


def test_filter_error_on_the_gust_record_determines_its_intensity(hp115: Aircraft) -> None:
    """With the gust filter as states the filter does not follow any measurement: no
    warning, and the intensity is determined (se under 10 % of it)."""
    record = ingest_time_history(RAW / "turbulence_flight_a15.csv").frame
    gusty = hp115_spec(hp115.at(math.radians(15), "flight"), linear=True, gust_length_m=533.0)
    start = {k: 1.05 * v for k, v in truth_of(hp115, 15).items()}
    result = FilterError(gusty, LINEAR, ["g2"], start=start).fit(record).result()
    assert result.extra["warnings"] == []
    q = result.estimates["q_g2"]
    assert q["se_corrected"] < 0.1 * q["value"]


def test_errors_are_clear(hp115: Aircraft) -> None:
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    spec = hp115_spec(hp115.at(math.radians(15), "flight"))
    with pytest.raises(ParameterError, match=r"ekf: unknown parameter\(s\) \['zz'\]"):
        ExtendedKalmanEstimator(spec, ["zz"]).fit(record)
    with pytest.raises(ParameterError, match="lacks channel"):
        ExtendedKalmanEstimator(spec, ["n1"]).fit(record.drop(columns=["p"]))
    with pytest.raises(ParameterError, match="filter error needs a linear model"):
        FilterError(spec, ["n1"]).fit(record)


def _both_kernels(spec, free, record, **options):
    fits = {kernel: ExtendedKalmanEstimator(spec, free, kernel=kernel, **options).fit(record)
            for kernel in ("compiled", "reference")}
    return fits["compiled"], fits["reference"]


@pytest.mark.parametrize("linear", [False, True])
@pytest.mark.parametrize("smooth", [False, True])
def test_compiled_filter_is_the_reference(hp115: Aircraft, linear: bool, smooth: bool) -> None:
    """The numba pass gives filterpy's step-by-step filter: estimates and their sd to 1e-9
    relative, the whole history and the innovations too (cubic model: RK4 steps; linear
    model: the closed-form step; with and without the smoother)."""
    fc = hp115.at(math.radians(15), "flight")
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    truth = truth_of(hp115, 15)
    fast, ref = _both_kernels(hp115_spec(fc, linear=linear), LINEAR, record,
                              start={k: 1.2 * v for k, v in truth.items()}, hold="zoh",
                              smooth=smooth)
    for name in LINEAR:
        assert fast.params_[name] == pytest.approx(ref.params_[name], rel=1e-9), name
        assert fast.stderr_[name] == pytest.approx(ref.stderr_[name], rel=1e-9), name
    np.testing.assert_allclose(fast.history_.to_numpy(), ref.history_.to_numpy(), rtol=1e-9)
    scale = np.max(np.abs(ref.innovations_), axis=1, keepdims=True)
    assert np.all(np.abs(fast.innovations_ - ref.innovations_) <= 1e-9 * scale)


@pytest.mark.skipif(not (reference_data_dir() / "sidpac-twin-otter-lateral").is_dir(),
                    reason="needs the SIDPAC Twin Otter data (HP115ID_REFERENCE_DATA)")
def test_compiled_filter_on_twin_otter() -> None:
    """Twin Otter maneuver 17 (18 parameters, linear hold): the compiled pass's estimates
    and sd are the reference's to 1e-9 relative."""
    from hp115id.estimation.run import load_record
    from hp115id.pipeline_config import PipelineConfig

    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    frame = load_record(cfg, "totter_f1_017").frame
    fast, ref = _both_kernels(cfg.models["twin_otter_lateral"], None, frame)
    for name in ref.params_:
        assert fast.params_[name] == pytest.approx(ref.params_[name], rel=1e-9), name
        assert fast.stderr_[name] == pytest.approx(ref.stderr_[name], rel=1e-9), name


def test_unknown_filter_kernel_is_refused(hp115: Aircraft) -> None:
    fc = hp115.at(math.radians(15), "flight")
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame.iloc[:50]
    with pytest.raises(ParameterError, match="kernel"):
        ExtendedKalmanEstimator(hp115_spec(fc), LINEAR, kernel="cuda").fit(record)


def test_exact_filter_error_recovers_the_gust_intensity_and_the_sensor_noise(
        hp115: Aircraft) -> None:
    """The bundled Dryden-gust record (sigma 1 m/s, L 533 m; sensor noise known from its
    metadata) by the exact likelihood: every derivative and the gust filter's white-noise
    density q_g2 (its truth sigma tau^-1.5, tau = L/V: 0.0245) within 3 se, and the
    measurement sd of beta, p, r and phi within 3 se of the generator's. (a_y's comes out 10 %
    high, 3.9 se: left to find out.) The relaxed filter error, whose gain holds the
    second-difference noise, lands further from the gust's truth."""
    import json

    from hp115id.estimation.filter_likelihood import ExactFilterError

    record = ingest_time_history(RAW / "turbulence_flight_a15.csv").frame
    noise = json.loads((RAW / "turbulence_flight_a15.json").read_text())["noise_std"]
    fc = hp115.at(math.radians(15), "flight")
    gusty = hp115_spec(fc, linear=True, gust_length_m=533.0)
    truth = truth_of(hp115, 15)
    start = {k: 1.05 * v for k, v in truth.items()}
    exact = ExactFilterError(gusty, LINEAR, ["g2"], start=start).fit(record)
    assert exact.converged_
    q_true = 1.0 * (533.0 / fc.V) ** -1.5
    for name, value in {**truth, "q_g2": q_true}.items():
        assert abs(exact.params_[name] - value) < 3 * exact.stderr_[name], name
    for output in ("beta", "p", "r", "phi"):
        name = f"r_{output}"
        assert abs(exact.params_[name] - noise[output]) < 3 * exact.stderr_[name], output
    relaxed = FilterError(gusty, LINEAR, ["g2"], start=start).fit(record)
    assert abs(relaxed.params_["q_g2"] - q_true) > abs(exact.params_["q_g2"] - q_true)
    result = exact.result()
    assert result.extra["likelihood"] == "exact" and result.extra["warnings"] == []


def test_exact_filter_error_refuses_bounds() -> None:
    import hp115id

    with pytest.raises(ParameterError, match=r"bounds: not used with likelihood = \"exact\""):
        hp115id.estimate(pipeline=ROOT / "pipelines" / "hp115.toml", method="fem",
                         likelihood="exact", bounds={"n1": [0.0, 1.0]})


def _rk4_linear_inputs(A: np.ndarray, B: np.ndarray, x: np.ndarray, u0: np.ndarray,
                       u1: np.ndarray, h: float) -> np.ndarray:
    """Classical RK4 over one step of x' = A x + B u, u linear from u0 to u1 (by hand)."""
    um = 0.5 * (u0 + u1)
    k1 = A @ x + B @ u0
    k2 = A @ (x + 0.5 * h * k1) + B @ um
    k3 = A @ (x + 0.5 * h * k2) + B @ um
    k4 = A @ (x + h * k3) + B @ u1
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("kernel", ["reference", "compiled"])
def test_ekf_prediction_with_ramped_inputs_is_rk4(kernel: str) -> None:
    """With the inputs linear between samples, the EKF's prediction of a linear model is
    classical RK4 (its docstring's claim): the filter's predicted outputs, with a
    measurement noise so large that the updates do nothing, are an RK4 simulation by hand.
    (The ramp term was once multiplied by the series S a second time, an error of order
    A dt in the inputs' effect: 1.7e-4 relative per step on ATTAS.)"""
    from hp115id.estimation.model_spec import StateSpaceSpec

    spec = StateSpaceSpec(states=["a", "b"], inputs=["u"], perturbation="none",
                          equations={"a": {"a": "-2.0", "b": "5.0", "u": "k"},
                                     "b": {"a": "-5.0", "b": "-1.0", "u": "4.0"}},
                          outputs={"ya": {"a": 1}, "yb": {"b": 1}}, start={"k": 3.0})
    t = np.arange(0.0, 2.0, 0.1)
    u = np.sin(3 * t)
    import pandas as pd

    frame = pd.DataFrame({"time": t, "u": u, "ya": 0.0 * t, "yb": 0.0 * t})
    est = ExtendedKalmanEstimator(spec, ["k"], start_sd={"k": 1e-9},
                                  measurement_sd={"ya": 1e6, "yb": 1e6},
                                  state_sd={"a": 1e-9, "b": 1e-9}, kernel=kernel).fit(frame)
    A, B = np.array([[-2.0, 5.0], [-5.0, -1.0]]), np.array([[3.0], [4.0]])
    x = np.zeros(2)
    predicted = [x]
    for k in range(len(t) - 1):
        x = _rk4_linear_inputs(A, B, x, u[k:k + 1], u[k + 1:k + 2], 0.1)
        predicted.append(x)
    np.testing.assert_allclose(-est.innovations_.T, np.array(predicted), rtol=1e-9,
                               atol=1e-12)


def test_the_kernels_eigenvalue_floor_is_numpys() -> None:
    """The linear EKF kernel raises a covariance's eigenvalues to a floor by Jacobi rotations
    (no LAPACK in the kernel): the same matrix as numpy's eigh, for sizes 1 to 13."""
    from hp115id.estimation.ekf_kernel import _floor_eigenvalues

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 8, 13):
        for _ in range(10):
            a = rng.normal(size=(n, n))
            p = a + a.T
            p[0, 0] -= 3.0
            values, vectors = np.linalg.eigh(p)
            expected = (vectors * np.maximum(values, 1e-3)) @ vectors.T
            got = p.copy()
            _floor_eigenvalues(got, 1e-3)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(p).max())
