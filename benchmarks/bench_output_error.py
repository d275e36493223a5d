"""Output error to convergence on Twin Otter maneuver 17 and on a 3000-sample nonlinear HP 115
record, and EKF time per sample, the compiled kernels against the reference implementations
(numpy simulations, filterpy's step-by-step filter) in the same process (targets in the speed
issue: Twin Otter <= 0.2 s, HP 115 <= 1 s, EKF <= 30 us per sample).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import numpy as np

from benchmarks.timing import best_of
from hp115id.aircraft import Aircraft
from hp115id.errors import HP115Error
from hp115id.estimation.ekf import ExtendedKalmanEstimator
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.paper_output_error import PaperOutputError
from hp115id.estimation.run import load_record, run_estimate
from hp115id.estimation.state_space import StateSpaceModel
from hp115id.pipeline_config import PipelineConfig
from hp115id.records.ingest import ingest_time_history


def _twin_otter_maneuver_17(what: str) -> tuple[PipelineConfig, Any] | None:
    """The Twin Otter pipeline and maneuver 17, or None (with a message) without the data."""
    try:
        cfg = PipelineConfig.from_toml("pipelines/twin_otter.toml")
        return cfg, load_record(cfg, "totter_f1_017").frame
    except HP115Error as exc:
        print(f"   {what}: skipped ({exc})")
        return None


def _twin_otter() -> None:
    loaded = _twin_otter_maneuver_17("Twin Otter")
    if loaded is None:
        return
    cfg, frame = loaded
    ee = run_estimate(cfg, "ee")
    start = {k: p["value"] for k, p in ee.estimates.items()}
    oe_cfg = cfg.estimate.oe
    assert oe_cfg is not None
    assert oe_cfg.model is not None
    spec = cfg.model_spec(oe_cfg.model, "estimate.oe.model")
    model = StateSpaceModel.build(spec, frame)
    t, w, _ = model.data(frame)
    theta = np.array([[start.get(p, 0.0) for p in model.parameters]])
    one_s, _ = best_of(lambda: model.simulate(theta, t, w), repeat=5)
    for rule in ("sidpac", "full"):
        oe_s, oe = best_of(partial(_fit_twin_otter, spec, oe_cfg.per_record, start, rule,
                                   frame), repeat=3)
        assert oe.fit_ is not None
        print(f"   Twin Otter 17 ({len(t)} samples, {len(oe.params_)} parameters, {rule} "
              f"rule): {oe_s:6.3f} s, {oe.fit_.iterations} iterations, "
              f"{oe.fit_.simulations} simulations  (target <= 0.2 s; SIDPAC in Octave ~60 s, "
              f"~1850 simulations)")
    print(f"   one Twin Otter simulation: {one_s * 1e3:6.2f} ms; ratio {oe_s / one_s:6.1f}x")


def _fit_twin_otter(spec: Any, per_record: list[str], start: dict[str, float], rule: str,
                    frame: Any) -> StateSpaceOutputError:
    return StateSpaceOutputError(spec, None, per_record, start, noise_rule=rule).fit(frame)


def _hp115_nonlinear(aircraft: Aircraft) -> None:
    record = ingest_time_history("data/raw/hp115/growth_flight_a21.csv").frame.iloc[:3000]
    fc = aircraft.at(math.radians(21.0), "flight")
    model = StateSpaceModel.build(hp115_spec(fc), record)
    t, w, _ = model.data(record)
    theta = np.array([[model.start.get(p, 0.0) for p in model.parameters]])
    x0 = np.array([[0.01, 0, 0, 0, 0]])
    one_s, _ = best_of(lambda: model.simulate(theta, t, w, x0, hold="zoh"), repeat=2)
    ref_one_s, _ = best_of(lambda: model.simulate(theta, t, w, x0, hold="zoh",
                                                  kernel="reference"), repeat=2)

    def fit(kernel: str) -> PaperOutputError:
        return PaperOutputError(fc, ["n1", "n3", "beta0"],
                                start={"n1": 0.9 * fc.n[0], "n3": 1.3 * fc.n[1]}, hold="zoh",
                                kernel=kernel).fit(record)

    oe_s, oe = best_of(lambda: fit("compiled"), repeat=3)
    ref_s, ref = best_of(lambda: fit("reference"), repeat=1)
    rel = max(abs(oe.params_[k] / ref.params_[k] - 1) for k in oe.params_)
    print(f"   one simulation of {len(t)} samples (integrating-factor RK4): compiled "
          f"{one_s * 1e3:6.1f} ms, reference {ref_one_s * 1e3:6.1f} ms")
    print(f"   HP 115 nonlinear output error to convergence, compiled: {oe_s:6.3f} s "
          f"(target <= 1 s), {oe.iterations_} iterations, {oe.simulations_} simulations; "
          f"reference {ref_s:6.3f} s, speed-up {ref_s / oe_s:4.1f}x; estimates agree to "
          f"{rel:.1e} relative (target 1e-6)")
    print(f"   n3 = {oe.params_['n3']:.5f} +- {oe.stderr_['n3']:.5f} (truth {fc.n[1]:.5f})")


def _ekf(aircraft: Aircraft) -> None:
    record = ingest_time_history("data/raw/hp115/dr_flight_a15.csv").frame
    fc = aircraft.at(math.radians(15.0), "flight")
    free = ["y1", "l1", "n1", "lp", "lr", "np", "nr"]
    for label, spec in (("cubic n(beta), RK4 steps", hp115_spec(fc)),
                        ("linear model, RK4 steps", hp115_spec(fc, linear=True))):
        model = StateSpaceModel.build(spec, record)
        ExtendedKalmanEstimator(spec, free, hold="zoh").fit(record)  # load the kernel
        ekf_s, fast, ref_s, ref = _interleaved(
            partial(ExtendedKalmanEstimator(spec, free, hold="zoh").fit, record),
            partial(ExtendedKalmanEstimator(spec, free, hold="zoh", kernel="reference").fit,
                    record))
        _ekf_line(f"HP 115 doublet ({label}), {len(model.states)} states + {len(free)} "
                  "parameters", len(record), ekf_s, ref_s, fast, ref)
    loaded = _twin_otter_maneuver_17("EKF on Twin Otter")
    if loaded is None:
        return
    cfg, frame = loaded
    spec = cfg.models["twin_otter_lateral"]
    ekf_s, est, ref_s, ref = _interleaved(
        lambda: ExtendedKalmanEstimator(spec).fit(frame),
        lambda: ExtendedKalmanEstimator(spec, kernel="reference").fit(frame))
    _ekf_line(f"Twin Otter 17, 4 states + {len(est.params_)} parameters", len(frame), ekf_s,
              ref_s, est, ref)


def _interleaved(fast: Any, reference: Any, rounds: int = 3) -> tuple[float, Any, float, Any]:
    """Best times of the compiled and the reference fit, taken in alternating rounds (so that
    a change in the machine's load does not fall on one side only), with their results."""
    fast_s = ref_s = float("inf")
    fast_fit = ref_fit = None
    for _ in range(rounds):
        once_s, fast_fit = best_of(fast, repeat=3)
        slow_s, ref_fit = best_of(reference, repeat=1)
        fast_s, ref_s = min(fast_s, once_s), min(ref_s, slow_s)
    return fast_s, fast_fit, ref_s, ref_fit


def _ekf_line(what: str, samples: int, fast_s: float, ref_s: float,
              fast: ExtendedKalmanEstimator, ref: ExtendedKalmanEstimator) -> None:
    rel = max(abs(fast.params_[k] / ref.params_[k] - 1) for k in ref.params_)
    print(f"   EKF, {what}: compiled {fast_s / samples * 1e6:6.1f} us per sample "
          f"(target <= 30), reference (filterpy steps) {ref_s / samples * 1e6:6.1f} us; "
          f"speed-up {ref_s / fast_s:4.1f}x; estimates agree to {rel:.1e} (target 1e-9)")


def run() -> None:
    """Print the times, simulation counts and ratios."""
    aircraft = Aircraft.from_toml("data/raw/hp115/aircraft.toml")
    _twin_otter()
    _hp115_nonlinear(aircraft)
    _ekf(aircraft)
