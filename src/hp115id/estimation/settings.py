"""What an estimation needs besides its records: the method settings of ``[estimate.*]``,
the records' files and flight conditions, the state-space models, validated with pydantic.

:class:`EstimationSetup` is the part of a pipeline file that the estimation layer reads; the
pipeline file (:class:`hp115id.pipeline.config.PipelineConfig`) extends it with stages and the
report. ``hp115id.estimate`` builds one in memory.
"""

from __future__ import annotations

import os
import typing
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, PrivateAttr, create_model, model_validator

from hp115id.config_files import StrictModel
from hp115id.errors import ParameterError
from hp115id.estimation.methods import REGISTRY
from hp115id.estimation.model_spec import ModelSection, StateSpaceSpec
from hp115id.model.spec import NonlinearModelSpec

DEFAULT_REFERENCE = "../shared/reference-data"


class _Strict(StrictModel):
    pass


class RecordConfig(_Strict):
    """One input record: its raw file, how to read it, and its flight condition; with
    ``highpass_hz`` the ``highpass`` channels band-limited as a frequency-domain method sees
    them (:func:`hp115id.records.bandlimit.highpass`)."""

    src: str
    format: str = "auto"
    preset: str | None = None
    map: dict[str, str] = Field(default_factory=dict)
    units: dict[str, str] = Field(default_factory=dict)
    needs_reference_data: bool = False
    alpha_deg: float | None = None
    variant: str = "flight"
    #: zero-phase high-pass of ``highpass`` channels (the model's signals) at this cut-off
    highpass_hz: float | None = Field(default=None, gt=0)
    highpass: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _highpass_channels(self) -> RecordConfig:
        if self.highpass_hz is not None and not self.highpass:
            raise ValueError("highpass_hz needs highpass = [the channels to filter] (the "
                             "model's inputs and outputs, not its flight condition)")
        return self


def _estimate_config() -> type[BaseModel]:
    """``[estimate]``: one optional section per method of the registry."""
    fields: dict[str, Any] = {}
    for method in REGISTRY.values():
        for name, section in {method.name: method.section, **method.more_sections}.items():
            fields[name] = (section | None, None)
    return create_model("EstimateConfig", __base__=_Strict,
                        __doc__="The ``[estimate.METHOD]`` sections, one per method.",
                        **fields)


EstimateConfig = _estimate_config()


DerivativeMethod = Literal["ee", "oe", "ekf", "timevector", "ftr", "fdoe", "rls", "rftr", "ukf"]
#: the methods the derivatives-over-alpha study runs on every record (a subset of METHODS)
DERIVATIVE_METHODS: tuple[DerivativeMethod, ...] = typing.get_args(DerivativeMethod)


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

    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
                      description="a plain identifier: it names data/processed/<name>")
    aircraft: str | None = None
    records: dict[str, RecordConfig] = Field(default_factory=dict)
    models: dict[str, ModelSection] = Field(default_factory=dict)
    estimate: EstimateConfig = Field(default_factory=EstimateConfig)  # type: ignore[valid-type]
    derivatives: DerivativesConfig | None = None
    _in_memory: dict[str, Any] = PrivateAttr(default_factory=dict)
    _read: dict[str, Any] = PrivateAttr(default_factory=dict)
    _models_in_memory: dict[str, Any] = PrivateAttr(default_factory=dict)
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
        if path.is_absolute():  # shown from the working folder when near it
            relative = Path(os.path.relpath(path))
            if relative.parts[:2].count("..") <= 1:
                return relative
        return path

    def with_records(self, loaded: dict[str, Any]) -> EstimationSetup:
        """Attach records already read (name -> :class:`TimeHistory`); returns ``self``."""
        self._in_memory.update(loaded)
        return self

    def record_in_memory(self, name: str) -> Any:
        """The record attached by :meth:`with_records` or read before (:meth:`remember`), or
        ``None``."""
        return self._in_memory.get(name, self._read.get(name))

    def remember(self, name: str, record: Any) -> Any:
        """Keep a record read from its file, so the methods that run on it (one estimate
        starting from another, the eigenvalues at the estimates) read it once; returns it."""
        self._read[name] = record
        return record

    def with_model(self, name: str, model: Any) -> EstimationSetup:
        """Attach a model built in Python (an :class:`hp115id.Model`) under ``name``;
        returns ``self``."""
        self._models_in_memory[name] = model
        return self

    def has_model(self, name: str) -> bool:
        """Whether a model of that name is under ``[models]`` or attached."""
        return name in self.models or name in self._models_in_memory

    def model_spec(self, model: StateSpaceSpec | NonlinearModelSpec | str, where: str
                   ) -> Any:
        """A model given inline or by its name under ``[models]`` (or attached with
        :meth:`with_model`): a linear :class:`StateSpaceSpec`, a nonlinear section or an
        :class:`hp115id.Model`."""
        if isinstance(model, StateSpaceSpec | NonlinearModelSpec):
            return model
        if model in self._models_in_memory:
            return self._models_in_memory[model]
        if model not in self.models:
            from hp115id.model.expressions import nearest

            raise ParameterError(f"{where}: no model {model!r} under [models]"
                                 + nearest(model, self.models)
                                 + f" (models: {sorted(self.models)})")
        return self.models[model]

    def linear_model_spec(self, model: StateSpaceSpec | str, where: str, method: str
                          ) -> StateSpaceSpec:
        """:meth:`model_spec` for a method that takes linear models only: a nonlinear one is
        an error naming the methods that take it."""
        found = self.model_spec(model, where)
        if not isinstance(found, StateSpaceSpec):
            name = model if isinstance(model, str) else "the inline model"
            raise ParameterError(f"{where}: {name} is a nonlinear model (its equations are "
                                 f"expressions); {method} takes linear models (coefficient "
                                 "tables). Output error (oe), filter error (fem), the EKF and "
                                 "the UKF take nonlinear models")
        return found


def expand(path: str) -> Path:
    """Expand ``${HP115ID_REFERENCE_DATA}`` (an absolute path: the variable, or
    ``../shared/reference-data`` from the working folder) and return the path."""
    reference = os.path.abspath(os.environ.get("HP115ID_REFERENCE_DATA", DEFAULT_REFERENCE))
    return Path(path.replace("${HP115ID_REFERENCE_DATA}", reference))
