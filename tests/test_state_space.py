"""State-space models from pipeline files, and output error on them, against known truth."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.estimation.expressions import Expression, evaluate_constants
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.state_space import StateSpaceModel, StateSpaceSpec
from hp115id.records.ingest import ingest_time_history
from hp115id.simulate import simulate
from tests.conftest import ROOT

RAW = ROOT / "data" / "raw" / "hp115"

# A second-order system with a bias and an output gain: x1' = x2, x2' = -k x1 - c x2 + g u.
TOY = {
    "states": ["x1", "x2"], "inputs": ["u"], "constants": {"two": 2.0},
    "terms": {"F": {"x1": "-k", "x2": "-c", "u": "g", "1": "b"}},
    "equations": {"x1": {"x2": 1}, "x2": {"F": 1}},
    "outputs": {"y1": {"x1": 1}, "y2": {"x2": 1}, "acc": {"F": "two/2", "1": "bias_acc"}},
    "start": {"k": 4.0, "c": 0.4, "g": 1.5, "b": 0.0, "bias_acc": 0.0},
    "perturbation": "none",
}
TRUTH = {"k": 4.0, "c": 0.4, "g": 1.5, "b": 0.05, "bias_acc": -0.02}
NOISE = {"y1": 0.01, "y2": 0.02, "acc": 0.05}


def toy_record(seed: int, n: int = 600, dt: float = 0.05, truth: dict[str, float] = TRUTH
               ) -> pd.DataFrame:
    """The toy model simulated exactly (matrix exponential) with a 3-2-1-1 input and noise."""
    model = StateSpaceModel.build(StateSpaceSpec(**TOY))
    t = np.arange(n) * dt
    u = np.where(t < 3, 1.0, np.where(t < 5, -1.0, np.where(t < 6, 1.0,
                                                             np.where(t < 7, -1.0, 0.0))))
    w = np.vstack([u, np.ones(n)])
    theta = np.array([[truth[p] for p in model.parameters]])
    y = model.simulate(theta, t, w, hold="zoh")[0]
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({"time": t, "u": u})
    for i, o in enumerate(model.outputs):
        frame[o] = y[i] + NOISE[o] * rng.standard_normal(n)
    return frame


# ------------------------------------------------------------------ expressions and specs
def test_expressions_are_safe_and_say_what_is_wrong() -> None:
    assert Expression.parse("qbar*S/(m*V) - cos(a)", "x").names == {"qbar", "S", "m", "V", "a"}
    assert Expression.parse(2.5, "x").evaluate({}) == 2.5
    with pytest.raises(ParameterError, match=r"model\.terms\.CY\.beta: \"'\" is not allowed at "
                       r"column 12"):
        Expression.parse("__import__('os').system('true')", "model.terms.CY.beta")
    with pytest.raises(ParameterError, match="unknown function '__import__' at column 1"):
        Expression.parse("__import__(os)", "model.terms.CY.beta")
    with pytest.raises(ParameterError, match=r"model.x: expected a number, a name or '\(', "
                       r"found the end at column 4 of 'a \+'"):
        Expression.parse("a +", "model.x")
    with pytest.raises(ParameterError, match=r"constants.D: 'Izz' is not a constant defined "
                       r"above it at column 5 of 'Ixx\*Izz'"):
        evaluate_constants({"Ixx": 1.0, "D": "Ixx*Izz"}, None, "constants")
    consts = evaluate_constants({"V": "mean(V)", "V0": "first(V)"}, {"V": np.array([2.0, 4.0])},
                                "c")
    assert consts["V"] == 3.0 and consts["V0"] == 2.0


def test_spec_errors_name_the_place() -> None:
    bad = dict(TOY, terms={"F": {"x1": "k*c"}})
    with pytest.raises(ParameterError, match=r"equations: the coefficient of 'x1'.*not affine"):
        StateSpaceModel.build(StateSpaceSpec(**bad))
    with pytest.raises(ParameterError, match="refers to itself"):
        StateSpaceModel.build(StateSpaceSpec(**dict(TOY, terms={"F": {"F": 1}})))
    with pytest.raises(ParameterError, match="missing \\['x2'\\]"):
        StateSpaceModel.build(StateSpaceSpec(**dict(TOY, equations={"x1": {"x2": 1}})))
    with pytest.raises(ParameterError, match="'zz' is neither a state"):
        StateSpaceModel.build(StateSpaceSpec(**dict(TOY, outputs={"y1": {"zz": 1}})))
    model = StateSpaceModel.build(StateSpaceSpec(**TOY))
    with pytest.raises(ParameterError, match=r"record: lacks channel\(s\) \['acc'\]"):
        model.data(toy_record(0).drop(columns=["acc"]))


def test_hp115_spec_reproduces_the_equations_of_motion(hp115: Aircraft) -> None:
    """The paper's model written as a spec and simulated by the state-space code equals the
    dynamics module's own simulator (independent code) on a nonlinear record."""
    fc = hp115.at(math.radians(21), "flight")
    frame = simulate(hp115, math.radians(21), "flight", 60.0, 0.05,
                     x0=(math.radians(8), 0, 0, 0, 0)).truth
    model = StateSpaceModel.build(hp115_spec(fc), frame)
    t, w, _ = model.data(frame)
    theta = np.array([[model.start.get(p, 0.0) for p in model.parameters]])
    y = model.simulate(theta, t, w, frame[["beta", "p", "r", "phi", "psi"]].to_numpy()[:1],
                       hold="zoh")[0]
    for i, name in enumerate(("beta", "p", "r", "phi")):
        scale = np.max(np.abs(frame[name]))
        assert np.max(np.abs(y[i] - frame[name])) < 1e-5 * scale, name


