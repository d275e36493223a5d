"""Every estimation method on Twin Otter maneuver 17 (SIDPAC's model, 1001 samples) timed
against time-domain output error in the same process: equation error, Fourier-transform
regression, frequency-domain output error, recursive least squares, the recursive
Fourier-transform regression, the EKF and the UKF (each started as the pipeline file says,
from equation error and output error's noise where it says so).
"""

from __future__ import annotations

from benchmarks.timing import best_of
from hp115id.errors import HP115Error
from hp115id.estimation.result import EstimationResult
from hp115id.estimation.run import run_estimate
from hp115id.pipeline_config import PipelineConfig

METHODS = ("ee", "ftr", "fdoe", "rls", "rftr", "ekf", "ukf")


def run() -> None:
    """Print each method's time and its ratio to output error's."""
    try:
        cfg = PipelineConfig.from_toml("pipelines/twin_otter.toml")
        earlier: dict[str, EstimationResult] = {"ee": run_estimate(cfg, "ee")}
    except HP115Error as exc:
        print(f"   skipped ({exc})")
        return
    oe_s, oe = best_of(lambda: run_estimate(cfg, "oe", earlier=dict(earlier)), repeat=3)
    earlier["oe"] = oe
    print(f"   output error (time domain, {len(oe.estimates)} parameters): {oe_s:7.3f} s")
    for method in METHODS:
        seconds, _ = best_of(lambda m=method: run_estimate(cfg, m, earlier=dict(earlier)),
                             repeat=3)
        print(f"   {method:5s}: {seconds:7.3f} s  = {seconds / oe_s:5.2f} x output error")
