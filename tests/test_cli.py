"""The command-line contract: JSON keys, files written, one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hp115id.cli import main
from tests.conftest import HP115_TOML, ROOT, run_python

MODEL_KEYS = {"alpha_rad", "V", "rho", "m", "Ix", "Iz", "Ixz", "S", "s", "g1", "g2", "y", "l",
              "n", "yp", "yr", "lp", "lr", "np", "nr", "quartic", "eigenvalues"}


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(args)
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def test_model_json_contract(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["model", "--aircraft", str(HP115_TOML), "--alpha-deg", "21",
                        "--variant", "flight", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert MODEL_KEYS <= set(data)
    assert data["alpha_rad"] == pytest.approx(np.radians(21))
    assert len(data["quartic"]) == len(data["n"]) == 2 and len(data["quartic"][0]) == 4
    assert len(data["eigenvalues"]) == 5 and all(len(e) == 2 for e in data["eigenvalues"])
    # g1 and g2 multiply phi and psi in Eq. (1a) as printed.
    assert data["g1"] == pytest.approx(9.80665 * np.cos(np.radians(21)))
    assert data["g2"] == pytest.approx(-9.80665 * np.sin(np.radians(21)))


def test_model_text_summary_has_modes(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["model", "--aircraft", str(HP115_TOML), "--alpha-deg", "15"], capsys)
    assert code == 0
    assert "dutch_roll" in out and "spiral" in out and "quartic" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["model", "--variant", "wind"], "unknown variant 'wind'"),
        (["model", "--alpha-deg", "45"], "outside the model's range"),
        (["model", "--alpha-deg", "x"], "--alpha-deg"),
        (["model", "--aircraft", "missing.toml"], "missing.toml: aircraft file not found"),
        (["simulate", "--out", "X.csv", "--duration", "-3"], "duration must be a positive"),
        (["simulate", "--out", "X.csv", "--dt", "0"], "dt must be a positive"),
        (["simulate", "--out", "X.csv", "--variant", "sim"], "unknown variant 'sim'"),
        (["simulate", "--out", "X.csv", "--noise", "beta"], "expected CHANNEL=STD"),
        (["simulate", "--out", "X.csv", "--input", "table"], "needs --input-table"),
        (["simulate", "--out", "X.csv", "--input", "wiggle"], "--input"),
        (["simulate"], "Missing option '--out'"),
        (["nonsense"], "No such command"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(ROOT)
    args = [a.replace("X.csv", str(tmp_path / "x.csv")) for a in args]
    code, out, err = run(args, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hp115id: error:")
    assert message in lines[0]
    assert "Traceback" not in err + out
    assert not list(tmp_path.iterdir())  # nothing written


def test_simulate_writes_record_and_sidecar(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec.csv"
    code, _, _ = run(["simulate", "--aircraft", str(HP115_TOML), "--alpha-deg", "13",
                      "--variant", "simulator", "--duration", "10", "--input", "3211",
                      "--input-channel", "aileron", "--noise", "p=0.003", "--seed", "5",
                      "--out", str(out), "--quiet"], capsys)
    assert code == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["inputs"]["aileron"]["kind"] == "3211"
    assert meta["noise_std"] == {"p": 0.003} and meta["seed"] == 5
    assert out.read_text().startswith("time[s],beta[rad],p[rad/s]")


def test_simulate_from_input_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    table = tmp_path / "u.csv"
    table.write_text("time[s],dr[deg]\n0,0\n1,2\n2,0\n")
    out = tmp_path / "rec.csv"
    code, _, _ = run(["simulate", "--aircraft", str(HP115_TOML), "--duration", "3",
                      "--input", "table", "--input-table", str(table), "--out", str(out),
                      "--quiet"], capsys)
    assert code == 0
    import pandas as pd

    frame = pd.read_csv(out)
    assert frame["dr[rad]"].max() == pytest.approx(np.radians(2), rel=1e-6)


def test_failed_run_keeps_existing_output(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec.csv"
    out.write_text("precious\n")
    code, _, _ = run(["simulate", "--aircraft", str(HP115_TOML), "--alpha-deg", "99",
                      "--out", str(out)], capsys)
    assert code == 2
    assert out.read_text() == "precious\n"


def test_python_dash_m_entry_point() -> None:
    proc = subprocess.run([sys.executable, "-m", "hp115id", "model", "--aircraft",
                           str(HP115_TOML), "--alpha-deg", "40"], capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("hp115id: error: alpha = 40 deg")


def test_exit_codes_user_mistake_2_failed_computation_1(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    # 2: a bad flag, a missing file, a bad value: one line, no traceback
    for args in (["model", "--no-such-flag"], ["extrapolate", str(tmp_path / "none.csv")],
                 ["limit-cycle", "--alpha-deg", "99"]):
        code, _, err = run(args, capsys)
        assert code == 2, args
        assert err.startswith("hp115id: error:") and "Traceback" not in err
    # 1: a computation that failed (one grid point of an amplitude map), the rest written
    from hp115id import amplitude_map

    real = amplitude_map.grid_point

    def sometimes_failing(task: dict[str, object]) -> dict[str, object]:
        if task["factors"] == {"n3": 2.0}:
            raise FloatingPointError("no convergence")
        return real(task)  # type: ignore[arg-type]

    monkeypatch.setattr(amplitude_map, "grid_point", sometimes_failing)
    out = tmp_path / "map.csv"
    code, _, err = run(["sweep", "--grid", "alpha_deg=20:22:3", "--grid", "n3=1:2:2",
                        "--out", str(out), "--quiet"], capsys)
    assert code == 1
    assert "failed" in err and "no convergence" in err and "n3" in err
    assert out.is_file()
    # 0: done
    assert run(["--version"], capsys)[0] == 0


def test_the_command_map_names_every_command_and_its_module() -> None:
    # a command imports only its group's module (start-up); the map must know every command
    import hp115id.cli as cli

    app = cli.load()
    registered = {(c.name or c.callback.__name__.replace("_", "-")):
                  c.callback.__module__.rsplit(".", 1)[-1] for c in app.registered_commands}
    assert registered == cli.COMMANDS


def test_version_and_a_short_command_import_only_what_they_need() -> None:
    code = ("import sys, hp115id.cli as c\n"
            "try:\n    c.main(['--version'])\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('typer', 'numpy', 'pandas', 'scipy') if m in sys.modules]\n"
            "c.load(['model'])\n"
            "print(heavy, 'hp115id.api' in sys.modules, 'scipy.signal' in sys.modules,"
            " 'hp115id.cli.estimate' in sys.modules)")
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("[] False False False"), done.stdout
