"""Fuzzing every command with random and adversarial values (hypothesis).

Each example runs one command in process, in a project folder with copies of its inputs, with
options drawn from adversarial values (zero, negative, huge, NaN, infinity, text, empty,
hostile paths) and small valid ones. Whatever the values: the exit code is 0, 1 or 2, there is
never a traceback, no file appears outside the named output, and no input changes. Pipeline,
aircraft and oscillator files are fuzzed the same way, value by value.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hp115id.cli import main
from tests.conftest import HP115_TOML
from tests.test_hardening import STAGES, make_project

FUZZ = settings(max_examples=int(os.environ.get("HP115ID_FUZZ_EXAMPLES", "25")),
                deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

NUMBERS = st.sampled_from(["0", "-1", "1e300", "-1e300", "nan", "inf", "-inf", "1e-300",
                           "abc", "", "1e11", "3", "0.5", "21", "2", "-0", "1_0"])
PATHS = st.sampled_from(["out.csv", "out.json", "out.parquet", "x", "a_dir", "a_file/x.csv",
                         "data/raw/hp115/dr_flight_a15.csv", "../escape.csv", "$(touch PWNED)",
                         "out dir/x.csv", "data/raw/x.json"])


@contextmanager
def project() -> Iterator[Path]:
    """A fresh project folder as the working folder."""
    folder = make_project(Path(tempfile.mkdtemp(prefix="hp115id-fuzz-")))
    (folder / "a_dir").mkdir()
    (folder / "a_file").write_text("x")
    (folder / "osc.toml").write_text("[[term]]\nx = 1\nv = 0\ncoef = 1.0\n"
                                     "[[term]]\nx = 0\nv = 1\ncoef = -0.1\n"
                                     "[[term]]\nx = 2\nv = 1\ncoef = 0.1\n")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        yield folder
    finally:
        os.chdir(cwd)
        shutil.rmtree(folder, ignore_errors=True)


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def check(args: list[str], outputs: set[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Run ``args``; only ``outputs`` (and files beside them) may appear or change."""
    with project() as folder:
        before = snapshot(folder)
        with pytest.raises(SystemExit) as info:
            main(args)
        _, err = capsys.readouterr()
        code = int(info.value.code or 0)
        assert code in (0, 1, 2), (args, code, err)
        assert "Traceback" not in err, (args, err)
        if code == 2:
            assert err.startswith("hp115id: error:"), (args, err)
        assert not (folder / "PWNED").exists()
        after = snapshot(folder)
        allowed = {str(Path(o).with_suffix(s)) for o in outputs
                   for s in ("", ".json", ".csv", ".png", ".svg", ".md", ".jsonl")}
        changed = {k for k in after if before.get(k) != after[k]}
        stray = {k for k in changed
                 if k not in allowed and not any(k.startswith(o.rstrip("/") + "/")
                                                 for o in outputs)}
        assert not stray, (args, stray)
        assert all(after.get(k) == v for k, v in before.items()
                   if k.startswith("data/raw")), args


@FUZZ
@given(alpha=NUMBERS, variant=st.sampled_from(["flight", "simulator", "nope", ""]),
       out=PATHS, method=st.sampled_from(["approx", "exact", "x"]))
def test_fuzz_model_and_limit_cycle(capsys: pytest.CaptureFixture[str], alpha: str,
                                    variant: str, out: str, method: str) -> None:
    check(["model", "--alpha-deg", alpha, "--variant", variant, "--out", out], {out}, capsys)
    check(["limit-cycle", "--alpha-deg", alpha, "--variant", variant, "--method", method,
           "--out", out], {out}, capsys)


@FUZZ
@given(a0=NUMBERS, a1=NUMBERS, points=NUMBERS, out=PATHS, method=st.sampled_from(
    ["approx", "exact"]))
def test_fuzz_sweeps(capsys: pytest.CaptureFixture[str], a0: str, a1: str, points: str,
                     out: str, method: str) -> None:
    small = points if points in ("0", "-1", "1e11", "abc", "", "nan") else "3"
    check(["sweep", "--alpha-deg-from", a0, "--alpha-deg-to", a1, "--points", small,
           "--method", method, "--out", out, "--quiet"], {out}, capsys)
    check(["modes", "--alpha-deg-from", a0, "--alpha-deg-to", a1, "--points", points,
           "--out", out, "--quiet"], {out}, capsys)
    check(["branch", "--alpha-deg-to", a1, "--points", small, "--step", a0, "--out", out,
           "--quiet"], {out}, capsys)


