"""The model section of a pipeline file (validated with pydantic; no numerical imports, so
reading a pipeline file stays quick). :mod:`hp115id.estimation.state_space` compiles it."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hp115id.config_files import StrictModel

Combination = dict[str, float | str]


class StateSpaceSpec(StrictModel):
    """The model section of a pipeline file (see the module docstring)."""


    states: list[str]
    inputs: list[str] = Field(default_factory=list)
    constants: dict[str, float | str] = Field(default_factory=dict)
    terms: dict[str, Combination] = Field(default_factory=dict)
    equations: dict[str, Combination]
    outputs: dict[str, Combination]
    start: dict[str, float] = Field(default_factory=dict)
    perturbation: Literal["first", "none"] = "first"
