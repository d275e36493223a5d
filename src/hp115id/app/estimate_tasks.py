"""Tasks of estimation: ``estimate`` (one method of a pipeline file) and ``derivatives``
(every method on every Dutch-roll record, against alpha)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hp115id.app import Outcome, labelled, output
from hp115id.errors import ParameterError


def estimate(config: str | Path, method: str = "ee", record: str | None = None,
             out: str | Path | None = None, use: list[str] | None = None,
             quiet: bool = False, settings: list[str] | None = None) -> Outcome:
    """Estimate aerodynamic derivatives from a pipeline's records; writes the full result.
    ``settings`` (``KEY=VALUE``, the value in TOML) override the method's section."""
    from hp115id.estimation.methods import METHODS
    from hp115id.estimation.result import EstimationResult
    from hp115id.estimation.run import run_estimate
    from hp115id.pipeline_config import PipelineConfig

    if method not in METHODS:
        raise ParameterError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    if out is not None:
        output(out, (".json",))
    cfg = PipelineConfig.from_toml(config)
    if settings:
        override_section(cfg, method, settings)
    earlier = {m: EstimationResult.read(path) for m, path in labelled(use).items()}
    result = run_estimate(cfg, method, record, progress=not quiet, earlier=earlier)
    target = Path(out) if out else cfg.resolve(cfg.project) / "data" / "processed" / cfg.name \
        / f"estimate_{method}.json"
    output(target, (".json",))
    result.to_json(target)
    outcome = Outcome(result, [target], json=result.to_dict(),
                      warnings=list(result.extra.get("warnings") or []))
    if not result.converged:  # a failed computation: exit code 1, the result kept
        outcome.failures.append(
            f"{result.method} did not converge in {result.iterations} iterations (the "
            "result is written, marked converged: false); try other start values, bounds "
            "or more iterations")
    for name, p in result.estimates.items():
        outcome.lines.append(f"{name:>10} = {p['value']: .5f}  se {p['se']:.5f}  "
                             f"corrected {p['se_corrected']:.5f}")
    outcome.lines.append(f"wrote {target}")
    return outcome


def override_section(cfg: Any, method: str, settings: list[str]) -> None:
    """Replace keys of ``[estimate.METHOD]`` (``KEY=VALUE``, VALUE in TOML: ``eigen``,
    ``0.5``, ``["n1", "n3"]``), validated as the file's are."""
    import tomllib

    from pydantic import ValidationError

    section = getattr(cfg.estimate, method, None)
    if section is None:
        raise ParameterError(f"--set: pipeline {cfg.name!r} has no [estimate.{method}] section")
    values = section.model_dump(exclude_unset=True)
    for item in settings:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--set {item!r}: give KEY=VALUE")
        try:
            values[key.strip()] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            values[key.strip()] = text  # a bare word: a string
    try:
        setattr(cfg.estimate, method, type(section).model_validate(values))
    except ValidationError as exc:
        problem = exc.errors()[0]
        where = ".".join(str(p) for p in problem["loc"])
        raise ParameterError(f"--set: estimate.{method}.{where}: {problem['msg']}") from None


def derivatives(config: str | Path, out: str | Path, quiet: bool = False) -> Outcome:
    """Derivatives against alpha from every method on the pipeline's Dutch-roll records,
    beside the model's truth (one row per record, method and parameter)."""
    from hp115id.estimation.derivatives_over_alpha import estimates_over_alpha
    from hp115id.io import atomic_write
    from hp115id.pipeline_config import PipelineConfig

    output(out, (".csv",))
    frame = estimates_over_alpha(PipelineConfig.from_toml(config), progress=not quiet)
    with atomic_write(out) as handle:
        frame.to_csv(handle, index=False, float_format="%.8g", lineterminator="\n")
    failed = frame[frame["error"].fillna("") != ""]
    return Outcome(frame, [Path(out)],
                   [f"wrote {out}: {len(frame) - len(failed)} estimates"
                    + (f", {len(failed)} method failures" if len(failed) else "")])