@FUZZ
@given(duration=NUMBERS, dt=NUMBERS, beta=NUMBERS, out=PATHS,
       kind=st.sampled_from(["none", "doublet", "3211", "table", "x"]))
def test_fuzz_simulate(capsys: pytest.CaptureFixture[str], duration: str, dt: str,
                       beta: str, out: str, kind: str) -> None:
    short = duration if duration not in ("3", "21", "2", "0.5") else "1"
    check(["simulate", "--duration", short, "--dt", dt, "--beta0-deg", beta, "--input", kind,
           "--out", out, "--quiet"], {out}, capsys)


@FUZZ
@given(dt=NUMBERS, gap=NUMBERS, out=PATHS, fmt=st.sampled_from(
    ["auto", "csv", "mat", "asc", "wpd-json", "static", "nope"]),
    src=st.sampled_from(["data/raw/hp115/dr_flight_a15.csv", "data/raw/hp115/aircraft.toml",
                         "a_file", "a_dir", "missing.csv"]))
def test_fuzz_ingest_and_extrapolate(capsys: pytest.CaptureFixture[str], dt: str, gap: str,
                                     out: str, fmt: str, src: str) -> None:
    check(["ingest", src, "--format", fmt, "--dt", dt, "--max-gap", gap, "--out", out,
           "--quiet"], {out}, capsys)
    check(["extrapolate", src.replace("dr_flight_a15", "growth_flight_a21"), "--lowpass-hz",
           dt, "--out", out], {out}, capsys)


@FUZZ
@given(degree=st.sampled_from(["1", "3", "5", "auto", "7", "x"]), joint=NUMBERS,
       boot=st.sampled_from(["-1", "0", "3", "1e11", "x"]), out=PATHS,
       constraint=st.sampled_from(["n3>=1e-4", "n3>=", "q9<=1", "slope>=0[0:0.35]", "$(x)"]))
def test_fuzz_fit_static(capsys: pytest.CaptureFixture[str], degree: str, joint: str,
                         boot: str, out: str, constraint: str) -> None:
    args = ["fit-static", "data/raw/hp115/tunnel_static.csv", "--degree", degree,
            "--bootstrap", boot, "--constraint", constraint, "--out", out]
    check(args, {out}, capsys)
    check([*args, "--joint-alpha-degree", joint], {out}, capsys)


def _mutated(text: str, key: str, value: str) -> str:
    import re

    return re.sub(rf"(?m)^{re.escape(key)}\s*=.*$", f"{key} = {value}", text, count=1)


TOML_VALUES = st.sampled_from(["0", "-1", "1e308", "nan", "inf", "true", '"x"', "[]",
                               "[1, 2]", "{}", '"$(touch PWNED)"', '"../../x"', "1e-300"])


@FUZZ
@given(key=st.sampled_from(["mass_kg", "Ix_kgm2", "Ixz_kgm2", "S_m2", "s_m", "rho_kgm3",
                            "Kp", "min_deg", "max_deg", "y", "n", "lp", "side_force_scale"]),
       value=TOML_VALUES, alpha=st.sampled_from(["21", "15", "nan"]))
def test_fuzz_aircraft_file(capsys: pytest.CaptureFixture[str], key: str, value: str,
                            alpha: str) -> None:
    with project() as folder:
        (folder / "m.toml").write_text(_mutated(HP115_TOML.read_text(), key, value))
        for args in (["model", "--aircraft", "m.toml", "--alpha-deg", alpha],
                     ["limit-cycle", "--aircraft", "m.toml", "--alpha-deg", alpha]):
            with pytest.raises(SystemExit) as info:
                main(args)
            _, err = capsys.readouterr()
            assert int(info.value.code or 0) in (0, 1, 2) and "Traceback" not in err, (
                key, value, err)


@FUZZ
@given(x=st.sampled_from(["0", "1", "2", "-1", "99", "1.5", '"a"', "true"]),
       v=st.sampled_from(["0", "1", "2", "-1", "99"]), coef=TOML_VALUES,
       sigma=st.sampled_from(["10", "0", "-1", "nan", "1e300"]),
       method=st.sampled_from(["approx", "exact"]))
