"""Recursive estimation (recursive least squares, recursive Fourier-transform regression) and
the UKF: against batch estimates, truth and the EKF."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm

import hp115id
from hp115id.estimation.ekf import ExtendedKalmanEstimator
from hp115id.estimation.fourier_regression import FourierRegression
from hp115id.estimation.paper_equation_error import paper_equation_error
from hp115id.estimation.recursive import (
    RecursiveFourierRegression,
    recursive_paper_equation_error,
    rls,
)
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.run import run_estimate
from hp115id.estimation.ukf import UnscentedKalmanEstimator
from hp115id.pipeline_config import PipelineConfig
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT, needs_reference
from tests.test_cli import run
from tests.test_frequency_domain import clean_record, noisy


def test_rls_ends_at_the_batch_least_squares_and_forgetting_tracks_a_change() -> None:
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.standard_normal(800), np.sin(np.arange(800) / 9), np.ones(800)])
    y = X @ [1.5, -0.4, 0.2] + 0.1 * rng.standard_normal(800)
    theta, cov, _ = rls(X, y)
    batch = sm.OLS(y, X).fit()
    np.testing.assert_allclose(theta[-1], batch.params, rtol=1e-7)
    np.testing.assert_allclose(np.sqrt(np.diag(cov[-1])), batch.bse, rtol=1e-6)
    y2 = y.copy()
    y2[400:] += X[400:, 0] * 0.5  # the first parameter steps to 2.0 half way
    forgetting, _, _ = rls(X, y2, forgetting=0.98)
    plain, _, _ = rls(X, y2)
    assert abs(forgetting[-1, 0] - 2.0) < 0.05 < abs(plain[-1, 0] - 2.0)


def test_recursive_paper_equation_error_ends_at_the_batch_estimate() -> None:
    th = ingest_time_history(ROOT / "data/raw/hp115/dr_flight_a15.csv")
    fc = hp115id.load_aircraft().at(alpha_deg=15.0)
    batch = paper_equation_error(th.frame, fc)
    recursive = recursive_paper_equation_error(th.frame, fc)
    for name, p in batch.estimates.items():
        q = recursive.estimates[name]
        assert abs(q["value"] - p["value"]) < 1e-6 * p["se"], name
        assert q["se"] == pytest.approx(p["se"], rel=1e-6)
        assert q["se_corrected"] == pytest.approx(p["se_corrected"], rel=1e-6)
    history = pd.DataFrame(recursive.extra["history"])
    assert history["time"].iloc[-1] == pytest.approx(th.frame["time"].iloc[-1])
    after_doublet = history[history["time"] >= 4.5].iloc[0]  # the doublet ends at 3.4 s
    assert history["nr_sd"].iloc[-1] < 0.5 * after_doublet["nr_sd"]


def test_recursive_fourier_regression_converges_to_the_batch() -> None:
    spec, frame, _ = clean_record()
    record = noisy(frame, 7)
    batch = FourierRegression(spec).fit(record).result()
    recursive = RecursiveFourierRegression(FourierRegression(spec), update_s=0.5).fit(record)
    result = recursive.result()
    for name, p in batch.estimates.items():
        assert abs(result.estimates[name]["value"] - p["value"]) < p["se_corrected"], name
    history = recursive.history_
    assert history is not None and history.time_s[-1] == pytest.approx(30.0)
    assert history.to_frame().columns[0] == "time"
    sd = history.to_frame()["nr_sd"]
    assert sd.iloc[-1] < sd.iloc[2]


def test_ukf_recovers_the_truth_and_agrees_with_the_ekf() -> None:
    spec, frame, truth = clean_record()
    record = noisy(frame, 11)
    free = ["y1", "l1", "n1", "lp", "lr", "np", "nr"]
    start = {n: 1.3 * truth[n] for n in free}
    ukf = UnscentedKalmanEstimator(spec, free, start).fit(record)
    ekf = ExtendedKalmanEstimator(spec, free, start).fit(record).result()
    result = ukf.result()
    for name in free:
        u, e = result.estimates[name], ekf.estimates[name]
        assert abs(u["value"] - truth[name]) < 3 * u["se"], name
        assert abs(u["value"] - e["value"]) < 2 * np.hypot(u["se"], e["se"]), name
    assert list(ukf.history_.columns[:2]) == ["time", "y1"]


@needs_reference("sidpac-twin-otter-lateral")
def test_recursive_methods_on_twin_otter_converge_to_their_batch_counterparts() -> None:
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    ee = run_estimate(cfg, "ee")
    rls_result = run_estimate(cfg, "rls")
    for name, p in ee.estimates.items():
        assert abs(rls_result.estimates[name]["value"] - p["value"]) < 1e-6 * p["se"], name
    ftr, rftr = run_estimate(cfg, "ftr"), run_estimate(cfg, "rftr")
    for name, p in ftr.estimates.items():
        assert abs(rftr.estimates[name]["value"] - p["value"]) < p["se_corrected"], name


@pytest.mark.parametrize("pipeline", [
    pytest.param("twin_otter.toml", marks=needs_reference("sidpac-twin-otter-lateral")),
    pytest.param("attas.toml", marks=needs_reference("fvsysid-attas-lateral"))])
def test_ukf_agrees_with_the_ekf_on_flight_data(pipeline: str) -> None:
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / pipeline)
    earlier: dict[str, EstimationResult] = {}
    ekf = run_estimate(cfg, "ekf", earlier=earlier)
    ukf = run_estimate(cfg, "ukf", earlier=earlier)
    z = {n: (ukf.estimates[n]["value"] - p["value"]) / np.hypot(ukf.estimates[n]["se"], p["se"])
         for n, p in ekf.estimates.items()}
    # measured: largest |z| 0.39 (Twin Otter), 1.2 (ATTAS), since the EKF's transition is the
    # exact derivative of its RK4 step (before: 2.8 and 1.9, its input ramp counted twice)
    assert max(abs(v) for v in z.values()) < 1.5, z


@needs_reference("sidpac-twin-otter-lateral")
@pytest.mark.parametrize("method", ["rls", "rftr", "ukf"])
def test_cli_recursive_methods_write_their_histories(
        method: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"{method}.json"
    code, printed, err = run(["estimate", "pipelines/twin_otter.toml", "--method", method,
                              "--out", str(out), "--json", "--quiet"], capsys)
    assert code == 0, err
    assert set(json.loads(printed)) >= {"method", "converged", "iterations", "parameters",
                                        "fit"}
    history = pd.DataFrame(json.loads(out.read_text())["extra"]["history"])
    assert {"time", "Cl_p", "Cl_p_sd"} <= set(history.columns)
    assert np.all(np.isfinite(history["Cl_p"].iloc[-10:]))
