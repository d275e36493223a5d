"""Output error to convergence on a 3000-sample nonlinear HP 115 record (the first 300 s of
the 21-deg flight growth record, free n1, n3 and beta0), with the number of model simulations
(target in the estimation issue: under 10 s). Baseline: one batched simulation of the same
record, so the ratio counts simulation-equivalents."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.timing import best_of
from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.estimation.output_error import OutputError, simulate_outputs
from hp115id.records.ingest import ingest_time_history


def run() -> None:
    """Print the time to convergence and the simulation count."""
    aircraft = Aircraft.from_toml("data/raw/hp115/aircraft.toml")
    record = ingest_time_history("data/raw/hp115/growth_flight_a21.csv").frame.iloc[:3000]
    fc = aircraft.at(math.radians(21.0), "flight")
    t = record["time"].to_numpy()
    u = np.zeros((2, len(t)))
    one_s, _ = best_of(lambda: simulate_outputs([LateralDynamics.from_condition(fc)],
                                                np.zeros((5, 1)), t, u), repeat=2)
    oe_s, oe = best_of(lambda: OutputError(fc, ["n1", "n3", "beta0"],
                                           start={"n1": 0.9 * fc.n[0], "n3": 1.3 * fc.n[1]},
                                           hold="zoh").fit(record), repeat=1)
    print(f"   one simulation of {len(t)} samples (RK4, 0.025-s steps): {one_s:6.3f} s")
    print(f"   output error to convergence: {oe_s:6.2f} s, {oe.iterations_} iterations, "
          f"{oe.simulations_} model simulations  (target < 10 s)")
    print(f"   n3 = {oe.params_['n3']:.5f} +- {oe.stderr_['n3']:.5f} (truth {fc.n[1]:.5f})")
    print(f"   ratio to one simulation: {oe_s / one_s:6.1f}x")
