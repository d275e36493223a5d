"""Pipeline files (``pipelines/*.toml``), validated with pydantic.

A mistake is reported with the key's path, e.g.
``pipelines/x.toml: estimate.ee.models.Cl: Input should be a valid dictionary``.
``${HP115ID_REFERENCE_DATA}`` in a path expands to that variable (default
``../shared/reference-data``). The records, models and ``[estimate.*]`` settings are the
estimation layer's (:mod:`hp115id.estimation.settings`); this module adds the uncertainty
study, the stages and the report.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field

from hp115id.config_files import StrictModel, read_toml, validate
from hp115id.estimation.settings import (
    DEFAULT_REFERENCE,
    EstimationSetup,
    expand,
)

__all__ = ["DEFAULT_REFERENCE", "PipelineConfig", "expand"]


class _Strict(StrictModel):
    pass


class UncertaintySource(_Strict):
    """One block of the joint covariance: an ``estimate`` result or a ``fit`` file (the fit
    nearest ``alpha_deg``), and which of its parameters are uncertain."""

    estimate: str | None = None
    fit: str | None = None
    parameters: list[str] = Field(min_length=1)
    use: Literal["corrected", "conventional"] = "corrected"
    alpha_deg: float | None = None


class UncertaintyConfig(_Strict):
    """Uncertainty propagation to the limit cycle (see :mod:`hp115id.uncertainty`)."""

    variant: str = "flight"
    alpha_deg_from: float = 18.0
    alpha_deg_to: float = 32.0
    points: int = Field(57, ge=2)
    exact_alpha_deg: list[float] = Field(default_factory=lambda: [21.0, 25.0])
    seed: int = 0
    draws: int = Field(2000, ge=2)
    exact_draws: int = Field(200, ge=2)
    sources: list[UncertaintySource] = Field(min_length=1)


class StageConfig(_Strict):
    """One stage (:mod:`hp115id.pipeline`): the task that makes it and its arguments, its
    output, the files it reads, the package parts its result depends on."""

    task: str
    args: dict[str, Any] = Field(default_factory=dict)
    out: str
    needs: list[str] = Field(default_factory=list)
    code: list[str] = Field(default_factory=list)
    needs_reference_data: bool = False


class ReportFigure(_Strict):
    """A figure of the report: a stage whose output has an SVG beside it."""

    stage: str
    caption: str
    paper: str = "not in the paper"
    section: str = ""


class ReportTable(_Strict):
    """A table of the report: a stage's Markdown output."""

    stage: str
    caption: str
    paper: str = "not in the paper"
    section: str = ""


class ReportNumber(_Strict):
    """A headline number: a value read from a stage's JSON output (its ``out``, or the
    JSON beside it) at ``key`` (dots for nesting, integers index lists), times ``scale``,
    formatted with ``format``."""

    label: str
    stage: str
    key: str
    format: str = "{:.3g}"
    scale: float = 1.0
    unit: str = ""


class ReportConfig(_Strict):
    """The report: title, output files, prose sections, figures, tables, headline numbers."""

    title: str
    html: str
    pdf: str
    intro: str = ""
    sections: dict[str, str] = Field(default_factory=dict)
    figures: list[ReportFigure] = Field(default_factory=list)
    tables: list[ReportTable] = Field(default_factory=list)
    headline: list[ReportNumber] = Field(default_factory=list)


class PipelineConfig(EstimationSetup):
    """A whole pipeline file. Its relative paths resolve against the file's own folder;
    ``project`` (default: that folder) is where ``{raw}`` (``data/raw``), ``{proc}``
    (``data/processed/<name>``) and ``{reports}`` (``reports``) are."""

    project: str = "."
    reference: dict[str, str] = Field(default_factory=dict)
    uncertainty: UncertaintyConfig | None = None
    stages: dict[str, StageConfig] = Field(default_factory=dict)
    report: ReportConfig | None = None

    @classmethod
    def from_toml(cls, path: str | Path) -> PipelineConfig:
        cfg = validate(cls, read_toml(path, "pipeline"), path)
        cfg.relative_to_file(path)
        return cfg
