"""Pipeline stages and the Make rules generated from them."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from hp115id.app.pipeline_tasks import run_stage_task
from hp115id.errors import InputFileError, ParameterError
from hp115id.pipeline import Pipeline
from tests.conftest import HP115_TOML, ROOT


def write_pipeline(tmp_path: Path, stages: str) -> Path:
    """A pipeline file in a project folder with its own copy of the model (a stage's inputs
    must be inside the project)."""
    model = tmp_path / "data" / "raw" / "hp115" / "aircraft.toml"
    model.parent.mkdir(parents=True, exist_ok=True)
    model.write_bytes(HP115_TOML.read_bytes())
    path = tmp_path / "p.toml"
    path.write_text('name = "t"\naircraft = "data/raw/hp115/aircraft.toml"\n' + stages)
    return path


TWO_STAGES = '''
[stages.model]
task = "model"
args = { aircraft = "{aircraft}", alpha_deg = 21, out = "{out}" }
out = "{proc}/model.json"
needs = ["{aircraft}"]
code = ["modes"]

[stages.cycle]
task = "limit_cycle"
args = { aircraft = "{aircraft}", alpha_deg = 21, out = "{out}" }
out = "{proc}/cycle.json"
needs = ["{stage.model}"]
code = ["limitcycle"]
'''


@pytest.fixture()
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_stages_run_once_and_again_only_when_something_changed(in_tmp: Path) -> None:
    pipe = Pipeline.load(write_pipeline(in_tmp, TWO_STAGES))
    assert list(pipe.stages) == ["model", "cycle"]
    assert pipe.stages["cycle"].after == ("model",)
    first = pipe.run(run_stage_task, quiet=True)
    assert [r.status for r in first] == ["ran", "ran"]
    assert (in_tmp / "data/processed/t/stages/cycle.json").is_file()
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["up to date", "up to date"]
    # The first stage's output is touched: nothing is out of date (contents decide) ...
    model = in_tmp / "data/processed/t/model.json"
    later = time.time() + 5
    os.utime(model, (later, later))
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["up to date"] * 2
    # ... its contents change: only the second is out of date.
    model.write_text(model.read_text().replace('"variant"', '"variant" ', 1))
    assert [r.status for r in pipe.run(run_stage_task, quiet=True)] == ["up to date", "ran"]
    # A changed command re-runs that stage.
    changed = Pipeline.load(write_pipeline(in_tmp, TWO_STAGES.replace(
        'alpha_deg = 21, out = "{out}" }\nout = "{proc}/cycle.json',
        'alpha_deg = 22, out = "{out}" }\nout = "{proc}/cycle.json')))
    assert [r.status for r in changed.run(run_stage_task, quiet=True)] == ["up to date", "ran"]


def test_makefile_rules_have_real_prerequisites(in_tmp: Path) -> None:
    pipe = Pipeline.load(write_pipeline(in_tmp, TWO_STAGES))
    text = pipe.makefile()
    rule = next(line for line in text.splitlines() if line.startswith(
        "data/processed/t/cycle.json:"))
    assert "data/processed/t/model.json" in rule  # the other stage's output
    assert "src/hp115id/limitcycle/exact.py" in rule  # the code it depends on
    assert "src/hp115id/app/limitcycle_tasks.py" in rule  # the core: every task
    assert "src/hp115id/cli/" not in rule  # the command line is not part of a result
    assert "data/processed/t/stages/cycle.cmd" in rule  # its command
    assert "modes.py" not in rule.split("model.json")[1]
    assert "run " in text and "--stage cycle --quiet" in text  # the contents decide
    assert 'limit_cycle {"aircraft"' in pipe.stages["cycle"].command
    assert "pipeline-t: data/processed/t/model.json data/processed/t/cycle.json" in text


@pytest.mark.parametrize(("stages", "message"), [
    ('[stages.a]\ntask = "model"\nargs = { out = "{out}" }\nout = "{nowhere}/a.json"\n',
     "stages.a.out: unknown placeholder {nowhere}"),
    ('[stages.a]\ntask = "model"\nargs = { out = "{stage.b}" }\nout = "a.json"\n',
     "stages.a.args.out: {stage.b}: no stage 'b'"),
    ('[stages.a]\ntask = "x"\nargs = { a = "{stage.b}" }\nout = "{proc}/a"\n[stages.b]\n'
     'task = "y"\nargs = { b = "{stage.a}" }\nout = "{proc}/b"\n',
     "stages: a cycle a -> b -> a"),
    ('[stages.a]\ntask = "model"\nout = "a"\ncode = ["nothing_here"]\n',
     "stages.a.code: 'nothing_here' is neither a module"),
    ('[stages.a]\ntask = "model"\n', "stages.a.out: Field required"),
])
def test_stage_mistakes_name_the_key(in_tmp: Path, stages: str, message: str) -> None:
    with pytest.raises((ParameterError, InputFileError), match=message.replace("{", r"\{")
                       .replace("}", r"\}").replace("(", r"\(").replace(")", r"\)")):
        Pipeline.load(write_pipeline(in_tmp, stages))


def test_a_failing_stage_stops_the_run_and_says_why(in_tmp: Path) -> None:
    bad = TWO_STAGES.replace('alpha_deg = 21, out = "{out}" }\nout = "{proc}/model.json',
                             'alpha_deg = 99, out = "{out}" }\nout = "{proc}/model.json')
    reports = Pipeline.load(write_pipeline(in_tmp, bad)).run(run_stage_task, quiet=True)
    assert [r.status for r in reports] == ["failed"]
    assert "alpha" in reports[0].message


def test_run_command_summary_and_unknown_stage(in_tmp: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from tests.test_cli import run

    config = write_pipeline(in_tmp, TWO_STAGES)
    code, out, _ = run(["run", str(config)], capsys)
    assert code == 0
    assert "model" in out and "ran" in out and "data/processed/t/cycle.json" in out
    code, out, _ = run(["run", str(config), "--summary"], capsys)
    assert code == 0 and out.count("done") == 2
    code, _, err = run(["run", str(config), "--stage", "zz"], capsys)
    assert code == 2 and "no stage ['zz']" in err


def test_the_bundled_pipelines_resolve() -> None:
    """Every stage of the shipped pipeline files resolves (placeholders, dependencies,
    code paths) and the HP 115 one ends with its report."""
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        hp = Pipeline.load(ROOT / "pipelines" / "hp115.toml")
        assert list(hp.stages)[-1] == "report"
        assert "uncertainty_approx" in hp.stages["fig_uncertainty"].after
        twin = Pipeline.load(ROOT / "pipelines" / "twin_otter.toml")
        assert all(s.reference for s in twin.stages.values())
    finally:
        os.chdir(cwd)


def test_config_mistakes_are_reported_with_the_key_path(in_tmp: Path) -> None:
    from hp115id.errors import InputFileError as FileError
    from hp115id.pipeline_config import PipelineConfig

    path = in_tmp / "bad.toml"
    path.write_text('name = "b"\n[records.r]\nsrc = "x.csv"\n[estimate.oe]\nrecord = "r"\n'
                    'bounds = { Cn_beta = [1, 2, 3] }\n')
    with pytest.raises((ParameterError, FileError), match=r"estimate\.oe\.bounds\.Cn_beta"):
        PipelineConfig.from_toml(path)


def test_a_stage_that_reads_the_pipeline_file_depends_on_it(in_tmp: Path) -> None:
    config = write_pipeline(in_tmp, TWO_STAGES + '''
[stages.listing]
task = "estimate"
args = { config = "{config}", method = "ee", out = "{out}" }
out = "{proc}/listing.json"
''')
    pipe = Pipeline.load(config)
    assert config in pipe.prerequisites(pipe.stages["listing"])
    assert config not in pipe.prerequisites(pipe.stages["model"])
    rule = next(line for line in pipe.makefile().splitlines()
                if line.startswith("data/processed/t/listing.json:"))
    assert str(config) in rule


FOUR_STAGES = TWO_STAGES + '''
[stages.modes]
task = "modes"
args = { aircraft = "{aircraft}", out = "{out}" }
out = "{proc}/modes.csv"
needs = ["{aircraft}"]
code = ["modes"]

[stages.cycle22]
task = "limit_cycle"
args = { aircraft = "{aircraft}", alpha_deg = 22, out = "{out}" }
out = "{proc}/cycle22.json"
needs = ["{stage.model}", "{stage.modes}"]
code = ["limitcycle"]
'''


def test_parallel_run_gives_the_serial_outputs_in_dependency_order(in_tmp: Path) -> None:
    """Two forked workers: every stage runs after the stages it reads from, the outputs are
    byte for byte the serial run's, and a second run finds everything up to date."""
    import json

    pipe = Pipeline.load(write_pipeline(in_tmp, FOUR_STAGES))
    serial = pipe.run(run_stage_task, quiet=True)
    assert [r.status for r in serial] == ["ran"] * 4
    proc = in_tmp / "data/processed/t"
    outputs = {p.name: p.read_bytes() for p in proc.glob("*.*") if p.suffix in (".json", ".csv")}
    for p in proc.glob("*.*"):
        if p.is_file():
            p.unlink()
    parallel = Pipeline.load(write_pipeline(in_tmp, FOUR_STAGES)).run(run_stage_task,
                                                                      force=True, jobs=2)
    assert [r.name for r in parallel] == ["model", "cycle", "modes", "cycle22"]
    assert [r.status for r in parallel] == ["ran"] * 4
    assert {p.name: p.read_bytes() for p in proc.glob("*.*")
            if p.suffix in (".json", ".csv")} == outputs
    finished = {r: json.loads((proc / "stages" / f"{r}.json").read_text())["finished"]
                for r in ("model", "modes", "cycle22")}
    assert finished["cycle22"] >= max(finished["model"], finished["modes"])
    again = Pipeline.load(write_pipeline(in_tmp, FOUR_STAGES)).run(run_stage_task, jobs=2)
    assert [r.status for r in again] == ["up to date"] * 4


