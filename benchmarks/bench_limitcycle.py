"""Limit cycles: averaging over 1000 alphas, one exact orbit, a 100-point continuation, each
against brute-force integration to steady state at the same alpha (the slow baseline), and the
compiled orbit kernels against the reference (scipy's DOP853 through the Python field); and
the extrapolation's bootstrap fits batched against scipy's least_squares draw by draw.

Brute force: the nonlinear equations integrated from a small disturbance (beta0 = 1 deg) at
21 deg, flight variant, for 900 s, when the amplitude has settled to 0.1 %. Targets (speed
issue): averaging 1000 alphas <= 5 ms; one orbit >= 5000x brute force; continuation of 100
points <= 0.3 s and >= 20x the reference.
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
                                                                      alphas), alphas),
                              repeat=10)
    loop_s, _ = best_of(lambda: [predict_approx(LateralDynamics.from_condition(
        aircraft.at(float(a), "flight"))) for a in alphas[::10]], repeat=1)
    print(f"   averaging, 1000 alphas (vectorised):          {batch_s * 1e3:7.2f} ms (target <= 5)"
          f"  ({np.isfinite(cycles.sigma_s).sum()} with a cycle)"
          f"  brute force / this = {1000 * brute_s / batch_s:10.0f}x per alpha")
    print(f"   averaging, per-alpha reference loop (x1000):  {loop_s * 10:7.3f} s"
          f"  vectorised speed-up {loop_s * 10 / batch_s:6.0f}x")

    approx = predict_approx(dyn).cycles[0]
    exact_orbit(dyn, approx.sigma_s_rad, approx.omega_s)  # load the compiled kernel
    orbit_s, cycle = best_of(lambda: exact_orbit(dyn, approx.sigma_s_rad, approx.omega_s),
                             repeat=20)
    ref_s, _ = best_of(lambda: exact_orbit(dyn, approx.sigma_s_rad, approx.omega_s,
                                           kernel="reference"))
    print(f"   one exact orbit, compiled (shooting, monodromy, Floquet): {orbit_s * 1e3:7.3f} ms"
          f"  (beta peak {cycle.beta_peak_rad:.5f} rad)  brute force / this = "
          f"{brute_s / orbit_s:6.0f}x  (target >= 5000x)")
    print(f"   one exact orbit, reference (scipy DOP853):     {ref_s * 1e3:7.3f} ms"
          f"  brute force / this = {brute_s / ref_s:6.0f}x; compiled speed-up "
          f"{ref_s / orbit_s:5.0f}x")
    _batched(aircraft)
    _extrapolation_bootstrap()

    continue_branch(aircraft, "flight", points=3, step=0.008)
    # interleaved, so that a change in the machine's load does not fall on one side only
    cont_s = cref_s = float("inf")
    for _ in range(2):
        fast_s, branch = best_of(lambda: continue_branch(aircraft, "flight", points=100,
                                                         step=0.008), repeat=3)
        slow_s, ref_branch = best_of(lambda: continue_branch(
            aircraft, "flight", points=100, step=0.008, kernel="reference"), repeat=1)
        cont_s, cref_s = min(cont_s, fast_s), min(cref_s, slow_s)
    same = (len(ref_branch.frame) == len(branch.frame)
            and ref_branch.folds_deg == branch.folds_deg
            and bool((ref_branch.frame.stable == branch.frame.stable).all()))
    print(f"   continuation, {len(branch.frame):3d} orbits from the Hopf point, compiled:"
          f" {cont_s:7.3f} s  (alpha {branch.frame.alpha_deg.min():.2f}-"
          f"{branch.frame.alpha_deg.max():.2f} deg; target <= 0.3 s)")
    print(f"   continuation, reference: {cref_s:7.3f} s; compiled speed-up "
          f"{cref_s / cont_s:5.1f}x (target >= 20x); same orbits, folds and stability: {same}")


def _batched(aircraft: Aircraft) -> None:
    """Exact orbits at 200 alphas in one compiled call, started from averaging."""
    from hp115id.limitcycle import kernels
    from hp115id.limitcycle.lateral import phasors

    starts, periods, coefs, rates = [], [], [], []
    for alpha in np.radians(np.linspace(20.0, 30.0, 200)):
        dyn = LateralDynamics.from_condition(aircraft.at(float(alpha), "flight"))
        c = predict_approx(dyn).cycles[0]
        ph = phasors(dyn, c.sigma_s_rad, c.omega_s)
        starts.append(c.sigma_s_rad * np.imag(np.array([1.0, ph["p"], ph["r"], ph["chi"]])))
        periods.append(2 * math.pi / c.omega_s)
        coef, rate = kernels.pack(dyn)
        coefs.append(coef)
        rates.append(rate)
    args = (np.array(starts), np.array(periods), np.array(coefs), np.array(rates))
    kernels.shoot_many(*args)
    batch_s, orbits = best_of(lambda: kernels.shoot_many(*args))
    print(f"   exact orbits at 200 alphas in one compiled call: {batch_s * 1e3:7.2f} ms"
          f" ({batch_s / 200 * 1e6:5.0f} us each, {sum(o is not None for o in orbits)} found)")


def _extrapolation_bootstrap() -> None:
    """The sqrt(3) extrapolation's 200 bootstrap fits of a bundled growing record, all at
    once (batched Levenberg-Marquardt) against scipy's least_squares draw by draw."""
    from hp115id.limitcycle import envelope
    from hp115id.records.ingest import ingest_time_history

    record = ingest_time_history("data/raw/hp115/growth_flight_a21.csv").frame
    time_s = record["t"].to_numpy() if "t" in record else record.index.to_numpy()
    samples = envelope.extrema_envelope(time_s, record["phi"].to_numpy())
    point = envelope._estimate(samples.time_s, samples.amplitude)
    fitted = point["curve"][2]
    rng = np.random.default_rng(0)
    amps = np.array([fitted + envelope._block_resample(samples.amplitude - fitted,
                                                       envelope.BLOCK, rng)
                     for _ in range(200)])
    batch_s, _ = best_of(lambda: envelope._fit_richards_many(samples.time_s, amps,
                                                             point["params"]))
    loop_s, _ = best_of(lambda: [envelope._fit_richards(samples.time_s, a, point["params"])
                                 for a in amps], repeat=1)
    print(f"   extrapolation bootstrap, 200 fits of {len(samples.time_s)} envelope points: "
          f"batched {batch_s:6.3f} s, scipy draw by draw {loop_s:6.3f} s "
          f"({loop_s / batch_s:4.1f}x)")
