"""Equation error against simulated truth and SIDPAC's published Twin Otter estimates."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hp115id.errors import InputFileError, ParameterError
from hp115id.estimation.colored import residual_autocorrelation
from hp115id.estimation.equation_error import EquationError
from hp115id.estimation.run import run_estimate
from hp115id.pipeline_config import PipelineConfig
from tests.conftest import ROOT, reference_data_dir

MODEL = {"y": {"a": "x1", "b": "x2", "c": "1"}}
TRUE = {"a": 0.8, "b": -0.3, "c": 0.05}


def record(noise: np.ndarray, rng: np.random.Generator) -> pd.DataFrame:
    n = len(noise)
    t = np.arange(n) * 0.02
    x1 = np.sin(0.7 * t) + 0.3 * rng.standard_normal(n)
    x2 = np.cos(1.9 * t) + 0.3 * rng.standard_normal(n)
    y = TRUE["a"] * x1 + TRUE["b"] * x2 + TRUE["c"] + noise
    return pd.DataFrame({"x1": x1, "x2": x2, "y": y})


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    e = rng.standard_normal(n) * sigma
    out = np.empty(n)
    out[0] = e[0] / np.sqrt(1 - phi**2)
    for i in range(1, n):
        out[i] = phi * out[i - 1] + e[i]
    return out


def test_autocorrelation_matches_direct_sum() -> None:
    v = np.random.default_rng(0).standard_normal(50)
    R = residual_autocorrelation(v)
    for k in (0, 1, 7, 49):
        assert R[k] == pytest.approx(np.sum(v[: 50 - k] * v[k:]) / 50)


def test_white_noise_recovers_truth_and_se_is_right() -> None:
    """White residuals: estimates within 4.5 se of the truth and the conventional se equal to
    the Monte Carlo scatter (within 20 %).

    The corrected se comes out *smaller* here (about 0.82 of the scatter for the slopes, 0.5
    for the bias): summing the biased residual autocorrelation over every lag, as Morelli's
    sandwich and SIDPAC do, is pulled down when residuals are orthogonal to slowly varying
    regressors (for the bias the lag sums cancel exactly). We reproduce SIDPAC's numbers;
    this records where they are optimistic."""
    rng = np.random.default_rng(1)
    fits = [EquationError(MODEL).fit(record(0.05 * rng.standard_normal(800), rng))
            for _ in range(100)]
    for name, value in TRUE.items():
        est = np.array([f.params_[name] for f in fits])
        se = np.mean([f.stderr_[name] for f in fits])
        corrected = np.mean([f.stderr_corrected_[name] for f in fits])
        assert np.all(np.abs(est - value) < 4.5 * se)
        assert np.std(est, ddof=1) / se == pytest.approx(1.0, abs=0.2)
        assert corrected < se


def test_coloured_noise_corrected_se_matches_monte_carlo_scatter() -> None:
    """AR(1) residuals (phi = 0.95): the conventional se is optimistic, the corrected one
    matches the scatter of the estimates over 150 realisations within 30 %."""
    rng = np.random.default_rng(2)
    fits = [EquationError(MODEL).fit(record(ar1(1000, 0.95, 0.02, rng), rng))
            for _ in range(150)]
    for name in ("a", "b"):
        scatter = np.std([f.params_[name] for f in fits], ddof=1)
        conventional = np.mean([f.stderr_[name] for f in fits])
        corrected = np.mean([f.stderr_corrected_[name] for f in fits])
        assert scatter / conventional > 1.5
        assert corrected / scatter == pytest.approx(1.0, abs=0.3)


def test_unidentifiable_regressors_are_named() -> None:
    frame = pd.DataFrame({"x1": np.arange(10.0), "x2": 2 * np.arange(10.0), "y": np.ones(10)})
    with pytest.raises(ParameterError, match="linearly dependent"):
        EquationError({"y": {"a": "x1", "b": "x2"}}).fit(frame)
    with pytest.raises(ParameterError, match="regressor 'q' of a is not in the record"):
        EquationError({"y": {"a": "q"}}).fit(frame)


def test_config_errors_name_the_key(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text('name = "x"\n[estimate.ee]\nrecord = "r"\nmodels = 3\n')
    with pytest.raises(InputFileError, match=r"estimate\.ee\.models"):
        PipelineConfig.from_toml(path)


REF = reference_data_dir()


@pytest.mark.skipif(not (REF / "sidpac-twin-otter-lateral").is_dir(),
                    reason=f"Twin Otter reference data not found under {REF} "
                    "(set HP115ID_REFERENCE_DATA)")
def test_twin_otter_reproduces_sidpac_example_5_1(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HP115ID_REFERENCE_DATA", str(REF))
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    result = run_estimate(cfg, "ee")
    reference = pd.read_csv(REF / "sidpac-twin-otter-lateral" / "reference_estimates_ee.csv")
    for row in reference.itertuples(index=False):
        mine = result.parameters[row.parameter]
        assert round(mine["value"], 5) == pytest.approx(row.ee_time, abs=1e-12), row.parameter
        assert round(mine["se"], 5) == pytest.approx(row.ee_time_se_conventional, abs=1e-12)
        if row.ee_time_se_colored_corrected >= 1e-4:  # printed with at least 2 digits
            assert mine["se_corrected"] == pytest.approx(row.ee_time_se_colored_corrected,
                                                         rel=0.10)
    assert result.fit["Cn"]["r2"] > 0.9


@pytest.mark.skipif(not (REF / "sidpac-twin-otter-lateral").is_dir(),
                    reason=f"Twin Otter reference data not found under {REF}")
def test_estimate_cli_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    from tests.test_cli import run

    monkeypatch.setenv("HP115ID_REFERENCE_DATA", str(REF))
    out = tmp_path / "ee.json"
    code, stdout, _ = run(["estimate", str(ROOT / "pipelines" / "twin_otter.toml"), "--method",
                           "ee", "--out", str(out), "--json"], capsys)
    assert code == 0
    data = json.loads(stdout)
    assert {"method", "converged", "iterations", "parameters", "fit"} <= set(data)
    assert set(data["parameters"]["Cn_beta"]) == {"value", "se", "se_corrected"}
    assert set(data["fit"]["Cl"]) == {"rms", "r2"}
    assert "covariance" in json.loads(out.read_text())
    code, _, err = run(["estimate", str(ROOT / "pipelines" / "twin_otter.toml"), "--method",
                        "fem"], capsys)
    assert code == 2 and "no [estimate.fem] section" in err