def _rk4_outputs(model: StateSpaceModel, theta: np.ndarray, t: np.ndarray, w: np.ndarray,
                 x0: np.ndarray, max_step: float) -> np.ndarray:
    Ceq, Cout = model.matrices(theta)
    states = model._rk4(Ceq, t, w, x0, "zoh", max_step)
    return np.asarray(np.einsum("os,ks->ok", Cout[0], model.signal_values(states[0], w.T)))


def test_integrators_agree(hp115: Aircraft) -> None:
    """Exact discretisation (linear), integrating-factor RK4 and plain RK4.

    The integrating factor makes the linear part exact; its error is the nonlinear terms'.
    On the HP 115 model (a fast roll mode, a weak cubic) one step per 0.1-s sample beats
    plain RK4 at 0.025-s steps by orders of magnitude; with a strong cubic (30 % of the
    restoring force) it needs shorter steps (``max_step_s``) and converges with them."""
    fc = hp115.at(math.radians(21), "flight")
    frame = ingest_time_history(RAW / "growth_flight_a21.csv").frame.iloc[:1500]
    hp = StateSpaceModel.build(hp115_spec(fc), frame)
    t, w, _ = hp.data(frame)
    theta = np.array([[hp.start.get(p, 0.0) for p in hp.parameters]])
    x0 = np.array([[0.02, 0, 0, 0, 0]])
    fine = _rk4_outputs(hp, theta, t, w, x0, 0.0025)
    scale = np.max(np.abs(fine), axis=1, keepdims=True)
    lawson_error = np.max(np.abs(hp.simulate(theta, t, w, x0, hold="zoh") - fine) / scale)
    rk4_error = np.max(np.abs(_rk4_outputs(hp, theta, t, w, x0, 0.025) - fine) / scale)
    assert lawson_error < 0.01 * rk4_error, (lawson_error, rk4_error)

    spec = StateSpaceSpec(**dict(TOY, terms={"F": {"x1": "-k", "x2": "-c", "u": "g",
                                                   "x1^3": "-k3", "1": "b"}}))
    model = StateSpaceModel.build(spec)
    t = np.arange(400) * 0.1
    w = np.vstack([np.sin(0.7 * t) > 0, np.ones_like(t)]).astype(float)
    x0 = np.array([[0.5, 0.0]])
    theta = np.array([[{"k3": 4.8}.get(p, TRUTH.get(p, 0.0)) for p in model.parameters]])
    fine = _rk4_outputs(model, theta, t, w, x0, 0.001)
    errors = [np.max(np.abs(model.simulate(theta, t, w, x0, hold="zoh", max_step_s=step)
                            - fine)) / np.max(np.abs(fine)) for step in (0.025, 0.025 / 4)]
    assert errors[1] < errors[0] / 50 and errors[1] < 1e-6, errors
    linear = StateSpaceModel.build(StateSpaceSpec(**TOY))
    t = np.arange(400) * 0.1
    th = np.array([[TRUTH[p] for p in linear.parameters]])
    exact = linear.simulate(th, t, w, x0, hold="linear")[0]
    rk = linear._rk4(linear.matrices(th)[0], t, w, x0, "linear", 0.002)
    rk_y = np.einsum("os,ks->ok", linear.matrices(th)[1][0], linear.signal_values(rk[0], w.T))
    assert np.max(np.abs(exact - rk_y)) < 1e-8 * np.max(np.abs(rk_y))