def validate(config: str | Path, record: str, estimate_files: list[str], out: str | Path,
             per_record: list[str] | None = None, model: str | None = None,
             quiet: bool = False) -> Outcome:
    """Every estimate file flown on a pipeline's ``record`` through one model (default: the
    ``[estimate.oe]`` section's, with its ``per_record`` parameters re-estimated by its noise
    rule, as its own ``predict`` does). ``out``
    (its suffix, if any, is replaced) gets ``.json`` (the result), ``.csv``/``.md`` (the rms
    table) and ``.png``/``.svg`` (the residuals)."""
    from hp115id.app.figure_tasks import write_table
    from hp115id.estimation.result import EstimationResult
    from hp115id.estimation.run import load_record
    from hp115id.estimation.validation import validate as validate_record
    from hp115id.pipeline_config import PipelineConfig
    from hp115id.report.figures import save_figure

    files = labelled(estimate_files, "--estimate LABEL=JSON")
    if not files:
        raise ParameterError("validate needs --estimate LABEL=JSON (one per method)")
    stem = Path(out).with_suffix("")
    for suffix in (".json", ".md", ".png"):
        output(stem.with_suffix(suffix), (suffix,))
    cfg = PipelineConfig.from_toml(config)
    oe = getattr(cfg.estimate, "oe", None)
    name = model or (oe.model if oe is not None and isinstance(oe.model, str) else None)
    if name is None:
        raise ParameterError("validate: give --model (the pipeline has no [estimate.oe] "
                             "model to fly the estimates through)")
    spec = cfg.model_spec(name, "validate --model")
    per = per_record if per_record else (list(oe.per_record) if oe is not None else [])
    estimates = {label: {k: p["value"] for k, p in EstimationResult.read(path).estimates.items()}
                 for label, path in files.items()}
    result = validate_record(spec, estimates, load_record(cfg, record).frame, per, name=record,
                             hold=oe.hold if oe is not None else "linear",
                             noise_rule=oe.noise_rule if oe is not None else "full")
    result.to_json(stem.with_suffix(".json"))
    written = [stem.with_suffix(".json"), *write_table(result.to_frame(), stem, "%.5g"),
               *save_figure(result.plot(), stem.with_suffix(".png"))]
    outcome = Outcome(result, written, json=result.to_dict())
    for label, lacked in result.missing.items():
        if lacked:
            outcome.warnings.append(f"{label}: no estimate of {lacked}; held at the model's "
                                    "start values")
    outcome.lines.append(result.to_frame().to_string(index=False, float_format="%.5g"))
    outcome.lines.extend(f"wrote {w}" for w in written)
    return outcome


def model_support(records: list[str], model_file: str | Path, model: str = "hp115_coupled",
                  aircraft: str | Path | None = None, t_end: float = 300.0,
                  out_file: str | Path | None = None, table: str | Path | None = None,
                  plot: str | Path | None = None, quiet: bool = False) -> Outcome:
    """Which model do the coupled records support: each identified with the model file's
    nonlinear model and with the paper's equations, n1, n3, l1 against the truth."""
    from hp115id.app import aircraft_from, finite
    from hp115id.app.study_outputs import study_outputs, write_study
    from hp115id.model_choice import model_support as study

    if not records:
        raise ParameterError("--record: give at least one record of the coupled equations")
    if not finite(t_end, "--t-end") > 0:
        raise ParameterError(f"--t-end must be > 0 s, got {t_end!r}")
    for path in (*records, model_file):
        if not Path(path).is_file():
            raise ParameterError(f"{path}: not found")
    study_outputs(out_file, table, plot)
    result = study(aircraft_from(aircraft), records, model_file, model, t_end,
                   progress=not quiet)
    written = write_study(result, out_file, table, plot, "%.5g")
    lines = [f"{r.record} {r.parameter}: truth {r.truth:.4g}; coupled model {r.coupled_value:.4g}"
             f" ({r.coupled_z:+.1f} se), paper's model {r.paper_value:.4g} ({r.paper_z:+.1f} se)"
             for r in result.to_frame().itertuples()]
    lines.append(f"wrote {', '.join(str(w) for w in written)}" if written else "")
    return Outcome(result, written, [line for line in lines if line], json=result.to_dict())
