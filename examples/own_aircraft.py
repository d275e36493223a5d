"""Your own aircraft: a wing-rock model written as its equations, identified from a record.

A slender wing's roll-only wing rock (cross terms |phi| p and |p| p, a cubic stiffness), an
hp115id.Model written in a few lines; a record simulated from it with known parameters and
sensor noise (hp115id.model.examples), so the estimates can be checked; the augmented-state
EKF started 10-20 % off, then output error from its estimates (an oscillation this long needs
output error to start close in frequency). Run:
``python examples/own_aircraft.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import hp115id
from hp115id.model import examples

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)

model = hp115id.Model(
    states=["phi", "p"], inputs=["da"],
    equations={"phi": "p",
               "p": "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p + a5*phi**3 + b*da"},
    outputs={"phi": "phi", "p": "p"},
    initial={"phi": "first(phi)", "p": "first(p)"},
    name="wing_rock")
print(model)

truth = examples.wing_rock()              # the same equations with known parameters
record = examples.wing_rock_record(truth, seed=11)   # 20 s at 50 Hz, growing into the cycle
names = ["a1", "a2", "a3", "a4", "a5", "b"]
start = {"a1": -24.0, "a2": 0.6, "a3": -2.4, "a4": -0.3, "a5": 7.0, "b": 9.0}

filtered = hp115id.estimate(model, record, method="ekf", free=names, start=start,
                            measurement_sd=truth.noise_sd)
refined = hp115id.estimate(model, record, method="oe", free=[*names, "phi0", "p0"],
                           start={**start, **filtered.parameters["value"].to_dict()})
table = refined.parameters.loc[names].assign(
    truth=[truth.truth[n] for n in names], start=[start[n] for n in names],
    ekf=filtered.parameters.loc[names, "value"])
table["off_in_se"] = (table["value"] - table["truth"]) / table["se"]
print(table.round(4))

values = refined.parameters["value"].to_dict()
flown = model.simulate({n: values[n] for n in names}, record,
                       x0={"phi": values["phi0"], "p": values["p0"]}).frame
fig, axes = plt.subplots(2, 1, figsize=(7, 4.6), sharex=True)
for ax, channel, unit in zip(axes, ("phi", "p"), ("deg", "deg/s"), strict=True):
    ax.plot(record["time"], np.degrees(record[channel]), ".", ms=2, color="0.6",
            label="record (simulated, with sensor noise)")
    ax.plot(flown["time"], np.degrees(flown[channel]), color="C3",
            label="identified model (EKF, then output error)")
    ax.set_ylabel(f"{channel} [{unit}]")
    ax.grid(True, alpha=0.3)
axes[0].legend(fontsize=7, loc="lower right")
axes[-1].set_xlabel("time [s]")
axes[0].set_title("Wing rock written as its equations: record and identified model "
                  "(not in the paper)", fontsize=9)
fig.tight_layout()
fig.savefig(out / "own_aircraft_fit.png", dpi=110)
refined.to_json(out / "own_aircraft_oe.json")
print(f"wrote {out / 'own_aircraft_fit.png'}")
