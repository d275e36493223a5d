"""The Dutch-roll limit cycle of the bundled HP 115 model (the paper's Table 2 and Fig. 10).

Averaging on the fourth-order equation in sideslip against exact periodic orbits, at one
angle of attack and against alpha. Run: ``python examples/limit_cycle.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import numpy as np

import hp115id

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)

aircraft = hp115id.load_aircraft()
condition = aircraft.at(alpha_deg=21.0, variant="flight")
print(condition.modes().dutch_roll)  # unstable above 19 deg: the Dutch roll diverges

approx = hp115id.limit_cycles(aircraft, alpha_deg=21.0, method="approx")
exact = hp115id.limit_cycles(aircraft, alpha_deg=21.0, method="exact")
print(approx)
print(exact)
print(f"bank amplitude: averaging {np.degrees(approx.stable.amplitudes['phi']):.1f} deg, "
      f"exact {np.degrees(exact.stable.amplitudes['phi']):.1f} deg")
exact.plot().savefig(out / "limit_cycle_a21.png", dpi=110)

sweep = hp115id.sweep_alpha(aircraft, alpha_deg=np.linspace(18, 30, 25), method="approx")
print(sweep)
sweep.plot().savefig(out / "limit_cycle_over_alpha.png", dpi=110)
sweep.to_json(out / "limit_cycle_over_alpha.json")
assert hp115id.AlphaSweep.read(out / "limit_cycle_over_alpha.json").frame.equals(sweep.frame)
