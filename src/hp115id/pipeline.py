"""The pipeline's stages: what ``hp115id run`` executes and what the Makefile is made of.

A pipeline file lists its stages (``[stages.NAME]``): the task that makes it (a name of
:data:`hp115id.app.TASKS`, the command's name with ``_`` for ``-``) with its keyword
arguments (the command's flags by their Python names), its output file, the files it reads
and the parts of the package its result depends on::

    [stages.sweep_flight_approx]
    task = "sweep"
    args = { aircraft = "{aircraft}", alpha_deg_from = 15.0, method = "approx", out = "{out}" }
    out = "{proc}/limitcycle/sweep_flight_approx.csv"
    needs = ["{aircraft}"]
    code = ["limitcycle"]

Placeholders: ``{aircraft}`` (the pipeline's model file), ``{proc}``
(``data/processed/<pipeline>``), ``{raw}``, ``{reports}``, ``{out}`` (this stage's output),
``{config}`` (the pipeline file), ``{reference}`` (``HP115ID_REFERENCE_DATA``) and
``{stage.NAME}`` (another stage's output: a dependency).
``code`` names modules or subpackages of ``src/hp115id``; the core (model, dynamics, CLI,
I/O, configuration) is always included.

A stage is out of date when its output is missing, when the contents of anything it reads or
depends on changed since its last run (sha256 of each file, recorded in
``{proc}/stages/NAME.json``; the pipeline file too, for a task that reads it through
``{config}``), or when its task or arguments changed. Time stamps decide nothing: Make, which
looks at them, only asks ``hp115id run --stage NAME``, which runs the stage or, when its
inputs' contents are unchanged, touches its output so that Make agrees.
``hp115id run CONFIG`` runs the out-of-date stages in order, each in this process by calling
its task function (given to :meth:`Pipeline.run` by the application layer), and writes
``{proc}/stages/NAME.json`` (command, seconds, outputs with their sha256).
``hp115id run CONFIG --makefile`` prints the same graph as Make rules, which the Makefile
includes: ``make all`` after a change re-runs only what depends on it.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hp115id.errors import HP115Error, ParameterError
from hp115id.io import sha256_of, write_json_atomic, write_text_atomic
from hp115id.pipeline_config import PipelineConfig, expand

#: a stage's name: it becomes a file name and a Make target
STAGE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
#: what a path written into a Makefile may hold (placeholders before they are filled)
SAFE_PATH = re.compile(r"[A-Za-z0-9_.+/{}-]+")

#: how a stage is run: ``run_task(task_name, arguments, quiet)``
TaskRunner = Callable[[str, dict[str, Any], bool], object]

PACKAGE = Path(__file__).resolve().parent
CORE = ("__init__.py", "_version.py", "aircraft.py", "dynamics.py", "io.py", "errors.py",
        "config_files.py", "pipeline_config.py", "results.py", "api.py", "app")


@dataclass(frozen=True)
class Stage:
    """One resolved stage."""

    name: str
    task: str
    args: dict[str, Any]
    out: Path
    needs: tuple[Path, ...]
    code: tuple[Path, ...]
    after: tuple[str, ...]
    reference: bool = False
    reads_config: bool = False

    @property
    def command(self) -> str:
        """The task and its arguments, as the stage's ``.cmd`` file records them."""
        return f"{self.task} " + json.dumps(self.args, sort_keys=True)


@dataclass
class StageReport:
    """What happened to a stage in one run."""

    name: str
    status: str  # "ran", "up to date", "skipped", "failed"
    seconds: float = 0.0
    out: Path | None = None
    message: str = ""


