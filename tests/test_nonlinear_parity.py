"""The models that exist, written again as nonlinear expressions (``[models.*_nonlinear]`` in
the pipeline files, :func:`hp115id.estimation.hp115_model.hp115_equations`): the nonlinear
path (RK4, exact sensitivities, the compiled filters) gives the linear path's estimates and
standard errors to a hundredth of a standard error, and where the two integrate differently
(exact discretisation or integrating-factor RK4 against classical RK4) the gap shrinks with
the substeps as RK4's fourth order says.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.estimation.hp115_model import hp115_equations, hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.run import load_record, run_estimate
from hp115id.model import Model
from hp115id.pipeline_config import PipelineConfig
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT, needs_reference

PIPES = ROOT / "pipelines"


def both(pipeline: str, method: str, linear: str, nonlinear: str, substeps: int | None = None
         ) -> tuple[EstimationResult, EstimationResult]:
    """The pipeline's section of ``method`` on the linear model and on its nonlinear twin."""
    results = []
    for name in (linear, nonlinear):
        cfg = PipelineConfig.from_toml(PIPES / pipeline)
        if substeps is not None:
            cfg.models[nonlinear] = cfg.models[nonlinear].model_copy(
                update={"substeps": substeps})
        getattr(cfg.estimate, method).model = name
        results.append(run_estimate(cfg, method))
    return results[0], results[1]


def largest_gap(a: EstimationResult, b: EstimationResult) -> tuple[float, float]:
    """The largest difference of the estimates and of their standard errors, in standard
    errors of the linear path's."""
    assert list(a.estimates) == list(b.estimates)
    values = [abs(b.estimates[k]["value"] - p["value"]) / p["se"] for k, p in a.estimates.items()]
    sds = [abs(b.estimates[k]["se"] - p["se"]) / p["se"] for k, p in a.estimates.items()]
    return max(values), max(sds)


CASES = [
    pytest.param("twin_otter.toml", "oe", "twin_otter_lateral", "twin_otter_nonlinear", None,
                 marks=needs_reference("sidpac-twin-otter-lateral")),
    pytest.param("twin_otter.toml", "ekf", "twin_otter_lateral", "twin_otter_nonlinear", None,
                 marks=needs_reference("sidpac-twin-otter-lateral")),
    pytest.param("twin_otter.toml", "ukf", "twin_otter_lateral", "twin_otter_nonlinear", None,
                 marks=needs_reference("sidpac-twin-otter-lateral")),
    pytest.param("attas.toml", "oe", "attas_lateral", "attas_nonlinear", None,
                 marks=needs_reference("fvsysid-attas-lateral")),
    pytest.param("attas.toml", "ekf", "attas_lateral", "attas_nonlinear", None,
                 marks=needs_reference("fvsysid-attas-lateral")),
    pytest.param("attas.toml", "ukf", "attas_lateral", "attas_nonlinear", None,
                 marks=needs_reference("fvsysid-attas-lateral")),
    pytest.param("fvsysid_turbulence.toml", "oe", "dhc2_lateral", "dhc2_nonlinear", None,
                 marks=needs_reference("fvsysid-simulated-lateral-turbulence")),
    pytest.param("unstable_short_period.toml", "oe", "short_period", "short_period_nonlinear",
                 None, marks=needs_reference("fvsysid-unstable-short-period")),
    pytest.param("unstable_short_period.toml", "fem", "short_period",
                 "short_period_nonlinear", None,
                 marks=needs_reference("fvsysid-unstable-short-period")),
    # the linear path's filters take one RK4 step per sample: so does their twin here
    pytest.param("unstable_short_period.toml", "ekf", "short_period", "short_period_nonlinear",
                 1, marks=needs_reference("fvsysid-unstable-short-period")),
    pytest.param("unstable_short_period.toml", "ukf", "short_period", "short_period_nonlinear",
                 1, marks=needs_reference("fvsysid-unstable-short-period")),
]


@pytest.mark.parametrize(("pipeline", "method", "linear", "nonlinear", "substeps"), CASES)
def test_the_nonlinear_path_gives_the_linear_paths_estimates(
        pipeline: str, method: str, linear: str, nonlinear: str, substeps: int | None) -> None:
    a, b = both(pipeline, method, linear, nonlinear, substeps)
    values, sds = largest_gap(a, b)
    print(f"{pipeline} {method}: largest gap {values:.2e} se in the estimates, {sds:.2e} in "
          "the standard errors")
    assert values < 0.01 and sds < 0.01


