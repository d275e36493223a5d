"""CLI contract of ``hp115id orbits`` and ``hp115id coupled-cycles``: outputs by suffix, the
estimate and settings applied, and bad input (exit 2 for what the user wrote, 1 for a
computation that failed, one line, no traceback)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hp115id
from hp115id.model import examples
from tests.conftest import HP115_TOML, ROOT
from tests.test_cli import run

PAPER = str(ROOT / "pipelines" / "hp115_paper_model.toml")
WING_ROCK = """
[models.wing_rock]
states = ["phi", "p"]
inputs = ["da"]
equations = { phi = "p", p = "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p + a5*phi**3 + b*da" }
outputs = { phi = "phi", p = "p" }
initial = { phi = "first(phi)", p = "first(p)" }
start = { a1 = -26.0, a2 = 0.7, a3 = -2.6, a4 = -0.35, a5 = 7.0, b = 9.0 }
"""


def test_orbits_csv_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["orbits", PAPER, "--model", "hp115_paper", "--vary",
                          "alpha=0.30:0.45", "--points", "30", "--out",
                          str(tmp_path / "b.csv"), "--plot", str(tmp_path / "b")],
                         capsys)
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "b.csv")
    assert {"alpha", "period_s", "amp_beta", "amp_phi", "peak_beta", "harmonic_beta",
            "multiplier_max", "stable"} <= set(frame.columns)
    assert "Hopf at 0.3321" in out and (tmp_path / "b.png").is_file()
    code, out, _ = run(["orbits", PAPER, "--model", "hp115_paper", "--vary",
                        "alpha=0.30:0.45", "--points", "30", "--out",
                        str(tmp_path / "b.json"), "-q", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert {"model", "vary", "folds", "hopf", "orbits"} <= set(data)
    branch = hp115id.OrbitBranch.read(tmp_path / "b.json")
    assert branch.hopf == pytest.approx(data["hopf"])
    assert len(branch.frame) == len(frame)


def test_orbits_setting_a_constant_moves_the_hopf_point(hp115, tmp_path: Path,
                                                        capsys) -> None:
    from hp115id.modes_over_alpha import divergence_alpha_rad

    code, _, err = run(["orbits", PAPER, "--model", "hp115_paper", "--vary",
                        "alpha=0.17:0.25", "--points", "10", "--set", "side_scale=0.5",
                        "--out", str(tmp_path / "s.json"), "-q"], capsys)
    assert code == 0, err
    branch = hp115id.OrbitBranch.read(tmp_path / "s.json")
    assert branch.hopf[0] == pytest.approx(divergence_alpha_rad(hp115, "simulator"),
                                           rel=1e-6)


def test_orbits_of_an_identified_model_in_its_damping(tmp_path: Path, capsys) -> None:
    (tmp_path / "wr.toml").write_text(WING_ROCK, encoding="utf-8")
    truth = examples.wing_rock()
    record = examples.wing_rock_record(truth, seed=4)
    model = hp115id.Model.from_file(tmp_path / "wr.toml", "wing_rock")
    fit = hp115id.estimate(model, record, method="oe", free=list(truth.free),
                           start=model.start)
    fit.to_json(tmp_path / "fit.json")
    code, out, err = run(["orbits", str(tmp_path / "wr.toml"), "--model", "wing_rock",
                          "--vary", "a2=-0.3:1.0", "--points", "40", "--estimate",
                          str(tmp_path / "fit.json"), "--out", str(tmp_path / "wr.csv")],
                         capsys)
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "wr.csv")
    a2 = fit.parameters.loc["a2", "value"]
    # the estimated model's own cycle lies on the branch at its estimated damping
    cycle = hp115id.periodic_orbit(model, fit, record)
    amp = float(np.interp(a2, frame["a2"], frame["amp_phi"]))
    assert amp == pytest.approx(cycle.amplitudes()["amp_phi"], rel=2e-3)
    assert "Hopf at " in out


@pytest.mark.parametrize(("args", "message"), [
    (["--vary", "alpha"], "give NAME=FROM:TO"),
    (["--vary", "alpha=0.3:x"], "FROM and TO must be numbers"),
    (["--vary", "alpha=0.3:0.3"], "finite and differ"),
    (["--vary", "alph=0.3:0.4"], "--vary alph: .*did you mean 'alpha'"),
    (["--vary", "alpha=0.3:0.4", "--set", "n11=3"], "--set n11: .*did you mean 'n1'"),
    (["--vary", "alpha=0.3:0.4", "--set", "side_scale=x"], "must be a number"),
    (["--vary", "alpha=0.05:0.1"], r"no Hopf point .* --guess STATE=VALUE"),
    (["--vary", "alpha=0.3:0.4", "--points", "1"], "--points"),
    (["--vary", "alpha=0.3:0.4", "--out", "b.txt"], "suffix chooses the format"),
    (["--vary", "alpha=0.3:0.4", "--model", "nope"], "no \\[models.nope\\]"),
    (["--vary", "alpha=0.3:0.4", "--guess", "zz=1", "--period-s", "2"], "'zz' is not a state"),
])
def test_orbits_user_errors_exit_2(args: list[str], message: str, tmp_path: Path,
                                   capsys) -> None:
    base = ["orbits", PAPER, "--model", "hp115_paper", "-q"]
    if "--model" in args:
        base = ["orbits", PAPER, "-q"]
    code, _, err = run([*base, *args], capsys)
    assert code == 2
    assert err.startswith("hp115id: error: ") and err.count("\n") == 1
    assert __import__("re").search(message, err), err


def test_orbits_guess_that_does_not_converge_exits_1(capsys) -> None:
    # a point far from any cycle, given as the orbit to start from: Newton fails
    code, _, err = run(["orbits", PAPER, "--model", "hp115_paper", "--vary", "alpha=0.2:0.4",
                        "--guess", "beta=0.001", "--period-s", "40", "-q"], capsys)
    assert code == 1
    assert err.startswith("hp115id: error: ") and err.count("\n") == 1
    assert "guess" in err and "Traceback" not in err


def test_coupled_cycles_command(tmp_path: Path, capsys) -> None:
    record = ROOT / "data" / "raw" / "hp115" / "coupled_flight_a21.csv"
    code, _, err = run(["coupled-cycles", "--record", str(record), "--aircraft",
                          str(HP115_TOML), "--model-file",
                          str(ROOT / "pipelines" / "hp115_coupled_model.toml"),
                          "--table", str(tmp_path / "t.md"), "--out",
                          str(tmp_path / "c.json"), "-q"], capsys)
    assert code == 0, err
    table = pd.read_csv(tmp_path / "t.csv")
    assert table["orbit_beta_rad"].iloc[0] == pytest.approx(0.0731, rel=0.01)
    assert math.isfinite(table["refined_beta_rad"].iloc[0])
    code, _, err = run(["coupled-cycles", "--record", str(tmp_path / "none.csv"), "-q"],
                       capsys)
    assert code == 2 and "not found" in err


def test_orbits_unknown_state_to_plot_is_refused_before_anything_is_written(
        tmp_path: Path, capsys) -> None:
    out = tmp_path / "b.csv"
    code, _, err = run(["orbits", PAPER, "--model", "hp115_paper", "--vary", "alpha=0.3:0.4",
                        "--points", "5", "--out", str(out), "--plot", str(tmp_path / "p"),
                        "--state", "bta", "-q"], capsys)
    assert code == 2 and "--state bta" in err and "did you mean 'beta'" in err
    assert not out.exists()


def test_orbits_from_an_orbit_instead_of_a_hopf_point(hp115, tmp_path: Path, capsys) -> None:
    from hp115id.limitcycle.lateral import predict_exact

    exact = predict_exact(hp115.at(alpha_deg=21.0, variant="flight").dynamics()).stable
    code, _, err = run(["orbits", PAPER, "--model", "hp115_paper", "--vary",
                        f"alpha={math.radians(21.0)}:0.40", "--points", "8", "--guess",
                        f"beta={exact.sigma_s_rad}", "--period-s", str(exact.period_s),
                        "--out", str(tmp_path / "o.json"), "-q"], capsys)
    assert code == 0, err
    branch = hp115id.OrbitBranch.read(tmp_path / "o.json")
    first = branch.frame.iloc[0]
    assert branch.hopf == [] and first["alpha"] == pytest.approx(math.radians(21.0))
    assert first["period_s"] == pytest.approx(exact.period_s, rel=1e-6)
    assert first["harmonic_beta"] == pytest.approx(exact.sigma_s_rad, rel=1e-6)
