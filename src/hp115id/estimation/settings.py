"""What an estimation needs besides its records: the method settings of ``[estimate.*]``,
the records' files and flight conditions, the state-space models, validated with pydantic.

:class:`EstimationSetup` is the part of a pipeline file that the estimation layer reads; the
pipeline file (:class:`hp115id.pipeline.config.PipelineConfig`) extends it with stages and the
report. ``hp115id.estimate`` builds one in memory.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

from hp115id.errors import ParameterError
from hp115id.estimation.model_spec import StateSpaceSpec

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
    """Equation error: which record, and per output the parameter -> regressor map
    (``models``), or ``model = "paper"`` for the HP 115 records (state derivatives by
    smoothed differentiation, the paper's derivative names). ``selection`` chooses the
    regressors of each output among ``candidates`` (stepwise or orthogonal functions)."""

    record: str
    model: Literal["coefficients", "paper"] = "coefficients"
    models: dict[str, dict[str, str]] = Field(default_factory=dict)
    derivative_window_s: float = Field(1.0, gt=0)
    selection: Literal["stepwise", "orthogonal"] | None = None
    candidates: dict[str, dict[str, str]] = Field(default_factory=dict)
    f_in: float = Field(4.0, gt=0)
    f_out: float = Field(4.0, gt=0)


class OutputErrorConfig(_Strict):
    """Output error: on the paper's model (no ``model``) or on a state-space ``model``
    (:class:`StateSpaceSpec`); free parameters, start values and bounds by name; further
    ``records`` fitted at once; ``predict`` records with only ``per_record`` parameters
    re-estimated; ``start_from = "ee"`` starts from the equation-error estimates."""

    record: str
    records: list[str] = Field(default_factory=list)
    predict: list[str] = Field(default_factory=list)
    free: list[str] = Field(default_factory=list)
    per_record: list[str] = Field(default_factory=list)
    start: dict[str, float] = Field(default_factory=dict)
    start_from: Literal["ee"] | None = None
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict)
    hold: Literal["linear", "zoh"] = "linear"
    noise_rule: Literal["full", "sidpac"] = "full"
    compare_noise_rules: bool = False
    max_iter: int = Field(50, ge=1)
    t_start: float | None = None
    t_end: float | None = None
    model: StateSpaceSpec | str | None = None


class ExtendedKalmanConfig(_Strict):
    """EKF: a state-space ``model`` (a spec or the name of one under ``[models]``; without
    it, the paper's model at the record's alpha, ``linear`` or not, with the Dryden gust
    states when ``gust_length_m`` is given), parameters started from another method's
    estimates or ``start``, process noise by state (a density, or ``"fem"`` for the
    filter-error estimates), measurement sd by output (default from the record's second
    differences, or ``"oe"``: output error's residual sd, honest where model error dominates
    the residuals as on real flight data)."""

    record: str
    model: StateSpaceSpec | str | None = None
    linear: bool = False
    gust_length_m: float | None = Field(None, gt=0)
    free: list[str] = Field(default_factory=list)
    start: dict[str, float] = Field(default_factory=dict)
    start_from: Literal["ee", "oe", "fem"] | None = None
    start_sd: dict[str, float] = Field(default_factory=dict)
    measurement_sd: dict[str, float] | Literal["oe"] = Field(default_factory=dict)
    process_noise: dict[str, float] | Literal["fem"] = Field(default_factory=dict)
    hold: Literal["linear", "zoh"] = "linear"
    smooth: bool = False


class FilterErrorConfig(_Strict):
    """Filter error: a linear state-space model (without ``model``: the paper's, linear,
    optionally with the Dryden gust states of ``gust_length_m``), the states with process
    noise."""

    record: str
    model: StateSpaceSpec | str | None = None
    linear: bool = True
    gust_length_m: float | None = Field(None, gt=0)
    free: list[str] = Field(default_factory=list)
    process_noise: list[str] = Field(default_factory=list)
    start: dict[str, float] = Field(default_factory=dict)
    start_from: Literal["ee", "oe"] | None = None
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict)
    measurement_sd: dict[str, float] = Field(default_factory=dict)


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
    ekf: ExtendedKalmanConfig | None = None
    fem: FilterErrorConfig | None = None


DerivativeMethod = Literal["ee", "oe", "ekf", "timevector"]
DERIVATIVE_METHODS: tuple[DerivativeMethod, ...] = ("ee", "oe", "ekf", "timevector")


class DerivativesConfig(_Strict):
    """Derivatives against alpha from every method
    (:mod:`hp115id.estimation.derivatives_over_alpha`)."""

    records: list[str] = Field(min_length=1)
    methods: list[DerivativeMethod] = Field(
        default_factory=lambda: list(DERIVATIVE_METHODS))
    t_start: float = 8.0


class EstimationSetup(_Strict):
    """Records, models and method settings: what :func:`run_estimate` reads.

    Records may also be given in memory (:meth:`with_records`), as ``hp115id.estimate`` does.
    """

    name: str
    aircraft: str | None = None
    records: dict[str, RecordConfig] = Field(default_factory=dict)
    models: dict[str, StateSpaceSpec] = Field(default_factory=dict)
    estimate: EstimateConfig = Field(default_factory=EstimateConfig)
    derivatives: DerivativesConfig | None = None
    _in_memory: dict[str, Any] = PrivateAttr(default_factory=dict)
    _base: Path = PrivateAttr(default_factory=lambda: Path("."))

    def relative_to_file(self, path: str | Path) -> EstimationSetup:
        """Resolve this setup's relative paths against the folder of ``path`` (the file it
        was read from); returns ``self``."""
        self._base = Path(path).parent
        return self

    def resolve(self, value: str) -> Path:
        """A path written in the file: ``${HP115ID_REFERENCE_DATA}`` expanded, a relative
        path taken against the file's folder (normalised, so ``pipelines/../data/x`` is
        ``data/x``)."""
        path = Path(os.path.normpath(self._base / expand(value)))
        here = Path.cwd()
        if path.is_absolute() and path.is_relative_to(here):
            return path.relative_to(here) if path != here else Path(".")
        return path

    def with_records(self, loaded: dict[str, Any]) -> EstimationSetup:
        """Attach records already read (name -> :class:`TimeHistory`); returns ``self``."""
        self._in_memory.update(loaded)
        return self

    def record_in_memory(self, name: str) -> Any:
        """The record attached by :meth:`with_records`, or ``None``."""
        return self._in_memory.get(name)

    def model_spec(self, model: StateSpaceSpec | str, where: str) -> StateSpaceSpec:
        """A model given inline or by its name under ``[models]``."""
        if isinstance(model, StateSpaceSpec):
            return model
        if model not in self.models:
            raise ParameterError(f"{where}: no model {model!r} under [models] "
                                 f"(models: {sorted(self.models)})")
        return self.models[model]


def expand(path: str) -> Path:
    """Expand ``${HP115ID_REFERENCE_DATA}`` (an absolute path: the variable, or
    ``../shared/reference-data`` from the working folder) and return the path."""
    reference = os.path.abspath(os.environ.get("HP115ID_REFERENCE_DATA", DEFAULT_REFERENCE))
    return Path(path.replace("${HP115ID_REFERENCE_DATA}", reference))
