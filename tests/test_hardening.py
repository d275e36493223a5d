"""Bad, careless and hostile input: each defect of the hardening issue, one test each.

Every test runs the command line in process (``main``), in a temporary project folder with a
copy of what it needs, and checks: a clear one-line error with the right exit code, no
traceback, nothing written outside the named output, no input changed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

from tests.conftest import HP115_TOML, ROOT
from tests.test_cli import run

RAW = ROOT / "data" / "raw" / "hp115"


def make_project(folder: Path) -> Path:
    """A project folder: ``data/raw/hp115`` with the model and a few records."""
    raw = folder / "data" / "raw" / "hp115"
    raw.mkdir(parents=True)
    for name in ("aircraft.toml", "dr_flight_a15.csv", "dr_flight_a15.json",
                 "growth_flight_a21.csv", "growth_flight_a21.json", "tunnel_static.csv"):
        shutil.copy(RAW / name, raw / name)
    return folder


@pytest.fixture()
def project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """:func:`make_project` as the working folder."""
    monkeypatch.chdir(make_project(tmp_path))
    return tmp_path


def digest(folder: Path) -> dict[str, str]:
    """sha256 of every file below ``folder``."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def user_error(args: list[str], capsys: pytest.CaptureFixture[str], *needles: str) -> str:
    code, _, err = run(args, capsys)
    assert code == 2, (args, err)
    assert err.startswith("hp115id: error:") and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


# ------------------------------------------------------------------ contents, not paths
UNCERTAINTY = '''name = "u"
aircraft = "data/raw/hp115/aircraft.toml"
[uncertainty]
alpha_deg_from = 22.0
alpha_deg_to = 24.0
points = 3
exact_alpha_deg = [22.0]
draws = 12
seed = 3
[[uncertainty.sources]]
estimate = "ee.json"
parameters = ["n1", "lp"]
'''


def test_a_changed_model_file_under_the_same_name_is_recomputed(
        project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["estimate", str(_ee_pipeline(project)), "--method", "ee", "--out",
                        "ee.json", "--quiet"], capsys)
    assert code == 0, err
    (project / "u.toml").write_text(UNCERTAINTY)
    args = ["uncertainty", "u.toml", "--out", "unc", "--restart", "--quiet"]
    assert run(args, capsys)[0] == 0
    first = json.loads((project / "unc" / "summary_approx.json").read_text())
    model = project / "data" / "raw" / "hp115" / "aircraft.toml"
    stamp = model.stat().st_mtime
    _double_n3(model)
    os.utime(model, (stamp, stamp))  # same name, same time stamp, other contents
    assert run(args, capsys)[0] == 0
    second = json.loads((project / "unc" / "summary_approx.json").read_text())
    sigma = [a["sigma_s_nominal_rad"] for a in first["alphas"]]
    sigma2 = [a["sigma_s_nominal_rad"] for a in second["alphas"]]
    # sigma_s^2 ~ 1/n3: doubling n3 shrinks the amplitude by about sqrt(2)
    assert sigma2[0] == pytest.approx(sigma[0] / 2 ** 0.5, rel=0.05)


def _ee_pipeline(project: Path) -> Path:
    path = project / "ee.toml"
    path.write_text('name = "e"\naircraft = "data/raw/hp115/aircraft.toml"\n'
                    '[records.d]\nsrc = "data/raw/hp115/dr_flight_a15.csv"\nalpha_deg = 15.0\n'
                    '[estimate.ee]\nrecord = "d"\nmodel = "paper"\n')
    return path


def _double_n3(model: Path) -> None:
    import tomllib

    data = tomllib.loads(model.read_text())
    n3 = data["sideslip"]["n"][1]
    lines = model.read_text().splitlines()
    old = "[" + ", ".join(repr(v) for v in n3) + "]"
    new = "[" + ", ".join(repr(2 * v) for v in n3) + "]"
    text = "\n".join(lines) + "\n"
    assert old in text, old
    model.write_text(text.replace(old, new, 1))


STAGES = '''name = "t"
aircraft = "data/raw/hp115/aircraft.toml"
[stages.cycle]
task = "limit_cycle"
args = { aircraft = "{aircraft}", alpha_deg = 21, out = "{out}" }
out = "{proc}/cycle.json"
needs = ["{aircraft}"]
code = ["limitcycle"]
'''


