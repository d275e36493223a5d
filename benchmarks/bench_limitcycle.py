"""Limit cycles: averaging over 1000 alphas, one exact orbit, a 100-point continuation, each
against brute-force integration to steady state at the same alpha (the slow baseline).

Brute force: the nonlinear equations integrated from a small disturbance (beta0 = 1 deg) at
21 deg, flight variant, for 900 s, when the amplitude has settled to 0.1 %. Targets (issue):
averaging well under 0.1 s, one orbit under 0.1 s, continuation under 5 s.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.timing import best_of
from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.limitcycle.batch import average_many, quartic_over_alpha
from hp115id.limitcycle.continuation import continue_branch
from hp115id.limitcycle.lateral import exact_orbit, predict_approx
from hp115id.simulate import simulate

ALPHA_DEG = 21.0


def run() -> None:
    """Print the timings and ratios."""
    aircraft = Aircraft.from_toml("data/raw/hp115/aircraft.toml")
    alpha = math.radians(ALPHA_DEG)
    dyn = LateralDynamics.from_condition(aircraft.at(alpha, "flight"))

    brute_s, brute = best_of(lambda: simulate(aircraft, alpha, "flight", 900.0, 0.05,
                                              x0=(math.radians(1.0), 0, 0, 0, 0)), repeat=1)
    last = brute.truth[brute.truth.time > 800]
    print(f"   brute force to steady state (900 s simulated): {brute_s:7.3f} s"
          f"  (beta peak {last.beta.abs().max():.5f} rad)")

    alphas = np.radians(np.linspace(2.0, 32.0, 1000))
    batch_s, cycles = best_of(lambda: average_many(quartic_over_alpha(aircraft, "flight",
                                                                      alphas), alphas))
    loop_s, _ = best_of(lambda: [predict_approx(LateralDynamics.from_condition(
        aircraft.at(float(a), "flight"))) for a in alphas[::10]], repeat=1)
    print(f"   averaging, 1000 alphas (vectorised):          {batch_s:7.4f} s"
          f"  ({np.isfinite(cycles.sigma_s).sum()} with a cycle)"
          f"  brute force / this = {1000 * brute_s / batch_s:10.0f}x per alpha")
    print(f"   averaging, per-alpha reference loop (x1000):  {loop_s * 10:7.3f} s"
          f"  vectorised speed-up {loop_s * 10 / batch_s:6.0f}x")

    approx = predict_approx(dyn).cycles[0]
    orbit_s, cycle = best_of(lambda: exact_orbit(dyn, approx.sigma_s_rad, approx.omega_s))
    print(f"   one exact orbit (shooting from averaging):    {orbit_s:7.4f} s"
          f"  (beta peak {cycle.beta_peak_rad:.5f} rad)  brute force / this = "
          f"{brute_s / orbit_s:6.0f}x")

    cont_s, branch = best_of(lambda: continue_branch(aircraft, "flight", points=100,
                                                     step=0.008), repeat=1)
    print(f"   continuation, {len(branch.frame):3d} orbits from the Hopf point:  {cont_s:7.3f} s"
          f"  (alpha {branch.frame.alpha_deg.min():.2f}-{branch.frame.alpha_deg.max():.2f} deg)"
          f"  brute force x {len(branch.frame)} / this = "
          f"{brute_s * len(branch.frame) / cont_s:6.0f}x")