@needs_reference("fvsysid-unstable-short-period")
def test_filter_errors_gap_shrinks_with_the_substeps() -> None:
    """One RK4 step per sample on the unstable short period leaves filter error 0.45 of a
    standard error from the exact discretisation's estimates (the record is nearly
    noise-free, so the standard errors are small); each doubling of the steps divides the gap
    by about 2**4 until the estimates' own convergence (1e-3 se) is reached."""
    gaps = [largest_gap(*both("unstable_short_period.toml", "fem", "short_period",
                              "short_period_nonlinear", s))[0] for s in (1, 2)]
    print(f"filter error's gap: {gaps[0]:.3g} se with 1 step, {gaps[1]:.3g} with 2")
    assert gaps[0] > 0.1
    assert 8 < gaps[0] / gaps[1] < 32


@needs_reference("sidpac-twin-otter-lateral")
def test_rk4s_error_on_twin_otter_falls_as_its_order_says() -> None:
    """At the output-error estimates, the nonlinear model's simulation of maneuver 17 against
    the exact discretisation's: the largest difference falls by about 16 with each doubling
    of the substeps."""
    cfg = PipelineConfig.from_toml(PIPES / "twin_otter.toml")
    frame = load_record(cfg, "totter_f1_017").frame
    fitted = run_estimate(cfg, "oe")
    values = {k: p["value"] for k, p in fitted.estimates.items()}
    linear = StateSpaceOutputError(cfg.models["twin_otter_lateral"], start=values)
    exact = linear.fit(frame).histories()["record"]["model"]  # at convergence from the estimates
    model = Model.from_spec(cfg.models["twin_otter_nonlinear"], "twin_otter_nonlinear")
    theta = model.theta({k: v for k, v in linear.params_.items() if k in model.parameters})
    errors = []
    for substeps in (1, 2, 4):
        sim = model.with_integration(substeps=substeps).simulate(theta, frame).frame
        first = frame[list(exact)].iloc[0]
        errors.append(max(float(np.max(np.abs(sim[o] - first[o] - np.array(exact[o]))))
                          for o in exact))
    print("largest output difference with 1, 2, 4 steps:", [f"{e:.3g}" for e in errors])
    assert 12 < errors[0] / errors[1] < 20 and 12 < errors[1] / errors[2] < 20


def test_hp115_growth_records_n3_by_the_equations(hp115: Aircraft) -> None:
    """n1, n3 and the initial sideslip from the 21-deg growth record (300 s) by output error
    on the paper's model written as equations, beside the coefficient tables with the cubic
    term (integrating-factor RK4: its linear part exact, already converged to 5e-5 se).
    Classical RK4 needs 16 steps per 0.1-s sample to be within a hundredth of a standard
    error; the gap falls by about 16 per doubling (34 se with one step, 2.1, 0.13, 0.008)."""
    fc = hp115.at(math.radians(21), "flight")
    frame = ingest_time_history(ROOT / "data" / "raw" / "hp115" / "growth_flight_a21.csv").frame
    frame = frame[frame["time"] <= 300.0].reset_index(drop=True)
    frame["da"], frame["dr"] = 0.0, 0.0
    free, start = ["n1", "n3", "beta0"], {"n1": 0.019, "n3": 0.55}
    linear = StateSpaceOutputError(hp115_spec(fc), free, (), start, hold="zoh").fit(
        frame).result()
    gaps = []
    for substeps in (4, 8, 16):
        model = Model.from_spec(hp115_equations(fc), "hp115").with_integration(
            hold="zoh", substeps=substeps)
        result = StateSpaceOutputError(model, free, (), start, hold="zoh").fit(frame).result()
        gaps.append(largest_gap(linear, result))
    print("n1, n3, beta0: largest gaps (se) with 4, 8, 16 steps:",
          [f"{g[0]:.3g}" for g in gaps])
    assert gaps[-1][0] < 0.01 and gaps[-1][1] < 0.01
    assert 8 < gaps[0][0] / gaps[1][0] < 32
