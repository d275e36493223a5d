"""Limit cycles of any model (hp115id.analysis): a periodic orbit of a 4-state model written as
expressions against integrating the same model to steady state with scipy's solve_ivp (the
baseline, in this process), and a 100-orbit branch (targets of the limit-cycles issue: an
orbit <= 5 ms once compiled and >= 100 times faster than the baseline; the branch <= 1 s).

The model: a slender wing's wing rock (hp115id.model.examples.wing_rock's equations at their
true parameters) with a roll damper through a second-order aileron actuator, da_cmd = -k p,
so four states: phi, p, the aileron angle and its rate.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

import hp115id
from benchmarks.timing import best_of

TRUTH = {"a1": -26.7, "a2": 0.765, "a3": -2.92, "a4": -0.4, "a5": 8.0, "b": 10.0,
         "k": 0.02, "wn": 40.0, "zeta": 0.7}


def damped_wing_rock() -> hp115id.Model:
    """Wing rock with a roll damper through an actuator (4 states)."""
    return hp115id.Model(
        states=["phi", "p", "d", "w"],
        equations={"phi": "p",
                   "p": "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p + a5*phi**3 + b*d",
                   "d": "w",
                   "w": "wn**2*(-k*p - d) - 2*zeta*wn*w"},
        outputs={"phi": "phi"}, start=TRUTH, name="damped_wing_rock")


def _field(t: float, x: np.ndarray) -> np.ndarray:
    """The same equations in numpy, as a scipy user writes them."""
    a1, a2, a3, a4, a5, b, k, wn, zeta = (TRUTH[n] for n in ("a1", "a2", "a3", "a4", "a5",
                                                             "b", "k", "wn", "zeta"))
    phi, p, d, w = x
    return np.array([p, a1 * phi + a2 * p + a3 * abs(phi) * p + a4 * abs(p) * p
                     + a5 * phi**3 + b * d, w, wn**2 * (-k * p - d) - 2 * zeta * wn * w])


def _steady_by_integration(horizon_s: float) -> tuple[float, float]:
    """solve_ivp from 5 deg of bank to ``horizon_s``: the last 10 s's phi amplitude."""
    sol = solve_ivp(_field, (0.0, horizon_s), [math.radians(5.0), 0.0, 0.0, 0.0],
                    method="RK45", rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(horizon_s - 10.0, horizon_s, 20001)
    phi = sol.sol(t)[0]
    return float(0.5 * (phi.max() - phi.min())), float(sol.t.size)


def run() -> None:
    model = damped_wing_rock()
    rough = {"phi": 0.25, "p": 0.0, "d": 0.0, "w": 0.0, "period_s": 1.2}
    orbit = hp115id.periodic_orbit(model, None, rough)  # compile (or load) the kernels
    near = {**{s: 1.05 * v for s, v in orbit.x0.items()}, "period_s": 1.03 * orbit.period_s}
    # best of 50: this machine's timings wander by half from one second to the next
    warm_s, _ = best_of(lambda: hp115id.periodic_orbit(model, None, near), repeat=50)
    rough_s, found = best_of(lambda: hp115id.periodic_orbit(model, None, rough), repeat=50)
    amp = found.amplitudes()["amp_phi"]
    print(f"   periodic orbit, 4 states: {1e3 * warm_s:.2f} ms from 5 % off, "
          f"{1e3 * rough_s:.2f} ms from phi = 0.25 rad and 1.2 s ({found.iterations} Newton "
          f"steps; target <= 5 ms); amp_phi {amp:.6f} rad, period {found.period_s:.6f} s, "
          f"largest multiplier {found.multiplier_max:.4f}")
    # settled to 1e-6 needs log(1e-6)/log(multiplier) periods after the growth from 5 deg
    periods = math.log(1e-6) / math.log(found.multiplier_max)
    horizon = 20.0 + periods * found.period_s
    base_s, (steady, steps) = best_of(lambda: _steady_by_integration(horizon), repeat=2)
    print(f"   baseline: solve_ivp (RK45, rtol 1e-10) of the same equations in numpy from 5 "
          f"deg to steady state ({horizon:.0f} s, {steps:.0f} steps): {base_s:.2f} s; ratio "
          f"{base_s / rough_s:.0f} (target >= 100); its amplitude {steady:.6f} rad, "
          f"{abs(steady / amp - 1):.1e} from the orbit's")
    # points=180 over a2 from -0.3 to 4.3 (the cycle meets the saddles at phi = +-1.83 rad
    # near a2 = 4.39, where the period grows without bound): a branch of about 100 orbits
    branch_s, branch = best_of(lambda: hp115id.continue_orbits(
        model, None, vary="a2", range=(-0.3, 4.3), points=180), repeat=3)
    f = branch.to_frame()
    print(f"   orbit branch in a2 from the Hopf point at {branch.hopf[0]:.4f}: "
          f"{len(f)} orbits to a2 = {f['a2'].max():.2f} (ended: {branch.ended}) in "
          f"{branch_s:.2f} s (target: 100 orbits <= 1 s; {1e3 * branch_s / len(f):.1f} ms an "
          "orbit, the equilibrium branch and the Hopf point included)")