def test_a_stage_is_out_of_date_by_contents_not_time_stamps(project: Path) -> None:
    from hp115id.app.pipeline_tasks import run_stage_task
    from hp115id.pipeline import Pipeline

    (project / "p.toml").write_text(STAGES)
    pipe = Pipeline.load(Path("p.toml"))
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["ran"]
    model = project / "data" / "raw" / "hp115" / "aircraft.toml"
    later = model.stat().st_mtime + 100
    os.utime(model, (later, later))  # touched, not changed
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["up to date"]
    stamp = model.stat().st_mtime
    _double_n3(model)
    os.utime(model, (stamp - 1000, stamp - 1000))  # changed, but older than the output
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["ran"]


# ------------------------------------------------------------------ pipeline files are data
@pytest.mark.parametrize(("stage", "needle"), [
    ('[stages.a]\ntask = "model"\nout = "$(shell touch PWNED)"\n', "stages.a.out"),
    ('[stages."a\\n\\ttouch PWNED"]\ntask = "model"\nout = "{proc}/a.json"\n', "stage name"),
    ('[stages.a]\ntask = "model"\nout = "{proc}/`touch PWNED`.json"\n', "stages.a.out"),
    ('[stages.a]\ntask = "model"\nout = "{proc}/a.json"\nneeds = ["x;touch PWNED"]\n',
     "stages.a.needs"),
    ('[stages.a]\ntask = "model"\nout = "/tmp/elsewhere.json"\n', "stages.a.out"),
    ('[stages.a]\ntask = "model"\nout = "{proc}/../../../x.json"\n', "stages.a.out"),
    ('[stages.a]\ntask = "model"\nout = "data/raw/hp115/x.json"\n', "stages.a.out"),
    ('[stages.a]\ntask = "run"\nargs = { config = "{config}" }\nout = "{proc}/a.txt"\n',
     "its own pipeline"),
])
def test_hostile_stages_are_refused_and_nothing_runs(
        project: Path, capsys: pytest.CaptureFixture[str], stage: str, needle: str) -> None:
    (project / "p.toml").write_text(f'name = "t"\n{stage}')
    before = digest(project)
    user_error(["run", "p.toml", "--makefile"], capsys, needle)
    user_error(["run", "p.toml"], capsys, needle)
    assert not (project / "PWNED").exists()
    assert digest(project) == before


@pytest.mark.parametrize("name", ["/elsewhere", "../../x", "a b", "x$(id)", ""])
def test_a_pipeline_name_is_a_plain_identifier(project: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               name: str) -> None:
    path = _ee_pipeline(project)
    path.write_text(path.read_text().replace('name = "e"', f"name = {json.dumps(name)}"))
    before = digest(project)
    user_error(["estimate", str(path), "--method", "ee", "--quiet"], capsys, "name")
    assert digest(project) == before


# ------------------------------------------------------------------ raw data untouchable
def test_raw_data_and_inputs_are_never_written(project: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    raw = project / "data" / "raw" / "hp115"
    before = digest(raw)
    record = "data/raw/hp115/dr_flight_a15.csv"
    user_error(["ingest", record, "--dt", "0.1", "--out", record], capsys, "data/raw")
    user_error(["sweep", "--out", "data/raw/hp115/sweep.csv", "--points", "3"], capsys,
               "data/raw")
    user_error(["extrapolate", "data/raw/hp115/growth_flight_a21.csv", "--out",
                "data/raw/hp115/growth_flight_a21.json"], capsys)
    assert digest(raw) == before


def test_a_record_and_its_sidecar_never_collide(project: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    user_error(["simulate", "--out", "rec.json", "--duration", "2"], capsys, ".csv")
    user_error(["ingest", "data/raw/hp115/dr_flight_a15.csv", "--out", "rec.json"], capsys,
               ".csv")
    assert not (project / "rec.json").exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["ingest", "data/raw/hp115/dr_flight_a15.csv", "--out", "x.parquet"], ".parquet"),
    (["sweep", "--out", "x.txt", "--points", "3"], ".txt"),
    (["model", "--out", "x.csv"], ".csv"),
    (["limit-cycle", "--out", "x.yaml"], ".yaml"),
])
def test_out_decides_the_format_by_its_suffix_from_a_list(
        project: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        needle: str) -> None:
    user_error(args, capsys, needle)


