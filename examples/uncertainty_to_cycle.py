"""The estimates' uncertainty carried to the limit cycle: Monte Carlo through averaging beside
the delta method, and the divergence angle with its 95 % interval.

Run: ``python examples/uncertainty_to_cycle.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import numpy as np

import hp115id

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)
data = Path(__file__).resolve().parents[1] / "data" / "raw" / "hp115"

doublet = hp115id.estimate(None, data / "dr_flight_a15.csv", method="ee", alpha_deg=15.0)
doublet.to_json(out / "estimate_ee.json")
growth = hp115id.estimate(None, data / "growth_flight_a21.csv", method="oe", alpha_deg=21.0,
                          free=["n1", "n3", "beta0"], start={"n1": 0.019, "n3": 0.55},
                          hold="zoh", t_end=300.0)
growth.to_json(out / "estimate_oe.json")
print(growth)

result = hp115id.propagate_uncertainty(
    sources=[{"estimate": str(out / "estimate_ee.json"),
              "parameters": ["y1", "l1", "n1", "lp", "lr", "np", "nr"]},
             {"estimate": str(out / "estimate_oe.json"), "parameters": ["n3"]}],
    alpha_deg=np.linspace(20, 30, 21), draws=400, seed=115)
print(result)
print(result.to_frame()[["alpha_deg", "sigma_s_nominal_rad", "sigma_s_sd_rad",
                         "sigma_s_delta_sd_rad", "p_exists"]].round(4))
result.plot().savefig(out / "uncertainty_band.png", dpi=110)