def test_parallel_run_starts_nothing_after_a_failure(in_tmp: Path) -> None:
    bad = FOUR_STAGES.replace('alpha_deg = 21, out = "{out}" }\nout = "{proc}/model.json',
                              'alpha_deg = 99, out = "{out}" }\nout = "{proc}/model.json')
    reports = Pipeline.load(write_pipeline(in_tmp, bad)).run(run_stage_task, jobs=2)
    status = {r.name: r.status for r in reports}
    assert status["model"] == "failed" and "alpha" in next(
        r.message for r in reports if r.name == "model")
    assert "cycle" not in status and "cycle22" not in status  # they read the failed one
    with pytest.raises(ParameterError, match="--jobs must be at least 1"):
        Pipeline.load(write_pipeline(in_tmp, FOUR_STAGES)).run(run_stage_task, jobs=0)


def test_several_pipeline_files_share_the_workers(in_tmp: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """``hp115id run A.toml B.toml --jobs 2``: both files' stages run (a header before each
    file's summary), a second run finds both up to date, and --stage needs one file."""
    from tests.test_cli import run

    first = write_pipeline(in_tmp, TWO_STAGES)
    second = in_tmp / "q.toml"
    second.write_text(first.read_text().replace('name = "t"', 'name = "u"'))
    code, out, err = run(["run", str(first), str(second), "--jobs", "2"], capsys)
    assert code == 0, err
    assert f"== {first}" in out and f"== {second}" in out and out.count(" ran ") == 4
    assert (in_tmp / "data/processed/u/cycle.json").is_file()
    code, out, _ = run(["run", str(first), str(second), "--jobs", "2"], capsys)
    assert code == 0 and out.count("up to date") == 4
    code, _, err = run(["run", str(first), str(second), "--stage", "model"], capsys)
    assert code == 2 and "give one pipeline file" in err


def test_a_stage_without_a_required_task_argument_is_a_one_line_error() -> None:
    from hp115id.app.pipeline_tasks import run_stage_task
    from hp115id.errors import ParameterError

    with pytest.raises(ParameterError, match="task extrapolate: needs argument record"):
        run_stage_task("extrapolate", {"out_file": "x.json"}, quiet=True)
    with pytest.raises(ParameterError, match="task extrapolate: no argument colour"):
        run_stage_task("extrapolate", {"record": "x.csv", "colour": 1}, quiet=True)
