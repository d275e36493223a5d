"""The time-vector method and its describing-function use, on simulated HP 115 records."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.estimation.run import run_estimate
from hp115id.estimation.time_vector import describing_function_fit, fit_phasors, time_vector
from hp115id.lateral_modes import lateral_modes
from hp115id.pipeline_config import PipelineConfig
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT

RAW = ROOT / "data" / "raw" / "hp115"


def test_phasors_of_a_known_damped_sinusoid() -> None:
    t = np.arange(0, 40, 0.05)
    lam = complex(-0.03, 2.4)
    X = {"beta": 0.01 * np.exp(0.3j), "p": 0.05 * np.exp(2.0j), "r": 0.002 * np.exp(-2.5j)}
    frame = pd.DataFrame({"time": t, **{c: (x * np.exp(lam * t)).real + 0.002 * np.exp(-0.2 * t)
                                        for c, x in X.items()}})
    ph = fit_phasors(frame, ("beta", "p", "r"))
    assert ph.lam.real == pytest.approx(lam.real, abs=1e-6)
    assert ph.lam.imag == pytest.approx(lam.imag, rel=1e-7)
    for c, x in X.items():
        assert abs(ph.phasor[c] - x) < 1e-6 * abs(x) + 1e-9
    assert ph.spiral == pytest.approx(-0.2, rel=1e-4)


def test_lightly_damped_record_recovers_rolling_derivatives_within_5_percent(
        hp115: Aircraft) -> None:
    """dr_flight_a15 after the doublet. l_v and l_p within 5 %; the yaw pair n_v, n_r within
    3 of their (large) propagated standard errors: the HP 115's Dutch roll is almost pure
    rolling (|r/beta| ~ 0.3 rad/s per rad), so the yawing polygon is poorly conditioned."""
    frame = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    fc = hp115.at(math.radians(15), "flight")
    result = time_vector(frame[frame.time > 8], fc)
    p = result.estimates
    assert p["l1"]["value"] == pytest.approx(fc.l[0], rel=0.05)
    assert p["lp"]["value"] == pytest.approx(fc.lp, rel=0.05)
    assert abs(p["n1"]["value"] - fc.n[0]) < 3 * p["n1"]["se"]
    assert abs(p["nr"]["value"] - fc.nr) < 3 * p["nr"]["se"]
    assert abs(p["y1"]["value"] - fc.y[0]) < 3 * p["y1"]["se"]
    dr = lateral_modes(LateralDynamics.from_condition(fc)).dutch_roll.eigenvalue
    assert complex(*result.extra["lambda"]) == pytest.approx(dr, abs=2e-3)
    assert result.extra["phi_kinematic_error"] < 0.01


def test_describing_function_fit_recovers_n1_n3() -> None:
    A = np.linspace(0.02, 0.3, 15)
    n_eq = 0.02 + 0.75 * 0.4 * A**2
    fit = describing_function_fit(A, n_eq, np.full_like(A, 1e-4))
    assert fit["n1"] == pytest.approx(0.02) and fit["n3"] == pytest.approx(0.4)


@pytest.mark.slow
def test_n3_from_flight_two_routes(hp115: Aircraft, monkeypatch: pytest.MonkeyPatch) -> None:
    """pipelines/hp115.toml: output error (first 300 s) and the describing function on the
    21-deg growth record both find n3 within 2.5 of their standard errors of the truth."""
    monkeypatch.chdir(ROOT)
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "hp115.toml")
    truth = hp115.at(math.radians(21), "flight").n
    oe = run_estimate(cfg, "oe").estimates
    df = run_estimate(cfg, "timevector", "growth_flight_a21").estimates
    for p in (oe, df):
        assert abs(p["n3"]["value"] - truth[1]) < 2.5 * p["n3"]["se"]
        assert abs(p["n1"]["value"] - truth[0]) < 2.5 * p["n1"]["se"]


def test_estimate_cli_timevector(capsys: pytest.CaptureFixture[str], tmp_path,  # type: ignore[no-untyped-def]
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.test_cli import run

    monkeypatch.chdir(ROOT)
    code, out, _ = run(["estimate", "pipelines/hp115.toml", "--method", "timevector",
                        "--out", str(tmp_path / "tv.json"), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["method"] == "timevector" and {"n1", "nr", "l1", "lp", "y1"} <= set(
        data["parameters"])


def test_assumed_derivatives_come_from_another_estimate_with_their_sd(hp115: Aircraft) -> None:
    """The bundled pipeline assumes n_p, l_r, y_p, y_r from equation error on the same record
    (never the model the record was made with), and their standard errors widen the
    time-vector estimates' (first-order propagation) against the same values taken as exact;
    the estimates stay within 3 of their standard errors of the truth."""
    from hp115id.estimation.time_vector import WEAK_DERIVATIVES, assumed_from

    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "hp115.toml")
    earlier: dict = {}
    result = run_estimate(cfg, "timevector", earlier=earlier)
    assert result.extra["assumed_from"] == "ee"
    values, sds = assumed_from(earlier["ee"], "test")
    assert result.extra["assumed"] == pytest.approx(values)
    assert result.extra["assumed_sd"] == pytest.approx(sds)
    assert set(sds) == set(WEAK_DERIVATIVES)
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    frame = record[record["time"] >= 8.0].reset_index(drop=True)
    fc = hp115.at(math.radians(15), "flight")
    exact = time_vector(frame, fc, values)
    for name, est in result.estimates.items():
        assert est["value"] == pytest.approx(exact.estimates[name]["value"], rel=1e-9)
        assert est["se"] >= exact.estimates[name]["se"] * (1 - 1e-12)
        assert abs(est["value"] - fc.derivatives()[name]) < 3 * est["se"], name
    assert result.estimates["nr"]["se"] > 1.5 * exact.estimates["nr"]["se"]


@pytest.mark.parametrize(("name", "alpha_deg", "variant"), [
    ("dr_flight_a15", 15.0, "flight"), ("dr_flight_a21", 21.0, "flight"),
    ("dr_simulator_a9", 9.0, "simulator")])
def test_free_oscillation_root_is_the_models(hp115: Aircraft, name: str, alpha_deg: float,
                                             variant: str) -> None:
    """Fig. 12's record points: the phasor fit's root of a bundled doublet record is the
    linear model's Dutch-roll root to 6e-4 1/s in real part and 2e-4 Hz in frequency. The
    records are of the nonlinear equations at 1-2 deg of sideslip, so the cubic yawing moment
    moves the root by about that much; the fit's own (white-residual) standard deviations are
    far smaller and do not cover it (measured: 2 to 10 of them)."""
    from hp115id.estimation.time_vector import free_oscillation_root

    record = ingest_time_history(RAW / f"{name}.csv").frame
    root = free_oscillation_root(record, t_start=8.0)
    dyn = LateralDynamics.from_condition(hp115.at(math.radians(alpha_deg), variant))
    dutch_roll = lateral_modes(dyn).dutch_roll.eigenvalue
    assert abs(root["real_part"] - dutch_roll.real) < 6e-4
    assert abs(root["frequency_hz"] - dutch_roll.imag / (2 * math.pi)) < 2e-4
    assert 0 < root["real_part_sd"] < 1e-3 and 0 < root["frequency_hz_sd"] < 1e-4


def test_plot_modes_with_records_and_a_record_without_its_sidecar(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.test_cli import run

    modes = ROOT / "data" / "processed" / "hp115" / "modes_flight.csv"
    if not modes.is_file():
        code, _, err = run(["modes", "--out", str(tmp_path / "modes.csv")], capsys)
        assert code == 0, err
        modes = tmp_path / "modes.csv"
    code, _, err = run(["plot-modes", f"flight={modes}", "--out", str(tmp_path / "f12"),
                          "--records", f"15={RAW / 'dr_flight_a15.csv'}", "--t-start", "8"],
                         capsys)
    assert code == 0, err
    assert (tmp_path / "f12.png").is_file() and (tmp_path / "f12.svg").is_file()
    bare = tmp_path / "bare.csv"
    bare.write_bytes((RAW / "dr_flight_a15.csv").read_bytes())
    code, _, err = run(["plot-modes", f"flight={modes}", "--out", str(tmp_path / "g"),
                        "--records", f"x={bare}"], capsys)
    assert code == 2 and "sidecar" in err and "Traceback" not in err