# ------------------------------------------------------------------ nonsense refused
@pytest.mark.parametrize(("args", "needle"), [
    (["uncertainty", "u.toml", "--out", "unc", "--draws", "0"], "--draws"),
    (["ingest", "data/raw/hp115/dr_flight_a15.csv", "--dt", "0", "--out", "r.csv"], "--dt"),
    (["ingest", "data/raw/hp115/dr_flight_a15.csv", "--dt", "1e-9", "--out", "r.csv"],
     "memory"),
    (["fit-static", "data/raw/hp115/tunnel_static.csv", "--degree", "3",
      "--joint-alpha-degree", "50", "--out", "f.json"], "joint-alpha-degree"),
    (["fit-static", "data/raw/hp115/tunnel_static.csv", "--bootstrap", "-1", "--out",
      "f.json"], "--bootstrap"),
    (["sweep", "--out", "s.csv", "--points", "100000000000"], "--points"),
    (["modes", "--out", "m.csv", "--points", "100000000000"], "--points"),
    (["simulate", "--out", "r.csv", "--duration", "1e12"], "memory"),
    (["simulate", "--out", "r.csv", "--dt", "0"], "--dt"),
    (["simulate", "--out", "r.csv", "--duration", "nan"], "--duration"),
    (["extrapolate", "data/raw/hp115/growth_flight_a21.csv", "--lowpass-hz", "0"],
     "--lowpass-hz"),
    (["limit-cycle", "--alpha-deg", "inf"], "alpha"),
    (["branch", "--out", "b.csv", "--points", "0"], "--points"),
])
def test_nonsense_values_are_refused_where_they_enter(
        project: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        needle: str) -> None:
    (project / "u.toml").write_text(UNCERTAINTY)
    before = set(digest(project))
    user_error(args, capsys, needle)
    assert set(digest(project)) == before


@pytest.mark.parametrize(("change", "needle"), [
    (("Ixz_kgm2 = ", "Ixz_kgm2 = 1e9 # "), "inertia"),
    (("S_m2 = ", "S_m2 = inf # "), "S_m2"),
])
def test_degenerate_models_are_refused_with_the_reason(
        project: Path, capsys: pytest.CaptureFixture[str], change: tuple[str, str],
        needle: str) -> None:
    model = project / "bad.toml"
    model.write_text(HP115_TOML.read_text().replace(*change, 1))
    user_error(["model", "--aircraft", str(model)], capsys, needle)


