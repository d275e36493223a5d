"""Nonlinear models through the front doors: hp115id.estimate, pipeline files and the command
line; trial points where an expression is not finite; a model that outputs only; the
methods that take linear models only."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hp115id
from hp115id.cli import main
from hp115id.errors import ParameterError
from hp115id.estimation.ml import Problem, maximum_likelihood
from hp115id.model import Model
from hp115id.model import examples as ex


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(args)
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def test_model_is_public() -> None:
    assert "Model" in hp115id.__all__ and hp115id.Model is Model


def test_estimate_takes_a_model_and_its_section(tmp_path: Path) -> None:
    """The same fit from an hp115id.Model and from the dict of its section."""
    example = ex.stall()
    record = ex.stall_record(example, seed=5)
    assert example.model.spec is not None
    section = example.model.spec.model_dump()
    a = hp115id.estimate(example.model, record, method="oe", free=list(example.free))
    b = hp115id.estimate(section, record, method="oe", free=list(example.free))
    assert a.converged and b.converged
    pd.testing.assert_frame_equal(a.parameters, b.parameters, rtol=1e-10)
    assert abs(a.parameters.loc["tau2", "value"] - example.truth["tau2"]) < \
        3 * a.parameters.loc["tau2", "se"]


def test_estimate_says_which_records_it_takes() -> None:
    example = ex.stall()
    record = ex.stall_record(example, seed=5)
    with pytest.raises(ParameterError, match=r"records\[1\]: a TimeHistory or a path, not int"):
        hp115id.estimate(example.model, [record, 3], method="oe")
    with pytest.raises(ParameterError, match="records: a TimeHistory, a DataFrame, a path, a "
                       "list or tuple of them, or a dict naming them, not int"):
        hp115id.estimate(example.model, 3, method="oe")
    with pytest.raises(ParameterError, match="ekf fits one record at a time, got 2"):
        hp115id.estimate(example.model, [record, record], method="ekf")
    with pytest.raises(ParameterError, match="model must be a model section"):
        hp115id.estimate(42, record, method="oe")


@pytest.mark.parametrize("method", ["ftr", "fdoe"])
def test_linear_only_methods_refuse_a_nonlinear_model(method: str) -> None:
    example = ex.wing_rock()
    title = "Fourier" if method == "ftr" else "frequency"
    with pytest.raises(ParameterError, match=f"is a nonlinear model .* {title}.* takes linear "
                       "models .* Output error \\(oe\\), filter error \\(fem\\), the EKF and "
                       "the UKF take nonlinear models"):
        hp115id.estimate(example.model, ex.wing_rock_record(example), method=method)


def test_a_trial_step_that_is_not_finite_is_shortened() -> None:
    """A predictor that fails (as a model whose expression divides by zero does) beyond a
    wall: Levenberg-Marquardt shortens the step instead of stopping."""
    t = np.linspace(0, 1, 50)
    z = np.sin(3 * t)[None] * 2.0

    def predict(thetas: np.ndarray) -> np.ndarray:
        if np.any(thetas[:, 0] > 2.5):
            raise ParameterError("model m: equations.x ('1/(3 - k)') is not finite")
        return (thetas[:, :1] * np.sin(3 * t))[:, None, :]

    fit = maximum_likelihood([Problem("r", z + 1e-3 * np.cos(40 * t), predict)], ["k"],
                             np.array([0.1]), np.array([-np.inf]), np.array([np.inf]))
    assert fit.converged and fit.theta[0] == pytest.approx(2.0, rel=1e-3)


def test_a_start_that_is_not_finite_names_the_equation() -> None:
    model = Model(states=["x"], equations={"x": "-x/k"}, outputs={"x": "x"},
                  initial={"x": 1.0}, start={"k": 0.0}, name="decay")
    t = np.linspace(0, 2, 40)
    record = pd.DataFrame({"time": t, "x": np.exp(-t / 0.5)})
    with pytest.raises(ParameterError, match=r"model decay: equations.x \('-x/k'\) is not "
                       r"finite at t = 0 s"):
        hp115id.estimate(model, record, method="oe", free=["k"])
    fitted = hp115id.estimate(model, record, method="oe", free=["k"], start={"k": 1.0})
    assert fitted.parameters.loc["k", "value"] == pytest.approx(0.5, rel=1e-4)


PIPELINE = """
name = "toy"
[records.stall]
src = "{src}"

[models.stall]
inputs = ["alpha", "alpha_dot"]
define = {{ X = "0.5*(1 - tanh(a1*(alpha - tau2*alpha_dot - astar)))" }}
outputs = {{ CL = "CLa*((1 + sqrt(max(X, 0)))/2)**2*alpha + CL0" }}
start = {{ CLa = 4.0, a1 = 20.0, astar = 0.3, tau2 = 0.0, CL0 = 0.0 }}

