"""Limit cycles of your own model: wing rock from a record to the cycle with its band.

A slender wing's roll-only wing rock, a record simulated from it with known parameters and
sensor noise (hp115id.model.examples), identified by output error; then the analysis of any
model (hp115id.analysis): the equilibrium and its modes, the exact periodic orbit with its
Floquet multipliers, the estimate's uncertainty carried to the cycle's amplitude (delta method
and Monte Carlo), and the bifurcation diagram in the damping a2 from its Hopf point. Run:
``python examples/limit_cycle_of_own_model.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import hp115id
from hp115id.model import examples

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)

rock = examples.wing_rock()                          # the model and its true parameters
record = examples.wing_rock_record(rock, seed=11)    # 20 s at 50 Hz, growing into the cycle
model = rock.model
fit = hp115id.estimate(model, record, method="oe", free=[*model.parameters, "phi0", "p0"],
                       start=model.start)
print(fit.parameters.round(4))

level = hp115id.trim(model, fit)
print(hp115id.modes(model, fit, at=level).to_frame().round(4))

cycle = hp115id.periodic_orbit(model, fit, record)   # the record's settled part as the guess
truth = hp115id.periodic_orbit(model, rock.truth, cycle)
band = hp115id.propagate_uncertainty(model, fit, guess=cycle, draws=300)
print(cycle)
print(band.to_frame().round(6))
low, high = band.interval("amp_phi")
print(f"bank amplitude {np.degrees(band.nominal['amp_phi']):.3f} deg, 95 % band "
      f"[{np.degrees(low):.3f}, {np.degrees(high):.3f}] deg; the true model's "
      f"{np.degrees(truth.amplitudes()['amp_phi']):.3f} deg; P(stable cycle) "
      f"{band.probability_stable:.3f}")

branch = hp115id.continue_orbits(model, fit, vary="a2", range=(-0.3, 3.0), points=60)
print(branch)

fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.2))
settled = record[record["time"] >= 10.0]
left.plot(np.degrees(settled["phi"]), np.degrees(settled["p"]), ".", ms=2, color="0.6",
          label="record after 10 s (simulated, with noise)")
phi, p = (cycle.samples[:, model.states.index(s)] for s in ("phi", "p"))
left.plot(np.degrees(phi), np.degrees(p), color="C3", lw=1.5,
          label="exact periodic orbit of the identified model")
for edge in (low, high):
    for sign in (1, -1):
        left.axvline(sign * np.degrees(edge), color="C3", lw=0.6, ls=":")
left.plot([], [], color="C3", lw=0.6, ls=":", label="95 % band of the bank amplitude")
left.set_xlabel("bank angle phi [deg]")
left.set_ylabel("roll rate p [deg/s]")
left.set_title("Record, identified cycle and its band", fontsize=9)
left.legend(fontsize=7, loc="upper left")
left.grid(True, alpha=0.3)
branch.plot(ax=right, state="phi")
right.axvline(fit.parameters.loc["a2", "value"], color="C3", lw=0.8,
              label="estimated a2")
right.set_xlabel("damping derivative a2 [1/s]")
right.set_ylabel("bank amplitude, half of max - min [rad]")
right.set_title("Bifurcation diagram in a2 (stable solid, unstable dashed)", fontsize=9)
right.legend(fontsize=7)
fig.suptitle("Wing rock of your own model, from a record to the cycle (not in the paper)",
             fontsize=10)
fig.tight_layout()
fig.savefig(out / "own_limit_cycle.png", dpi=120)
print(f"wrote {out / 'own_limit_cycle.png'}")
