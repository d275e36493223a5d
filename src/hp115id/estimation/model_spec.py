"""The model sections of a pipeline file (validated with pydantic; no numerical imports, so
reading a pipeline file stays quick): a linear model of coefficient tables
(:class:`StateSpaceSpec`, compiled by :mod:`hp115id.estimation.state_space`) or a nonlinear
one written as its equations (:class:`~hp115id.model.spec.NonlinearModelSpec`, compiled by
:class:`hp115id.Model`). :data:`ModelSection` is either, told apart by what ``equations``
holds (tables or expressions)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag

from hp115id.config_files import LINEAR_TAG, NONLINEAR_TAG, Number, StrictModel
from hp115id.model.spec import NonlinearModelSpec, is_nonlinear_section

Combination = dict[str, float | str]


class StateSpaceSpec(StrictModel):
    """A linear model section of a pipeline file (see the module docstring)."""

    states: list[str]
    inputs: list[str] = Field(default_factory=list)
    constants: dict[str, float | str] = Field(default_factory=dict)
    terms: dict[str, Combination] = Field(default_factory=dict)
    equations: dict[str, Combination]
    outputs: dict[str, Combination]
    start: dict[str, Number] = Field(default_factory=dict)
    perturbation: Literal["first", "none"] = "first"


def _model_kind(value: Any) -> str:
    return NONLINEAR_TAG if is_nonlinear_section(value) else LINEAR_TAG


#: A ``[models.NAME]`` section of either kind (the tags are left out of error locations by
#: :func:`hp115id.config_files.validate`).
ModelSection = Annotated[Annotated[StateSpaceSpec, Tag(LINEAR_TAG)]
                         | Annotated[NonlinearModelSpec, Tag(NONLINEAR_TAG)],
                         Discriminator(_model_kind)]