[estimate.oe]
record = "stall"
model = "stall"
"""


def _pipeline(tmp_path: Path, text: str = PIPELINE) -> Path:
    example = ex.stall()
    record = ex.stall_record(example, seed=6)
    src = tmp_path / "stall.csv"
    record.rename(columns={"time": "time[s]", "alpha": "alpha[rad]",
                           "alpha_dot": "alpha_dot[rad/s]", "CL": "CL[1]"}).to_csv(src, index=False)
    path = tmp_path / "toy.toml"
    path.write_text(text.format(src=src.as_posix()))
    return path


def test_a_pipeline_file_with_a_nonlinear_model(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = _pipeline(tmp_path)
    code, _, err = run(["estimate", str(path), "--method", "oe", "--quiet", "--out",
                        str(tmp_path / "oe.json")], capsys)
    assert code == 0, err
    result = hp115id.EstimationResult.read(tmp_path / "oe.json")
    assert result.estimates["a1"]["value"] == pytest.approx(28.0, rel=0.02)


@pytest.mark.parametrize(("change", "message"), [
    (('"CLa*((1', '"CLx*((1'), r"model stall: start.CLa: 'CLa' is not a parameter of the "
                                r"model \(did you mean 'CLx'\?\)"),
    (('tanh(a1', 'tanh(a1 +'), r"model stall, define.X: expected a number, a name or '\(', "
                                r"found '\*' at column 19"),
    (('outputs = {{ CL', 'outputs = {{ CLift'), r"output 'CLift' is not a channel of record"),
    (('CL0 = 0.0 }}', 'CL0 = true }}'), r"models.stall.start: .*a boolean"),
    (('inputs = ["alpha", "alpha_dot"]', 'inputs = ["alpha", "alpha_dot"]\nsubsteps = "2"'),
     r"substeps: Input should be a valid integer"),
])
def test_bad_nonlinear_models_in_a_file_give_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], change: tuple[str, str],
        message: str) -> None:
    path = _pipeline(tmp_path, PIPELINE.replace(*change))
    code, _, err = run(["estimate", str(path), "--method", "oe", "--quiet", "--out",
                        str(tmp_path / "oe.json")], capsys)
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert __import__("re").search(message, err), err


def test_the_ekf_and_filter_error_through_the_api() -> None:
    example = ex.wing_rock()
    record = ex.wing_rock_record(example, seed=7)
    names = ["a1", "a2", "a3", "a4", "b"]
    start = {**example.truth, **{n: 1.05 * example.truth[n] for n in names}}
    ekf = hp115id.estimate(example.model, record, method="ekf", free=names, start=start,
                           measurement_sd=example.noise_sd)
    fem = hp115id.estimate(example.model, record, method="fem", free=names, start=start,
                           process_noise=["p"], measurement_sd=example.noise_sd)
    for result in (ekf, fem):
        z = (result.parameters.loc[names, "value"] - pd.Series(example.truth)[names]) \
            / result.parameters.loc[names, "se"]
        assert z.abs().max() < 3.5, (result.method, z.to_dict())
    assert "q_p" in fem.estimates


def test_the_section_hold_overrides_the_models() -> None:
    """An [estimate.oe] hold given explicitly integrates the nonlinear model so; otherwise
    the model's own hold."""
    from hp115id.estimation.methods import OutputErrorConfig
    from hp115id.estimation.run import integration_of

    model = ex.wing_rock().model
    assert integration_of(OutputErrorConfig(record="r"), model).hold == "linear"
    assert integration_of(OutputErrorConfig(record="r", hold="zoh"), model).hold == "zoh"


def test_artificial_stabilization_on_an_unstable_nonlinear_model() -> None:
    """Wing rock is unstable about wings level: output error with the state pulled towards
    the measured bank and rate after every sample fits it from starts where plain output
    error on the 20-s record needs a close frequency; the estimates within 4 se (the gain
    trades some efficiency for the basin)."""
    example = ex.wing_rock()
    record = ex.wing_rock_record(example, seed=8)
    names = ["a1", "a2", "a3", "a4", "a5", "b"]
    start = dict(example.truth, a1=-24.0, a2=0.6, a3=-2.4, a4=-0.3, a5=7.0, b=9.0)
    fit = hp115id.estimate(example.model, record, method="oe", free=[*names, "phi0", "p0"],
                           start=start, stabilization="artificial", stabilization_value=2.0)
    assert fit.extra["stabilization"]["method"] == "artificial"
    z = (fit.parameters.loc[names, "value"] - pd.Series(example.truth)[names]) \
        / fit.parameters.loc[names, "se"]
    print(textwrap.shorten(str(z.round(2).to_dict()), 200))
    assert z.abs().max() < 4.0


def test_colored_information_is_the_dense_toeplitz_sandwich() -> None:
    """The batched FFT of the Morelli-Klein middle factor against the dense Toeplitz matrix
    of each output's residual autocorrelation."""
    from scipy.linalg import toeplitz

    from hp115id.estimation.colored import residual_autocorrelation
    from hp115id.estimation.ml import colored_information

    rng = np.random.default_rng(0)
    S = rng.standard_normal((3, 2, 57))
    v = np.cumsum(rng.standard_normal((2, 57)), axis=1)  # coloured
    Rinv = np.array([2.0, 0.5])
    dense = sum(Rinv[o] ** 2 * S[:, o, :] @ toeplitz(residual_autocorrelation(v[o]))
                @ S[:, o, :].T for o in range(2))
    np.testing.assert_allclose(colored_information([S], [v], Rinv), dense, rtol=1e-10)
