"""Derivatives from a flight record: equation error and output error on a rudder doublet.

The record is one of the bundled simulated HP 115 records (15 deg, a lightly damped Dutch
roll), so the estimates can be checked against the model that made it. Run:
``python examples/estimate_derivatives.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import hp115id

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)
data = Path(__file__).resolve().parents[1] / "data" / "raw" / "hp115"

record = hp115id.read_record(data / "dr_flight_a15.csv")
print(record)
record.plot(channels=["beta", "p", "r", "phi"]).savefig(out / "doublet_a15.png", dpi=110)

ee = hp115id.estimate(None, {"doublet": record}, method="ee", alpha_deg=15.0)
start = {name: p["value"] for name, p in ee.estimates.items()}
linear = ["y1", "l1", "n1", "lp", "lr", "np", "nr"]
oe = hp115id.estimate(None, {"doublet": record}, method="oe",
                      alpha_deg=15.0, free=[*linear, "beta0", "p0", "r0", "phi0"],
                      start={k: start[k] for k in linear}, hold="zoh")
truth = hp115id.load_aircraft().at(alpha_deg=15.0)
true_values = {"y1": truth.y[0], "l1": truth.l[0], "n1": truth.n[0], "lp": truth.lp,
               "lr": truth.lr, "np": truth.np, "nr": truth.nr}
table = oe.parameters.loc[linear].assign(truth=[true_values[k] for k in linear],
                                         ee=[start[k] for k in linear])
table["off_in_se"] = (table["value"] - table["truth"]) / table["se_corrected"]
print(table.round(5))
oe.plot().savefig(out / "estimates_oe.png", dpi=110)
oe.to_json(out / "estimate_oe.json")