def test_fuzz_oscillator_file(capsys: pytest.CaptureFixture[str], x: str, v: str, coef: str,
                              sigma: str, method: str) -> None:
    with project() as folder:
        (folder / "o.toml").write_text("[[term]]\nx = 1\nv = 0\ncoef = 1.0\n"
                                       f"[[term]]\nx = {x}\nv = {v}\ncoef = {coef}\n"
                                       "[[term]]\nx = 2\nv = 1\ncoef = 0.1\n")
        with pytest.raises(SystemExit) as info:
            main(["oscillator", "o.toml", "--sigma-max", sigma, "--method", method])
        _, err = capsys.readouterr()
        assert int(info.value.code or 0) in (0, 1, 2) and "Traceback" not in err, err




@FUZZ
@given(key=st.sampled_from(["name", "task", "out", "needs", "args", "aircraft"]),
       value=TOML_VALUES | st.sampled_from(['"/etc/x"', '"{proc}/../../x"', '"a\\nb"',
                                            '["{raw}/../x"]', '"run"', '"{stage.cycle}"']))
def test_fuzz_pipeline_file(capsys: pytest.CaptureFixture[str], key: str,
                            value: str) -> None:
    with project() as folder:
        (folder / "p.toml").write_text(_mutated(STAGES, key, value))
        before = snapshot(folder)
        for args in (["run", "p.toml", "--makefile"], ["run", "p.toml", "--quiet"]):
            with pytest.raises(SystemExit) as info:
                main(args)
            _, err = capsys.readouterr()
            assert int(info.value.code or 0) in (0, 1, 2) and "Traceback" not in err, (
                key, value, err)
        assert not (folder / "PWNED").exists() and not Path("/etc/x").exists()
        changed = {k for k, v in snapshot(folder).items() if before.get(k) != v}
        assert all(k.startswith(("data/processed/", "reports/")) for k in changed), changed


@FUZZ
@given(channels=st.sampled_from(["aileron,rudder", "rudder", "aileron,aileron", "x", ""]),
       band=st.sampled_from(["0.1:1.5", "1.5:0.1", "0:1", "a:b", "0.1", "0.1:1e9"]),
       duration=NUMBERS, amplitude=st.sampled_from(["2", "-1", "nan", "1,2", "1,2,3", "x"]),
       out=PATHS)
def test_fuzz_design_input(capsys: pytest.CaptureFixture[str], channels: str, band: str,
                           duration: str, amplitude: str, out: str) -> None:
    short = duration if duration not in ("21", "1e300", "1e11", "inf") else "20"
    check(["design-input", "--channels", channels, "--band", band, "--duration", short,
           "--amplitude", amplitude, "--out", out, "--quiet"], {out}, capsys)


@FUZZ
@given(kind=st.sampled_from(["amplitude", "branch", "envelope", "table2", "derivatives",
                             "responses", "uncertainty", "residuals", "estimates-table",
                             "model-table", "n3-comparison", "nope"]),
       source=st.sampled_from(["data/raw/hp115/dr_flight_a15.csv", "a_file", "missing.json",
                               "data/raw/hp115/aircraft.toml", "osc.toml"]),
       draws=NUMBERS, out=PATHS)
def test_fuzz_figures_estimates_and_studies(capsys: pytest.CaptureFixture[str], kind: str,
                                            source: str, draws: str, out: str) -> None:
    stem = str(Path(out).with_suffix(""))
    check(["figure", kind, "--out", stem, "--sweep", f"x={source}", "--approx", source,
           "--exact", source, "--extrapolation", source, "--record", source, "--records",
           f"x={source}", "--estimate", f"x={source}", "--joint-fit", source], {stem},
          capsys)
    check(["plot-modes", f"x={source}", "--out", stem], {stem}, capsys)
    check(["predict-from-fits", source, "--out", out], {out}, capsys)
    for config in (source, "osc.toml"):
        check(["estimate", config, "--method", "ee", "--out", out, "--quiet"], {out}, capsys)
        check(["derivatives", config, "--out", out, "--quiet"], {out}, capsys)
        check(["uncertainty", config, "--out", "unc", "--draws", draws, "--quiet"],
              {"unc/"}, capsys)
        check(["report", config, "--headline", out], {out}, capsys)
    check(["verify-data", "data/raw/hp115", "--out", out], {out}, capsys)