# ------------------------------------------------------------------ output error
def test_output_error_recovers_the_toy_truth() -> None:
    start = {k: 0.8 * v for k, v in TRUTH.items()}
    oe = StateSpaceOutputError(StateSpaceSpec(**TOY), start=start, hold="zoh").fit(toy_record(1))
    assert oe.fit_ is not None and oe.fit_.converged
    for name, value in TRUTH.items():
        assert abs(oe.params_[name] - value) < 3 * oe.stderr_[name], name
    sd = np.sqrt(oe.fit_.noise_cov)
    assert sd == pytest.approx([NOISE[o] for o in ("y1", "y2", "acc")], rel=0.1)


def test_several_records_with_their_own_biases_and_a_prediction() -> None:
    """Two records with different biases fitted at once; a third predicted with only its
    bias re-estimated: the prediction residual is the noise."""
    a = toy_record(2)
    b = toy_record(3, truth=dict(TRUTH, b=-0.04))
    c = toy_record(4, truth=dict(TRUTH, b=0.02))
    oe = StateSpaceOutputError(StateSpaceSpec(**TOY), per_record=["b"], hold="zoh").fit(
        {"a": a, "b": b})
    assert abs(oe.params_["b@a"] - 0.05) < 3 * oe.stderr_["b@a"]
    assert abs(oe.params_["b@b"] + 0.04) < 3 * oe.stderr_["b@b"]
    assert abs(oe.params_["k"] - 4.0) < 3 * oe.stderr_["k"]
    pred = oe.predict(c, "c")
    assert pred.method == "oe-prediction" and set(pred.estimates) == {"b"}
    assert pred.estimates["b"]["value"] == pytest.approx(0.02, abs=3 * pred.estimates["b"]["se"])
    assert pred.fit["acc"]["rms"] == pytest.approx(NOISE["acc"], rel=0.15)


def test_sidpac_rule_and_full_convergence_are_both_offered() -> None:
    record = toy_record(5)
    full = StateSpaceOutputError(StateSpaceSpec(**TOY), hold="zoh").fit(record)
    sidpac = StateSpaceOutputError(StateSpaceSpec(**TOY), hold="zoh",
                                   noise_rule="sidpac").fit(record)
    assert sidpac.fit_ is not None and sidpac.fit_.noise_updates >= 1
    for name in TRUTH:  # on a well-posed problem both rules find the same optimum
        assert abs(sidpac.params_[name] - full.params_[name]) < 0.5 * full.stderr_[name]


def test_unidentifiable_parameters_and_no_excitation_are_named() -> None:
    twin = dict(TOY, terms={"F": {"x1": "-k", "x2": "-c", "u": "g + g2", "1": "b"}})
    with pytest.raises(ParameterError, match=r"not identifiable.*(g, g2|g2, g)"):
        StateSpaceOutputError(StateSpaceSpec(**twin), hold="zoh").fit(toy_record(6))
    quiet = toy_record(7).assign(u=0.0)
    with pytest.raises(ParameterError, match=r"not identifiable.*g"):
        StateSpaceOutputError(StateSpaceSpec(**TOY), free=["g", "k"], hold="zoh").fit(quiet)
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['q'\]"):
        StateSpaceOutputError(StateSpaceSpec(**TOY), free=["q"]).fit(toy_record(0))


@pytest.mark.slow
def test_monte_carlo_scatter_matches_the_cramer_rao_bounds(hp115: Aircraft) -> None:
    """50 noise seeds on the bundled 15-deg doublet record's inputs, the paper's linear
    model: the scatter of output-error estimates matches the mean Cramer-Rao bound within a
    factor of 1.5 for each of the seven derivatives (white noise: conventional bounds)."""
    fc = hp115.at(math.radians(15), "flight")
    spec = hp115_spec(fc, linear=True)
    base = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    model = StateSpaceModel.build(spec, base)
    t, w, _ = model.data(base)
    theta = np.array([[model.start.get(p, 0.0) for p in model.parameters]])
    clean = model.simulate(theta, t, w, hold="zoh")[0]
    noise = {"beta": 0.1, "p": 0.2, "r": 0.2, "phi": 0.2}  # deg, deg/s
    names = ["y1", "l1", "n1", "lp", "lr", "np", "nr"]
    estimates, bounds = [], []
    for seed in range(50):
        rng = np.random.default_rng(1000 + seed)
        frame = base[["time", "da", "dr"]].copy()
        for i, o in enumerate(model.outputs):
            sd = math.radians(noise[o]) if o in noise else 0.05
            frame[o] = clean[i] + sd * rng.standard_normal(len(t))
        oe = StateSpaceOutputError(spec, names, hold="zoh").fit(frame)
        estimates.append([oe.params_[n] for n in names])
        bounds.append([oe.stderr_[n] for n in names])
    scatter = np.std(estimates, axis=0, ddof=1)
    crb = np.mean(bounds, axis=0)
    ratio = scatter / crb
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), dict(zip(names, ratio.round(2),
                                                              strict=True))
    bias = (np.mean(estimates, axis=0) - theta[0][[model.parameters.index(n)
                                                   for n in names]]) / (crb / math.sqrt(50))
    assert np.all(np.abs(bias) < 4), dict(zip(names, bias.round(1), strict=True))


