"""Run an estimation method as a pipeline configuration describes it."""

from __future__ import annotations

from hp115id.errors import InputFileError, ParameterError
from hp115id.estimation.equation_error import EquationError
from hp115id.estimation.result import EstimationResult
from hp115id.pipeline_config import PipelineConfig, expand
from hp115id.records.ingest import IngestOptions, ingest_time_history
from hp115id.records.timehistory import TimeHistory


def load_record(cfg: PipelineConfig, name: str) -> TimeHistory:
    """Ingest a configured record; a clear error when reference data are absent."""
    if name not in cfg.records:
        raise ParameterError(f"record {name!r} is not in pipeline {cfg.name!r} "
                             f"(records: {sorted(cfg.records)})")
    rec = cfg.records[name]
    path = expand(rec.src)
    if rec.needs_reference_data and not path.is_file():
        raise InputFileError(f"{path}: reference data not found; set HP115ID_REFERENCE_DATA "
                             "to the folder that holds them (see README, Reference data)")
    return ingest_time_history(path, IngestOptions(format=rec.format, mapping=rec.map,
                                                   units=rec.units))


def run_estimate(cfg: PipelineConfig, method: str, record: str | None = None
                 ) -> EstimationResult:
    """The configured method on the configured (or named) record."""
    if method == "ee":
        if cfg.estimate.ee is None:
            raise ParameterError(f"pipeline {cfg.name!r} has no [estimate.ee] section")
        th = load_record(cfg, record or cfg.estimate.ee.record)
        result = EquationError(cfg.estimate.ee.models).fit(th.frame).result()
        result.extra["record"] = th.provenance["source"]
        return result
    raise ParameterError(f"method {method!r} is not implemented yet (only ee); see the "
                         "estimation issue")
