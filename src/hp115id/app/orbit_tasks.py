"""Tasks of the limit-cycle analysis of any model: ``orbits`` (a branch of periodic orbits of a
pipeline file's ``[models.NAME]`` section, continued in one constant, parameter or input)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from hp115id.app import MAX_POINTS, Outcome, output, pairs, writable
from hp115id.errors import ParameterError


def parse_vary(text: str) -> tuple[str, float, float]:
    """``NAME=FROM:TO`` -> ``(NAME, FROM, TO)``; an error naming ``--vary`` otherwise."""
    name, sep, span = text.partition("=")
    low, colon, high = span.partition(":")
    if not sep or not colon or not name.strip():
        raise ParameterError(f"--vary {text!r}: give NAME=FROM:TO (e.g. alpha=0.30:0.52)")
    try:
        a, b = float(low), float(high)
    except ValueError:
        raise ParameterError(f"--vary {text!r}: FROM and TO must be numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        raise ParameterError(f"--vary {text!r}: FROM and TO must be finite and differ")
    return name.strip(), a, b


def _numbers(items: list[str] | None, flag: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for key, text in pairs(items, flag).items():
        try:
            values[key] = float(tomllib.loads(f"v = {text}")["v"])
        except (tomllib.TOMLDecodeError, TypeError, ValueError):
            raise ParameterError(f"{flag} {key}={text}: the value must be a number") from None
        if not math.isfinite(values[key]):
            raise ParameterError(f"{flag} {key}={text}: the value must be finite")
    return values


def split_settings(model: Any, values: dict[str, float], flag: str = "--set"
                   ) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """``--set`` values sorted into the model's parameters, inputs and constants; an error
    naming the one the model does not have."""
    from hp115id.model.expressions import nearest

    constants = list(getattr(getattr(model.backend, "equations", None), "constants", ()))
    theta, inputs, konst = {}, {}, {}
    for name, value in values.items():
        if name in model.parameters:
            theta[name] = value
        elif name in model.inputs:
            inputs[name] = value
        elif name in constants:
            konst[name] = value
        else:
            known = [*model.parameters, *model.inputs, *constants]
            raise ParameterError(f"{flag} {name}: model {model.name} has no parameter, input "
                                 f"or constant {name!r}" + nearest(name, known))
    return theta, inputs, konst


def record_for(config: str | Path, record: str | None) -> Any:
    """The record a model's constants read: a file, or a record of the pipeline file."""
    if record is None:
        return None
    if Path(record).is_file():
        from hp115id.api import read_record

        return read_record(record)
    from hp115id.estimation.run import load_record
    from hp115id.pipeline_config import PipelineConfig

    cfg = PipelineConfig.from_toml(config)
    if record not in cfg.records:
        raise ParameterError(f"--record {record}: neither a file nor a record of {config} "
                             f"(records: {sorted(cfg.records)})")
    return load_record(cfg, record)


def orbits(config: str | Path, model: str, vary: str, points: int = 100,
           out: str | Path | None = None, estimate: str | Path | None = None,
           settings: list[str] | None = None, record: str | None = None,
           guess: list[str] | None = None, period_s: float | None = None,
           substeps: int | None = None, plot: str | Path | None = None,
           state: str | None = None, quiet: bool = False) -> Outcome:
    """A branch of periodic orbits of ``[models.MODEL]`` in ``config``, continued in the
    quantity of ``vary`` (``NAME=FROM:TO``) over ``points`` orbits: from the first Hopf point
    on the equilibrium branch (``guess`` the equilibrium's states at FROM), or, with
    ``period_s``, from the orbit through ``guess`` at FROM. Parameters at the section's start
    values, the ``estimate`` file's estimates and ``settings`` (``NAME=VALUE`` for a
    parameter, an input or a constant), in that order. ``out``: ``.csv`` (the orbits' table)
    or ``.json`` (the whole result, :meth:`OrbitBranch.read`)."""
    from hp115id.analysis.orbit import periodic_orbit
    from hp115id.analysis.orbit_continuation import continue_orbits
    from hp115id.analysis.setting import named_values
    from hp115id.estimation.result import EstimationResult
    from hp115id.model import Model

    name, low, high = parse_vary(vary)
    if isinstance(points, bool) or not 2 <= points <= MAX_POINTS:
        raise ParameterError(f"--points must be between 2 and {MAX_POINTS}, got {points!r}")
    if out is not None:
        output(out, (".csv", ".json"))
    if plot is not None:
        writable(Path(plot).with_suffix(".png"))
    if not Path(config).is_file():
        raise ParameterError(f"{config}: not found")
    found = Model.from_file(config, model)
    if substeps is not None:
        found = found.with_integration(substeps=substeps)
    theta: dict[str, float] = {}
    if estimate is not None:
        theta.update(named_values(EstimationResult.read(estimate), found))
    split_settings(found, {name: low}, "--vary")  # the quantity varied must be the model's
    if state is not None and state not in found.states:
        from hp115id.model.expressions import nearest

        raise ParameterError(f"--state {state}: not a state of model {model}"
                             + nearest(state, found.states) + f" (states: {list(found.states)})")
    given, inputs, constants = split_settings(found, _numbers(settings, "--set"))
    theta.update(given)
    near = _numbers(guess, "--guess")
    source = record_for(config, record)
    start = None
    if period_s is not None:
        if not period_s > 0:
            raise ParameterError(f"--period-s must be > 0 s, got {period_s!r}")
        at, held, fixed = dict(theta), dict(inputs), dict(constants)  # the quantity at FROM
        (at if name in found.parameters else held if name in found.inputs else fixed)[name] = low
        start = periodic_orbit(found, at, near, period_s, inputs=held, constants=fixed,
                               record=source)
    try:
        branch = continue_orbits(found, theta, name, (low, high), points, start=start,
                                 guess=near or None, inputs=inputs, constants=constants,
                                 record=source, progress=not quiet)
    except ParameterError as exc:
        if "no Hopf point" not in str(exc):
            raise
        raise ParameterError(str(exc).replace("start= an orbit", "start from an orbit: "
                                              "--guess STATE=VALUE ... --period-s T")) from None
    written = _write(branch, out, plot, state)
    outcome = Outcome(branch, written, _lines(branch, written), json=branch.to_dict())
    if branch.ended == "failed":  # a computation that failed: exit 1, what was found kept
        outcome.failures.append(f"the branch {branch.ended_note}; the {len(branch.frame)} "
                                "orbits before are written")
    return outcome


