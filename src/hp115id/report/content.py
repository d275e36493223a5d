"""What a report contains, gathered from the files the pipeline's stages wrote.

Nothing here is typed in: every figure is the SVG/PNG a figure stage drew from saved results,
every table a stage's Markdown output, every headline number a value read from a stage's JSON
output, shown with the command that reproduces it (the stage's own command). Which stages,
captions and numbers is the ``[report]`` section of the pipeline file.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hp115id.errors import InputFileError, ParameterError

if TYPE_CHECKING:  # the pipeline layer calls the report, not the other way round
    from hp115id.pipeline import Pipeline


@dataclass(frozen=True)
class FigureItem:
    number: int
    stage: str
    caption: str
    paper: str
    svg: Path
    png: Path
    source: str  # the command that drew it


@dataclass(frozen=True)
class TableItem:
    number: int
    stage: str
    caption: str
    paper: str
    header: list[str]
    rows: list[list[str]]
    source: str


@dataclass(frozen=True)
class HeadlineItem:
    label: str
    value: str
    unit: str
    command: str


@dataclass
class Section:
    title: str
    text: str = ""
    figures: list[FigureItem] = field(default_factory=list)
    tables: list[TableItem] = field(default_factory=list)


@dataclass
class ReportContent:
    """Title, introduction, headline table and sections, in order."""

    title: str
    intro: str
    headline: list[HeadlineItem]
    sections: list[Section]
    pipeline: str
    config: str

    @property
    def figures(self) -> list[FigureItem]:
        return [f for s in self.sections for f in s.figures]

    @property
    def tables(self) -> list[TableItem]:
        return [t for s in self.sections for t in s.tables]


def lookup(data: Any, key: str, where: str) -> Any:
    """``a.b.0.c`` in nested dicts and lists."""
    value = data
    for part in key.split("."):
        try:
            value = value[int(part)] if isinstance(value, list) else value[part]
        except (KeyError, IndexError, ValueError, TypeError):
            raise ParameterError(f"{where}: no {key!r} in the stage output (stopped at "
                                 f"{part!r})") from None
    return value


def parse_markdown_table(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the first pipe table in a Markdown file."""
    if not path.is_file():
        raise InputFileError(f"{path}: not found (run the stage that writes it first)")
    lines = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()
             if ln.strip().startswith("|")]
    if len(lines) < 2:
        raise InputFileError(f"{path}: no Markdown table")

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip("|").split("|")]

    body = [cells(ln) for ln in lines[2:] if not re.fullmatch(r"\|[\s:|-]+\|", ln)]
    return cells(lines[0]), body


def gather(pipe: Pipeline) -> ReportContent:
    """Everything the report shows, from the stage outputs."""
    cfg = pipe.config.report
    if cfg is None:
        raise ParameterError(f"{pipe.config_path}: no [report] section")
    stages = pipe.stages

    def stage(name: str, where: str) -> Any:
        if name not in stages:
            raise ParameterError(f"{where}: no stage {name!r}")
        return stages[name]

    def reproduce(name: str) -> str:  # the command that remakes a stage's output
        return f"hp115id run {pipe.config_path} --stage {name} --force"

    sections = {title: Section(title, text) for title, text in cfg.sections.items()}
    for i, fig in enumerate(cfg.figures, start=1):
        s = stage(fig.stage, f"report.figures[{i - 1}].stage")
        svg, png = s.out.with_suffix(".svg"), s.out.with_suffix(".png")
        for path in (svg, png):
            if not path.is_file():
                raise InputFileError(f"{path}: not found (run stage {s.name} first)")
        sections.setdefault(fig.section, Section(fig.section)).figures.append(
            FigureItem(i, s.name, fig.caption, fig.paper, svg, png, reproduce(s.name)))
    for i, tab in enumerate(cfg.tables, start=1):
        s = stage(tab.stage, f"report.tables[{i - 1}].stage")
        header, rows = parse_markdown_table(s.out.with_suffix(".md"))
        sections.setdefault(tab.section, Section(tab.section)).tables.append(
            TableItem(i, s.name, tab.caption, tab.paper, header, rows, reproduce(s.name)))
    headline = []
    for i, num in enumerate(cfg.headline):
        where = f"report.headline[{i}]"
        s = stage(num.stage, f"{where}.stage")
        source = s.out if s.out.suffix == ".json" else s.out.with_suffix(".json")
        value = lookup(_read_json(source, s.name), num.key, where)
        if not isinstance(value, int | float):
            raise ParameterError(f"{where}: {num.key!r} is not a number ({value!r})")
        scaled = value * num.scale if num.scale != 1.0 else value
        try:
            text = num.format.format(scaled)
        except (ValueError, IndexError, KeyError) as exc:
            raise ParameterError(f"{where}.format: {num.format!r} cannot format {scaled!r} "
                                 f"({exc})") from None
        headline.append(HeadlineItem(num.label, text, num.unit, reproduce(s.name)))
    return ReportContent(cfg.title, cfg.intro, headline, list(sections.values()),
                         pipe.config.name, str(pipe.config_path))


def _read_json(path: Path, stage: str) -> Any:
    if not path.is_file():
        raise InputFileError(f"{path}: not found (run stage {stage} first)")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}, line {exc.lineno}: not JSON ({exc.msg})") from None


def headline_markdown(content: ReportContent) -> str:
    """The headline table as Markdown (the README shows it)."""
    lines = ["| quantity | value | reproduce with |", "| --- | --- | --- |"]
    for h in content.headline:
        lines.append(f"| {h.label} | {f'{h.value} {h.unit}'.strip()} | `{h.command}` |")
    return "\n".join(lines) + "\n"
