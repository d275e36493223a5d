"""Simulator throughput: simulated seconds per wall-clock second, one run and a batch of 100.

Baseline for the batch: the same runs one after another (sequential single runs), measured in
this process. The model is the HP 115 flight variant at 21 deg (a growing Dutch roll settling
into its limit cycle), 300 s, sampled at 20 Hz.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.timing import best_of
from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.simulate import simulate, simulate_batch

DURATION_S = 300.0
DT_S = 0.05
N_BATCH = 100
N_SEQUENTIAL = 10  # the sequential rate is per run, so 10 runs measure it as well as 100


def run() -> None:
    """Print the throughput figures."""
    aircraft = Aircraft.from_toml("data/raw/hp115/aircraft.toml")
    alpha = math.radians(21.0)
    x0s = np.zeros((N_BATCH, 5))
    x0s[:, 0] = np.linspace(0.005, 0.3, N_BATCH)
    dyn = LateralDynamics.from_condition(aircraft.at(alpha, "flight"))

    single_s, _ = best_of(lambda: simulate(aircraft, alpha, "flight", DURATION_S, DT_S,
                                           x0=tuple(x0s[0])))
    print(f"   one {DURATION_S:.0f}-s run:        {single_s:7.3f} s wall,"
          f" {DURATION_S / single_s:8.0f} simulated s per wall s")

    def sequential() -> None:
        for x0 in x0s[:N_SEQUENTIAL]:
            simulate(aircraft, alpha, "flight", DURATION_S, DT_S, x0=tuple(x0))

    seq_s, _ = best_of(sequential, repeat=1)
    seq_rate = N_SEQUENTIAL * DURATION_S / seq_s
    batch_s, _ = best_of(lambda: simulate_batch(dyn, x0s, DURATION_S, DT_S), repeat=1)
    batch_rate = N_BATCH * DURATION_S / batch_s
    print(f"   batch of {N_BATCH} (vectorised): {batch_s:7.3f} s wall,"
          f" {batch_rate:8.0f} simulated s per wall s")
    print(f"   sequential single runs:   {seq_rate:8.0f} simulated s per wall s"
          f" (baseline, {N_SEQUENTIAL} runs)")
    print(f"   ratio batch / sequential: {batch_rate / seq_rate:8.1f}x")
