"""Pipeline configurations (``pipelines/*.toml``), validated with pydantic.

A mistake is reported with the key's path, e.g.
``pipelines/x.toml: estimate.ee.models.Cl: Input should be a valid dictionary``.
``${HP115ID_REFERENCE_DATA}`` in a path expands to that variable (default
``../shared/reference-data``); relative paths are relative to the repository root (the folder
``make`` runs in).
"""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from hp115id.config_files import read_toml, validate

DEFAULT_REFERENCE = "../shared/reference-data"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RecordConfig(_Strict):
    """One input record: its raw file, how to read it, and its flight condition."""

    src: str
    format: str = "auto"
    map: dict[str, str] = Field(default_factory=dict)
    units: dict[str, str] = Field(default_factory=dict)
    needs_reference_data: bool = False
    alpha_deg: float | None = None
    variant: str = "flight"


class EquationErrorConfig(_Strict):
    """Equation error: which record, and per output the parameter -> regressor map."""

    record: str
    models: dict[str, dict[str, str]]


class OutputErrorConfig(_Strict):
    """Output error on the paper's model: free parameters, start values, bounds by name."""

    record: str
    free: list[str]
    start: dict[str, float] = Field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict)
    hold: str = "linear"
    t_start: float | None = None
    t_end: float | None = None


class TimeVectorConfig(_Strict):
    """Time-vector method on a free oscillation (from ``t_start``), weak derivatives assumed
    from the model unless given, with their standard deviations."""

    record: str
    t_start: float | None = None
    t_end: float | None = None
    assumed: dict[str, float] = Field(default_factory=dict)
    assumed_sd: dict[str, float] = Field(default_factory=dict)


class DescribingFunctionConfig(_Strict):
    """Time-vector method window by window on a growing record, then n_eq(A) fitted."""

    record: str
    t_start: float = 0.0
    t_end: float | None = None
    window_s: float = 12.0
    step_s: float = 10.0
    degree: int = 3


class EstimateConfig(_Strict):
    ee: EquationErrorConfig | None = None
    oe: OutputErrorConfig | None = None
    timevector: TimeVectorConfig | None = None
    describing_function: DescribingFunctionConfig | None = None


class PipelineConfig(_Strict):
    """A whole pipeline file."""

    name: str
    aircraft: str | None = None
    records: dict[str, RecordConfig] = Field(default_factory=dict)
    estimate: EstimateConfig = Field(default_factory=EstimateConfig)
    reference: dict[str, str] = Field(default_factory=dict)

    @classmethod
    def from_toml(cls, path: str | Path) -> PipelineConfig:
        return validate(cls, read_toml(path, "pipeline"), path)


def expand(path: str) -> Path:
    """Expand ``${HP115ID_REFERENCE_DATA}`` and return the path."""
    reference = os.environ.get("HP115ID_REFERENCE_DATA", DEFAULT_REFERENCE)
    return Path(path.replace("${HP115ID_REFERENCE_DATA}", reference))