def _write(branch: Any, out: str | Path | None, plot: str | Path | None,
           state: str | None) -> list[Path]:
    from hp115id.io import write_text_atomic

    written: list[Path] = []
    if out is not None:
        target = Path(out)
        if target.suffix.lower() == ".csv":
            write_text_atomic(target, branch.to_frame().to_csv(index=False, float_format="%.10g",
                                                               lineterminator="\n"))
        else:
            branch.to_json(target)
        written.append(target)
    if plot is not None:
        from hp115id.report.figures import save_figure

        written += save_figure(branch.plot(state=state), Path(plot))
    return written


def _lines(branch: Any, written: list[Path]) -> list[str]:
    frame = branch.frame
    lines = [f"{branch.model}: {len(frame)} orbits in {branch.vary} from "
             f"{frame[branch.vary].min():.6g} to {frame[branch.vary].max():.6g}; Hopf at "
             f"{', '.join(f'{h:.6g}' for h in branch.hopf) or 'none (started from an orbit)'}"
             f"; folds at {', '.join(f'{f:.6g}' for f in branch.folds) or 'none'}"]
    lines.append(f"the branch {branch.ended_note}")
    stable = frame[frame["stable"]]
    if len(stable):
        amps = [c for c in frame.columns if c.startswith("amp_")]
        lines.append(f"stable cycles for {branch.vary} in [{stable[branch.vary].min():.6g}, "
                     f"{stable[branch.vary].max():.6g}]; largest amplitudes "
                     + ", ".join(f"{c} {frame[c].max():.4g}" for c in amps))
    else:
        lines.append("no stable cycle on the branch")
    lines.extend(f"wrote {w}" for w in written)
    return lines


def coupled_cycles(records: list[str], model_file: str | Path,
                   model: str = "hp115_coupled", aircraft: str | Path | None = None,
                   extrapolations: list[str] | None = None, settle_s: float = 1500.0,
                   out_file: str | Path | None = None, table: str | Path | None = None,
                   plot: str | Path | None = None, quiet: bool = False) -> Outcome:
    """The coupled equations' own limit cycle at each record's alpha (an exact orbit of the
    model file's equations) against the records extrapolated and the paper's equations.
    ``extrapolations``: ``RECORD=JSON`` of ``hp115id extrapolate`` (else extrapolated)."""
    from hp115id.app import aircraft_from, labelled, positive
    from hp115id.app.study_outputs import study_outputs, write_study
    from hp115id.coupled_cycles import coupled_cycles as study

    if not records:
        raise ParameterError("--record: give at least one record of the coupled equations")
    positive(settle_s, "--settle-s")
    for path in (*records, model_file):
        if not Path(path).is_file():
            raise ParameterError(f"{path}: not found")
    study_outputs(out_file, table, plot)
    done = labelled(extrapolations, "RECORD=JSON")
    result = study(aircraft_from(aircraft), records, model_file, model, done,
                   settle_s=settle_s, tail_s=min(200.0, settle_s / 4), progress=not quiet)
    written = write_study(result, out_file, table, plot, "%.6g")
    lines = [f"{r.record}: orbit {r.orbit_beta_rad:.5f} rad, period {r.orbit_period_s:.4f} s, "
             f"{'stable' if r.stable else 'unstable'}; flown {r.simulated_beta_rad:.5f}; "
             f"record extrapolated {r.refined_beta_rad:.5f} (sqrt 3: {r.sqrt3_beta_rad:.5f}); "
             f"paper's equations {r.paper_beta_rad:.5f}"
             for r in result.to_frame().itertuples()]
    lines.extend(f"wrote {w}" for w in written)
    return Outcome(result, written, lines, json=result.to_dict())