def test_non_convergence_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two Gauss-Newton steps from far away: the CLI writes the result marked unconverged and
    says so on stderr."""
    from tests.test_cli import run

    toy_record(8).to_csv(tmp_path / "rec.csv", index=False,
                         header=["time[s]", "u[rad]", "y1[rad]", "y2[rad/s]", "acc[m/s2]"])
    spec = "\n".join([
        'name = "toy"', "[records.r]", f'src = "{tmp_path / "rec.csv"}"',
        "[estimate.oe]", 'record = "r"', 'model = "toy"', "max_iter = 2",
        'hold = "zoh"', "[models.toy]", 'states = ["x1", "x2"]', 'inputs = ["u"]',
        'perturbation = "none"', "[models.toy.terms]",
        'F = { x1 = "-k", x2 = "-c", u = "g", 1 = "b" }', "[models.toy.equations]",
        "x1 = { x2 = 1 }", "x2 = { F = 1 }", "[models.toy.outputs]", "y1 = { x1 = 1 }",
        "y2 = { x2 = 1 }", 'acc = { F = 1, 1 = "bias_acc" }', "[models.toy.start]",
        "k = 1.0", "c = 1.5", "g = 0.5", "b = 0.0", "bias_acc = 0.0"])
    (tmp_path / "p.toml").write_text(spec)
    out = tmp_path / "oe.json"
    code, _, err = run(["estimate", str(tmp_path / "p.toml"), "--method", "oe", "--out",
                        str(out), "--quiet"], capsys)
    # a computation that failed: exit code 1 (the library issue's convention), result kept
    assert code == 1 and "did not converge in 2 iterations" in err
    assert json.loads(out.read_text())["converged"] is False


def test_compiled_lawson_steps_are_the_reference(hp115: Aircraft) -> None:
    """The numba integrating-factor RK4 gives numpy's outputs to 1e-12 of each channel's size
    for a batch of parameter sets (the output-error sensitivities' case)."""
    fc = hp115.at(math.radians(21), "flight")
    frame = ingest_time_history(RAW / "growth_flight_a21.csv").frame.iloc[:1500]
    hp = StateSpaceModel.build(hp115_spec(fc), frame)
    t, w, _ = hp.data(frame)
    base = np.array([hp.start.get(p, 0.0) for p in hp.parameters])
    theta = base * (1 + 0.05 * np.random.default_rng(4).standard_normal((6, len(base))))
    x0 = np.tile([0.02, 0, 0, 0, 0], (6, 1))
    fast = hp.simulate(theta, t, w, x0, hold="zoh", kernel="compiled")
    ref = hp.simulate(theta, t, w, x0, hold="zoh", kernel="reference")
    scale = np.max(np.abs(ref), axis=2, keepdims=True)
    assert np.all(np.abs(fast - ref) <= 1e-12 * scale)
    with pytest.raises(ParameterError, match="kernel"):
        hp.simulate(theta, t, w, x0, hold="zoh", kernel="opencl")


@pytest.mark.parametrize("hold", ["linear", "zoh"])
def test_compiled_discrete_recursion_is_the_reference(hp115: Aircraft, hold: str) -> None:
    """The exact discretisation's recursion in numba gives numpy's outputs to 1e-12 (the
    linear HP 115 model, a batch of parameter sets, both input holds)."""
    fc = hp115.at(math.radians(15), "flight")
    frame = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    model = StateSpaceModel.build(hp115_spec(fc, linear=True), frame)
    assert model.is_linear
    t, w, _ = model.data(frame)
    base = np.array([model.start.get(p, 0.0) for p in model.parameters])
    theta = base * (1 + 0.05 * np.random.default_rng(5).standard_normal((4, len(base))))
    x0 = np.tile([0.01, 0.0, 0.0, 0.0, 0.0], (4, 1))
    fast = model.simulate(theta, t, w, x0, hold=hold, kernel="compiled")
    ref = model.simulate(theta, t, w, x0, hold=hold, kernel="reference")
    scale = np.max(np.abs(ref), axis=2, keepdims=True)
    assert np.all(np.abs(fast - ref) <= 1e-12 * scale)