def test_nan_in_a_polynomial_is_refused(project: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    import re

    text = HP115_TOML.read_text()
    model = project / "bad.toml"
    model.write_text(re.sub(r"(?m)^lp = \[[^\]]*\]", "lp = [-0.1, nan]", text, count=1))
    assert "lp = [-0.1, nan]" in model.read_text()
    user_error(["model", "--aircraft", str(model)], capsys, "finite")


@pytest.mark.parametrize(("toml", "needle"), [
    ("[estimate.oe]\nrecord = \"d\"\nfree = [\"n1\"]\nbounds = { n1 = [1.0, -1.0] }\n",
     "bounds"),
    ("[models.m]\nstates = [\"x\"]\nconstants = { S = true }\nequations = { x = { x = -1 } }"
     "\noutputs = { x = { x = 1 } }\n", "constants"),
])
def test_config_values_booleans_and_inverted_bounds_are_refused(
        project: Path, capsys: pytest.CaptureFixture[str], toml: str, needle: str) -> None:
    path = project / "bad.toml"
    path.write_text('name = "b"\n[records.d]\nsrc = "data/raw/hp115/dr_flight_a15.csv"\n'
                    'alpha_deg = 15.0\n' + toml)
    user_error(["estimate", str(path), "--method", "oe", "--quiet"], capsys, needle)


def test_a_centre_is_not_a_limit_cycle(project: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    path = project / "osc.toml"
    path.write_text("[[term]]\nx = 1\nv = 0\ncoef = 1.0\n")  # x'' + x = 0
    user_error(["oscillator", str(path)], capsys, "no nonlinear")


def test_unreadable_files_are_one_line_errors(project: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    (project / "text.mat").write_text("not a MATLAB file\n")
    user_error(["ingest", "text.mat", "--out", "r.csv"], capsys, "text.mat")
    (project / "wrong.csv").write_text("a,b\n1,2\n")
    user_error(["plot-modes", "x=wrong.csv", "--out", "fig"], capsys, "wrong")


# ------------------------------------------------------------------ OS errors on output
def test_an_output_that_cannot_be_written_names_the_path(
        project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (project / "a_dir").mkdir()
    (project / "a_file").write_text("x")
    user_error(["model", "--out", "a_dir"], capsys, "a_dir")
    user_error(["sweep", "--points", "3", "--out", "a_file/s.csv"], capsys, "a_file")
    user_error(["limit-cycle", "--out", "a_file/c.json"], capsys, "a_file")


# ------------------------------------------------------------------ nothing left behind
def test_a_failed_sweep_plot_leaves_no_table(project: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    (project / "a_file").write_text("x")
    user_error(["sweep", "--points", "3", "--alpha-deg-from", "20", "--alpha-deg-to", "22",
                "--out", "s.csv", "--plot", "a_file/fig"], capsys, "a_file")
    assert not (project / "s.csv").exists() and not (project / "s.json").exists()


def test_a_failed_uncertainty_run_leaves_no_store(project: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    (project / "u.toml").write_text(UNCERTAINTY.replace('"ee.json"', '"missing.json"'))
    user_error(["uncertainty", "u.toml", "--out", "unc"], capsys, "missing.json")
    assert not (project / "unc").exists()
    # every draw fails (the nominal model too): the run fails and leaves no store behind
    from hp115id import uncertainty

    def failing(task: dict[str, object]) -> dict[str, object]:
        raise FloatingPointError("overflow")

    assert run(["estimate", str(_ee_pipeline(project)), "--out", "ee.json", "--quiet"],
               capsys)[0] == 0
    (project / "u.toml").write_text(UNCERTAINTY)
    monkeypatch.setattr(uncertainty, "limit_cycle_draw", failing)
    code, _, err = run(["uncertainty", "u.toml", "--out", "unc", "--quiet"], capsys)
    assert code in (1, 2) and "overflow" in err and "Traceback" not in err
    assert not list((project / "unc").glob("draws_*"))


def test_a_torn_last_line_of_a_store_is_cut_before_appending(tmp_path: Path) -> None:
    from hp115id.parallel import run_tasks

    tasks = [{"x": float(i)} for i in range(4)]
    store = tmp_path / "s.jsonl"
    run_tasks(_square, tasks[:2] + tasks[2:], store=store)  # complete
    lines = store.read_text().splitlines()
    store.write_text("\n".join(lines[:3]) + "\n" + lines[3][:7])  # killed mid-line
    result = run_tasks(_square, tasks, store=store)
    assert result.reused == 2 and all(r is not None for r in result.results)
    for line in store.read_text().splitlines():
        json.loads(line)  # every line whole


def _square(task: dict[str, float]) -> dict[str, float]:
    return {"y": task["x"] ** 2}


@pytest.mark.parametrize(("term", "needle"), [
    ("x = 1\nv = 2\ncoef = true", "coef"),
    ("x = true\nv = 2\ncoef = 1.0", "x"),
    ("x = 1\nv = 2\ncoef = \"0.5\"", "coef"),
    ("x = 1.5\nv = 2\ncoef = 1.0", "x"),
])
def test_an_oscillator_file_refuses_booleans_and_text_for_numbers(
        project: Path, capsys: pytest.CaptureFixture[str], term: str, needle: str) -> None:
    # `coef = true` was read as 1.0 and solved
    path = project / "osc.toml"
    path.write_text("[[term]]\nx = 1\nv = 0\ncoef = 1.0\n[[term]]\n" + term + "\n")
    user_error(["oscillator", str(path)], capsys, "term 2", needle)


def test_a_sidecar_refuses_a_boolean_for_a_number(project: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    table = project / "data" / "raw" / "hp115" / "tunnel_static.csv"
    shutil.copy(table, project / "t.csv")
    (project / "t.json").write_text('{"reference_area_m2": true}\n')
    user_error(["fit-static", str(project / "t.csv"), "--out", str(project / "f.json")],
               capsys, "t.json", "reference_area_m2")
    record = project / "r.csv"
    shutil.copy(RAW / "coupled_flight_a21.csv", record)
    meta = json.loads((RAW / "coupled_flight_a21.json").read_text())
    (project / "r.json").write_text(json.dumps({**meta, "alpha_deg": True}))
    user_error(["coupled-cycles", "--record", str(record), "--model-file",
                str(ROOT / "pipelines" / "hp115_coupled_model.toml"), "-q"], capsys,
               "r.json", "alpha_deg")
