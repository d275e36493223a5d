"""The pipeline's stages: what ``hp115id run`` executes and what the Makefile is made of.

A pipeline file lists its stages (``[stages.NAME]``): the hp115id command that makes it, its
output file, the files it reads and the parts of the package its result depends on::

    [stages.sweep_flight_approx]
    run = "sweep --aircraft {aircraft} --variant flight ... --method approx --out {out}"
    out = "{proc}/limitcycle/sweep_flight_approx.csv"
    needs = ["{aircraft}"]
    code = ["limitcycle"]

Placeholders: ``{aircraft}`` (the pipeline's model file), ``{proc}``
(``data/processed/<pipeline>``), ``{raw}``, ``{reports}``, ``{out}`` (this stage's output),
``{config}`` (the pipeline file), ``{reference}`` (``HP115ID_REFERENCE_DATA``) and
``{stage.NAME}`` (another stage's output: a dependency).
``code`` names modules or subpackages of ``src/hp115id``; the core (model, dynamics, CLI,
I/O, configuration) is always included.

A stage is out of date when its output is missing, when anything it reads or depends on is
newer (the pipeline file too, for a command that reads it through ``{config}``), or when its
command changed (``{proc}/stages/NAME.cmd`` holds the command it last ran with).
``hp115id run CONFIG`` runs the out-of-date stages in order, each in this process through the
same command-line code, and writes ``{proc}/stages/NAME.json`` (command, seconds, outputs
with their sha256). ``hp115id run CONFIG --makefile`` prints the same graph as Make rules, which
the Makefile includes: ``make all`` after a change re-runs only what depends on it.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hp115id.errors import HP115Error, ParameterError
from hp115id.io import write_json_atomic, write_text_atomic
from hp115id.pipeline_config import PipelineConfig, expand

PACKAGE = Path(__file__).resolve().parent
CORE = ("__init__.py", "__main__.py", "aircraft.py", "dynamics.py", "cli.py", "io.py",
        "errors.py", "config_files.py", "pipeline_config.py")


@dataclass(frozen=True)
class Stage:
    """One resolved stage."""

    name: str
    argv: tuple[str, ...]
    out: Path
    needs: tuple[Path, ...]
    code: tuple[Path, ...]
    after: tuple[str, ...]
    reference: bool = False
    reads_config: bool = False

    @property
    def command(self) -> str:
        return "hp115id " + shlex.join(self.argv)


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

    @property
    def proc(self) -> Path:
        return Path("data/processed") / self.config.name

    @classmethod
    def load(cls, path: Path) -> Pipeline:
        cfg = PipelineConfig.from_toml(path)
        pipe = cls(cfg, Path(path))
        pipe.stages = pipe._resolve()
        return pipe

    # ---------------------------------------------------------------- resolution
    def _values(self) -> dict[str, str]:
        return {"aircraft": str(expand(self.config.aircraft)) if self.config.aircraft else "",
                "proc": str(self.proc), "raw": "data/raw", "reports": "reports",
                "config": str(self.config_path),
                "reference": str(expand("${HP115ID_REFERENCE_DATA}"))}

    def _resolve(self) -> dict[str, Stage]:
        values = self._values()
        outs = {name: Path(_fill(s.out, values, {}, f"stages.{name}.out"))
                for name, s in self.config.stages.items()}
        resolved: dict[str, Stage] = {}
        for name, spec in self.config.stages.items():
            after: list[str] = []
            local = {**values, "out": str(outs[name])}
            run = _fill(spec.run, local, outs, f"stages.{name}.run", after)
            needs = [Path(_fill(n, local, outs, f"stages.{name}.needs", after))
                     for n in spec.needs]
            code = _code_files(spec.code, f"stages.{name}.code")
            try:
                argv = tuple(shlex.split(run))
            except ValueError as exc:
                raise ParameterError(f"stages.{name}.run: {exc}") from None
            inputs = [*needs, *(outs[a] for a in after)]
            resolved[name] = Stage(name, argv, outs[name], tuple(dict.fromkeys(inputs)),
                                   code, tuple(dict.fromkeys(after)),
                                   spec.needs_reference_data, "{config}" in spec.run)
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

    def out_of_date(self, stage: Stage) -> bool:
        if not stage.out.exists():
            return True
        cmd = self.command_file(stage)
        if not cmd.is_file() or cmd.read_text(encoding="utf-8") != stage.command + "\n":
            return True
        built = stage.out.stat().st_mtime
        for path in self.prerequisites(stage):
            if path.exists() and path.stat().st_mtime > built:
                return True
        return False

    def prerequisites(self, stage: Stage) -> tuple[Path, ...]:
        """What a stage's output depends on: the files it reads, its code, and the pipeline
        file itself when its command reads it (``{config}``)."""
        return (*stage.needs, *stage.code, *((self.config_path,) if stage.reads_config else ()))

    # ---------------------------------------------------------------- running
    def run(self, only: Sequence[str] = (), force: bool = False, quiet: bool = False
            ) -> list[StageReport]:
        """Run the out-of-date stages (or ``only`` those, with ``force`` regardless)."""
        unknown = [n for n in only if n not in self.stages]
        if unknown:
            raise ParameterError(f"{self.config_path}: no stage {unknown} (stages: "
                                 f"{', '.join(self.stages)})")
        self.write_command_files()
        reports = []
        for stage in self.stages.values():
            if only and stage.name not in only:
                continue
            if stage.reference and not _reference_available():
                reports.append(StageReport(stage.name, "skipped", message="reference data "
                                           "not found (set HP115ID_REFERENCE_DATA)"))
                continue
            if not force and not self.out_of_date(stage):
                reports.append(StageReport(stage.name, "up to date", out=stage.out))
                continue
            reports.append(self._run_one(stage, quiet))
            if reports[-1].status == "failed":
                break
        return reports

    def _run_one(self, stage: Stage, quiet: bool) -> StageReport:
        from hp115id.cli import invoke

        stage.out.parent.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        argv = [*stage.argv, "--quiet"] if quiet and _takes_quiet(stage.argv) else \
            list(stage.argv)
        try:
            invoke(argv)
        except HP115Error as exc:
            return StageReport(stage.name, "failed", time.perf_counter() - start,
                               message=str(exc))
        seconds = time.perf_counter() - start
        outputs = sorted(p for p in stage.out.parent.glob(stage.out.stem + ".*")
                         if p.is_file() and p.suffix in (stage.out.suffix, ".svg", ".png",
                                                         ".csv", ".md", ".json", ".pdf",
                                                         ".html"))
        write_json_atomic(self.proc / "stages" / f"{stage.name}.json", {
            "stage": stage.name, "command": stage.command, "seconds": round(seconds, 3),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "outputs": [{"path": str(p), "bytes": p.stat().st_size,
                         "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
                        for p in outputs]})
        return StageReport(stage.name, "ran", seconds, stage.out)

    def last_runs(self) -> list[StageReport]:
        """Each stage's last run, from its ``stages/NAME.json`` (for the end-of-make
        summary)."""
        import json

        reports = []
        for stage in self.stages.values():
            record = self.proc / "stages" / f"{stage.name}.json"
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
        self.write_command_files()
        target = f"pipeline-{self.config.name}"
        lines = [f"# Generated by: hp115id run {self.config_path} --makefile (do not edit)",
                 f".PHONY: {target}",
                 f"{target}: " + " ".join(str(s.out) for s in self.stages.values()), ""]
        for s in self.stages.values():
            prereqs = [str(p) for p in (*self.prerequisites(s), self.command_file(s))]
            lines.append(f"{s.out}: {deps} " + " ".join(prereqs))
            lines.append(f"\t{hp} run {self.config_path} --stage {s.name} --force --quiet")
            lines.append("")
        return "\n".join(lines)


def _reference_available() -> bool:
    return expand("${HP115ID_REFERENCE_DATA}").is_dir()


def _takes_quiet(argv: Sequence[str]) -> bool:
    from hp115id.cli import command_options

    return bool(argv) and "--quiet" in command_options(argv[0]) and "--quiet" not in argv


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


def _code_files(names: Sequence[str], where: str) -> tuple[Path, ...]:
    root = Path(os.path.relpath(PACKAGE))
    files = [root / c for c in CORE]
    for name in names or ["."]:
        path = PACKAGE / name
        if path.is_dir():
            files.extend(Path(os.path.relpath(p)) for p in sorted(path.rglob("*.py")))
        elif path.with_suffix(".py").is_file():
            files.append(Path(os.path.relpath(path.with_suffix(".py"))))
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
