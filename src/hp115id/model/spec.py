"""The ``[models.NAME]`` section of a nonlinear model, as a pipeline file writes it (validated
with pydantic; no numerical imports, so reading a pipeline file stays quick).
:class:`hp115id.model.Model` compiles it.

A section whose ``equations`` values are strings (expressions) is a nonlinear model; one whose
``equations`` are tables of coefficients is a linear one
(:class:`hp115id.estimation.model_spec.StateSpaceSpec`). :func:`is_nonlinear_section` tells
them apart before validation, so that each kind's own errors are reported.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, Strict

from hp115id.config_files import Number, StrictModel

Value = float | str


class NonlinearModelSpec(StrictModel):
    """A model written as its equations.

    Attributes
    ----------
    states : list of str
        State names, in order (none for a model of outputs only).
    inputs : list of str
        Record channels the equations read.
    constants : dict
        Name -> number or expression of earlier constants and ``first(CHANNEL)`` /
        ``mean(CHANNEL)`` of the record (evaluated for each record). ``pi`` and ``g0``
        (9.80665 m/s^2) are predefined and may be redefined.
    define : dict
        Name -> expression, in order: each may use the states, inputs, constants,
        parameters and the defines before it.
    equations : dict
        State -> expression of its time derivative.
    outputs : dict
        Record channel -> expression of what the model says it measures.
    initial : dict
        State -> its value at each record's first sample: a number or an expression of
        constants and ``first(CHANNEL)`` / ``mean(CHANNEL)``; default 0 (or the estimated
        ``<state>0``).
    start : dict
        Start values of parameters by name (default 0).
    perturbation : {"none", "first"}
        ``"first"`` takes every input and output channel as its change from the first sample
        (SIDPAC's convention, as the linear models' default); ``"none"`` (the default here)
        the channels as recorded.
    hold : {"linear", "zoh"}
        Inputs between samples: linear (classical RK4 with the inputs averaged at the half
        step, as FVSysID's ``ruku4``) or held.
    substeps : int
        RK4 steps per sample interval.
    """

    states: list[str] = Field(default_factory=list)
    inputs: list[str] = Field(default_factory=list)
    constants: dict[str, Value] = Field(default_factory=dict)
    define: dict[str, Value] = Field(default_factory=dict)
    equations: dict[str, Value] = Field(default_factory=dict)
    outputs: dict[str, Value] = Field(min_length=1)
    initial: dict[str, Value] = Field(default_factory=dict)
    start: dict[str, Number] = Field(default_factory=dict)
    perturbation: Literal["none", "first"] = "none"
    hold: Literal["linear", "zoh"] = "linear"
    substeps: Annotated[int, Strict()] = Field(1, ge=1, le=1000)


def is_nonlinear_section(raw: Any) -> bool:
    """Whether a raw ``[models.NAME]`` table is a nonlinear model: its ``equations`` are
    expressions (strings or numbers) or absent, not tables of coefficients."""
    if isinstance(raw, NonlinearModelSpec):
        return True
    if not isinstance(raw, dict):
        return False
    equations = raw.get("equations")
    if equations is None or equations == {}:
        return "outputs" in raw and all(not isinstance(v, dict)
                                        for v in dict(raw["outputs"]).values())
    if not isinstance(equations, dict):
        return False
    return any(not isinstance(v, dict) for v in equations.values())