@dataclass
class Pipeline:
    """The stages of one pipeline file, in dependency order."""

    config: PipelineConfig
    config_path: Path
    stages: dict[str, Stage] = field(default_factory=dict)
    #: sha256 by (path, size, mtime_ns): many stages read the same records and modules
    hashes: dict[tuple[str, int, int], str] = field(default_factory=dict, repr=False)

    @property
    def proc(self) -> Path:
        return self.project / "data" / "processed" / self.config.name

    @property
    def project(self) -> Path:
        """The folder ``{raw}``, ``{proc}`` and ``{reports}`` are in."""
        return self.config.resolve(self.config.project)

    @classmethod
    def load(cls, path: Path) -> Pipeline:
        cfg = PipelineConfig.from_toml(path)
        pipe = cls(cfg, Path(path))
        pipe.stages = pipe._resolve()
        return pipe

    # ---------------------------------------------------------------- resolution
    def _values(self) -> dict[str, str]:
        cfg = self.config
        return {"aircraft": str(cfg.resolve(cfg.aircraft)) if cfg.aircraft else "",
                "proc": str(self.proc), "raw": str(self.project / "data" / "raw"),
                "reports": str(self.project / "reports"), "project": str(self.project),
                "config": str(self.config_path),
                "reference": str(expand("${HP115ID_REFERENCE_DATA}"))}

    def _path(self, text: str, values: dict[str, str], outs: dict[str, Path], where: str,
              after: list[str] | None = None) -> Path:
        """A stage's ``out`` or ``needs`` entry: placeholders expand to paths from the working
        folder; a literal relative path is relative to the pipeline file."""
        filled = _fill(text, values, outs, where, after)
        return Path(filled) if text.startswith("{") else self.config.resolve(filled)

    def _check_stage(self, name: str, spec: Any) -> None:
        if not STAGE_NAME.fullmatch(name):
            raise ParameterError(f"stages: stage name {name!r} is not a plain name (letters, "
                                 "digits, _ and -, starting with a letter)")
        for key, texts in (("out", [spec.out]), ("needs", spec.needs)):
            for text in texts:
                if not SAFE_PATH.fullmatch(text) or ".." in Path(text).parts:
                    raise ParameterError(f"stages.{name}.{key}: {text!r} is not a plain "
                                         "relative path (letters, digits, _ . - / and "
                                         "placeholders; no '..', '$', quotes, spaces or "
                                         "newlines)")
        if spec.task == "run":
            config = str(spec.args.get("config", ""))
            if "{config}" in config or Path(config).resolve() == self.config_path.resolve():
                raise ParameterError(f"stages.{name}: a stage cannot run its own pipeline "
                                     "(it would run itself again and again)")

    def _check_paths(self, stage: Stage) -> None:
        """Outputs inside the project's data/processed or reports, inputs inside the
        project, every path plain (they reach a Makefile)."""
        project = self.project.resolve()
        places = (project / "data" / "processed", project / "reports")
        out = stage.out.resolve()
        if not any(out.is_relative_to(p) for p in places) or not SAFE_PATH.fullmatch(
                str(stage.out)):
            raise ParameterError(f"stages.{stage.name}.out: {stage.out} is not under "
                                 f"{places[0]} or {places[1]}")
        for need in stage.needs:
            if not need.resolve().is_relative_to(project) or not SAFE_PATH.fullmatch(
                    str(need)):
                raise ParameterError(f"stages.{stage.name}.needs: {need} is outside the "
                                     f"project {project} or not a plain path")

    def _resolve(self) -> dict[str, Stage]:
        for name, spec in self.config.stages.items():
            self._check_stage(name, spec)
        values = self._values()
        outs = {name: self._path(s.out, values, {}, f"stages.{name}.out")
                for name, s in self.config.stages.items()}
        resolved: dict[str, Stage] = {}
        for name, spec in self.config.stages.items():
            after: list[str] = []
            local = {**values, "out": str(outs[name])}
            args = _fill_args(spec.args, local, outs, f"stages.{name}.args", after)
            needs = [self._path(n, local, outs, f"stages.{name}.needs", after)
                     for n in spec.needs]
            code = _code_files(spec.code, f"stages.{name}.code")
            inputs = [*needs, *(outs[a] for a in after)]
            reads_config = "{config}" in json.dumps(spec.args)
            resolved[name] = Stage(name, spec.task, args, outs[name],
                                   tuple(dict.fromkeys(inputs)), code,
                                   tuple(dict.fromkeys(after)), spec.needs_reference_data,
                                   reads_config)
        for stage in resolved.values():
            self._check_paths(stage)
        return {n: resolved[n] for n in _topological(resolved)}

    # ---------------------------------------------------------------- state
    def command_file(self, stage: Stage) -> Path:
        return self.proc / "stages" / f"{stage.name}.cmd"

    def write_command_files(self) -> None:
        """Record each stage's command where it changed (a Make prerequisite)."""
        for stage in self.stages.values():
            path = self.command_file(stage)
            text = stage.command + "\n"
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                write_text_atomic(path, text)

    def record_file(self, stage: Stage) -> Path:
        """``{proc}/stages/NAME.json``: the stage's last run."""
        return self.proc / "stages" / f"{stage.name}.json"

    def input_hashes(self, stage: Stage) -> dict[str, str]:
        """sha256 of every prerequisite (``missing`` for one that does not exist)."""
        return {str(p): self._sha256(p) for p in self.prerequisites(stage)}

    def _sha256(self, path: Path) -> str:
        try:
            info = path.stat()
        except OSError:
            return "missing"
        if not path.is_file():
            return "missing"
        key = (str(path), info.st_size, info.st_mtime_ns)
        if key not in self.hashes:
            self.hashes[key] = sha256_of(path)
        return self.hashes[key]

    def out_of_date(self, stage: Stage) -> bool:
        """Whether a stage must run: its output is missing, or its task, its arguments or
        the contents of anything it depends on differ from its last run (sha256 of each
        input file, as ``stages/NAME.json`` recorded them; time stamps are not looked at)."""
        record = self.record_file(stage)
        if not stage.out.exists() or not record.is_file():
            return True
        try:
            last = json.loads(record.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            return True
        return bool(last.get("command") != stage.command
                    or last.get("inputs") != self.input_hashes(stage))

    def prerequisites(self, stage: Stage) -> tuple[Path, ...]:
        """What a stage's output depends on: the files it reads, its code, and the pipeline
        file itself when its command reads it (``{config}``)."""
        return (*stage.needs, *stage.code, *((self.config_path,) if stage.reads_config else ()))

    # ---------------------------------------------------------------- running
    def run(self, run_task: TaskRunner, only: Sequence[str] = (), force: bool = False,
            quiet: bool = False, jobs: int = 1) -> list[StageReport]:
        """Run the out-of-date stages (or ``only`` those, with ``force`` regardless), each
        through ``run_task(task, args, quiet)``; with ``jobs`` > 1 on that many forked worker
        processes, a stage starting when the stages it reads from have finished, each
        without progress bars (:mod:`hp115id.pipeline_scheduler`)."""
        unknown = [n for n in only if n not in self.stages]
        if unknown:
            raise ParameterError(f"{self.config_path}: no stage {unknown} (stages: "
                                 f"{', '.join(self.stages)})")
        if jobs < 1:
            raise ParameterError(f"--jobs must be at least 1, got {jobs}")
        self.write_command_files()
        selected = [s for s in self.stages.values() if not only or s.name in only]
        if jobs > 1 and len(selected) > 1:
            from hp115id.pipeline_scheduler import run_parallel

            by_key = run_parallel([(self, selected)], run_task, force, jobs)
            return [by_key[0, s.name] for s in selected if (0, s.name) in by_key]
        reports = []
        for stage in selected:
            report = self.check_stage(stage, force)
            reports.append(report if report is not None
                           else self.run_stage(stage, run_task, quiet))
            if reports[-1].status == "failed":
                break
        return reports

    def check_stage(self, stage: Stage, force: bool = False) -> StageReport | None:
        """The report of a stage that needs no run (skipped for want of reference data, or up
        to date: its output is touched so that Make agrees), or None when it must run."""
        if stage.reference and not _reference_available():
            return StageReport(stage.name, "skipped", message="reference data not found "
                               "(set HP115ID_REFERENCE_DATA)")
        if not force and not self.out_of_date(stage):
            stage.out.touch()
            return StageReport(stage.name, "up to date", out=stage.out)
        return None

    def run_stage(self, stage: Stage, run_task: TaskRunner, quiet: bool) -> StageReport:
        """Run one stage now and record its inputs' sha256 in ``stages/NAME.json``."""
        stage.out.parent.mkdir(parents=True, exist_ok=True)
        inputs = self.input_hashes(stage)  # what the output is made from
        start = time.perf_counter()
        try:
            run_task(stage.task, stage.args, quiet)
        except HP115Error as exc:
            return StageReport(stage.name, "failed", time.perf_counter() - start,
                               message=str(exc))
        seconds = time.perf_counter() - start
        outputs = sorted(p for p in stage.out.parent.glob(stage.out.stem + ".*")
                         if p.is_file() and p.suffix in (stage.out.suffix, ".svg", ".png",
                                                         ".csv", ".md", ".json", ".pdf",
                                                         ".html"))
        write_json_atomic(self.record_file(stage), {
            "stage": stage.name, "command": stage.command, "inputs": inputs,
            "seconds": round(seconds, 3),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "outputs": [{"path": str(p), "bytes": p.stat().st_size,
                         "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
                        for p in outputs]})
        return StageReport(stage.name, "ran", seconds, stage.out)

    def last_runs(self) -> list[StageReport]:
        """Each stage's last run, from its ``stages/NAME.json`` (for the end-of-make
        summary)."""
        reports = []
        for stage in self.stages.values():
            record = self.record_file(stage)
            if stage.reference and not _reference_available():
                reports.append(StageReport(stage.name, "skipped", message="reference data "
                                           "not found (set HP115ID_REFERENCE_DATA)"))
            elif record.is_file() and stage.out.exists():
                data = json.loads(record.read_text(encoding="utf-8"))
                status = "stale" if self.out_of_date(stage) else "done"
                reports.append(StageReport(stage.name, status, float(data["seconds"]),
                                           stage.out, f"(ran {data['finished']})"))
            else:
                reports.append(StageReport(stage.name, "missing", out=stage.out))
        return reports

    # ---------------------------------------------------------------- Make
    def makefile(self, hp: str = "$(HP)", deps: str = "$(STAMP)") -> str:
        """Make rules: one per stage output, with its real prerequisites."""
        if not SAFE_PATH.fullmatch(str(self.config_path)):
            raise ParameterError(f"{self.config_path}: the pipeline file's path reaches a "
                                 "Makefile; give it a plain name (letters, digits, _ . - /)")
        self.write_command_files()
        target = f"pipeline-{self.config.name}"
        lines = [f"# Generated by: hp115id run {self.config_path} --makefile (do not edit)",
                 f".PHONY: {target}",
                 f"{target}: " + " ".join(str(s.out) for s in self.stages.values()), ""]
        for s in self.stages.values():
            prereqs = [str(p) for p in (*self.prerequisites(s), self.command_file(s))]
            lines.append(f"{s.out}: {deps} " + " ".join(prereqs))
            lines.append(f"\t{hp} run {self.config_path} --stage {s.name} --quiet")
            lines.append("")
        return "\n".join(lines)


def _reference_available() -> bool:
    return expand("${HP115ID_REFERENCE_DATA}").is_dir()


def _fill_args(args: dict[str, Any], values: dict[str, str], outs: dict[str, Path],
               where: str, after: list[str]) -> dict[str, Any]:
    """Placeholders filled in every string of a stage's arguments."""
    def fill(value: Any, key: str) -> Any:
        if isinstance(value, str):
            return _fill(value, values, outs, f"{where}.{key}", after)
        if isinstance(value, list):
            return [fill(v, key) for v in value]
        if isinstance(value, dict):
            return {k: fill(v, f"{key}.{k}") for k, v in value.items()}
        return value

    return {k: fill(v, k) for k, v in args.items()}


def _fill(text: str, values: dict[str, str], outs: dict[str, Path], where: str,
          after: list[str] | None = None) -> str:
    """Replace ``{key}`` and ``{stage.NAME}`` placeholders."""
    out, i = [], 0
    while i < len(text):
        j = text.find("{", i)
        if j < 0:
            out.append(text[i:])
            break
        k = text.find("}", j)
        if k < 0:
            raise ParameterError(f"{where}: unclosed '{{' in {text!r}")
        out.append(text[i:j])
        key = text[j + 1:k]
        if key.startswith("stage."):
            name = key[6:]
            if name not in outs:
                raise ParameterError(f"{where}: {{{key}}}: no stage {name!r}")
            out.append(str(outs[name]))
            if after is not None:
                after.append(name)
        elif key in values:
            out.append(values[key])
        else:
            raise ParameterError(f"{where}: unknown placeholder {{{key}}} (known: "
                                 f"{', '.join(sorted(values))}, stage.NAME)")
        i = k + 1
    return "".join(out)


#: Modules renamed since pipeline files began naming them in ``code`` (old -> new): the
#: HP 115's lateral modes became ``lateral_modes`` when ``hp115id.modes`` became the modes
#: of any model.
RENAMED = {"modes": "lateral_modes"}


def _code_files(names: Sequence[str], where: str) -> tuple[Path, ...]:
    files: list[Path] = []
    for name in (*CORE, *(names or ["."])):
        path = PACKAGE / RENAMED.get(name, name)
        if path.is_dir():
            files.extend(Path(os.path.relpath(p)) for p in sorted(path.rglob("*.py")))
        elif path.is_file() or path.with_suffix(".py").is_file():
            files.append(Path(os.path.relpath(path if path.is_file() else
                                              path.with_suffix(".py"))))
        else:
            raise ParameterError(f"{where}: {name!r} is neither a module nor a subpackage "
                                 "of hp115id")
    return tuple(dict.fromkeys(files))


def _topological(stages: dict[str, Stage]) -> list[str]:
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(name: str, path: tuple[str, ...]) -> None:
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            raise ParameterError("stages: a cycle " + " -> ".join((*path, name)))
        state[name] = 1
        for dep in stages[name].after:
            visit(dep, (*path, name))
        state[name] = 2
        order.append(name)

    for name in stages:
        visit(name, ())
    return order


def summary_lines(reports: Sequence[StageReport]) -> list[str]:
    """One line per stage: what happened, how long, where the output is."""
    width = max((len(r.name) for r in reports), default=0)
    lines = []
    for r in reports:
        where = f"  {r.out}" if r.out else ""
        extra = f"  {r.message}" if r.message else ""
        lines.append(f"{r.name:<{width}}  {r.status:<10} {r.seconds:7.1f} s{where}{extra}")
    return lines
