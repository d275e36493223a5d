"""A wind-tunnel table to the limit cycle: constrained cubic C_n(beta) per alpha (n3 > 0),
then the cycle predicted with the fitted polynomial in place of the model's.

Run: ``python examples/fit_tunnel_table.py [OUT_FOLDER]``.
"""

import sys
from pathlib import Path

import numpy as np

import hp115id

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)
data = Path(__file__).resolve().parents[1] / "data" / "raw" / "hp115"

table = hp115id.read_table(data / "tunnel_static.csv")
print(table)
table.plot(coefficient="Cn").savefig(out / "tunnel_Cn.png", dpi=110)

fits = hp115id.fit_static(table, coefficient="Cn", degree=3, constraints=["n3>=1e-4"],
                          bootstrap=50)
print(fits)
print(fits.to_frame().round(4))
fits.plot().savefig(out / "fits_Cn.png", dpi=110)

aircraft = hp115id.load_aircraft()
for fit in fits.fits:
    alpha = fit["alpha_deg"]
    if alpha < 20.0:
        continue  # the cycle exists above divergence (19 deg in flight)
    n1, n3 = fit["coefficients"]["n1"], fit["coefficients"]["n3"]
    # tunnel C_n is per rad of sideslip like the model's n(beta): replace it at this alpha
    condition = aircraft.at(alpha_deg=alpha).replace(n=np.array([n1, n3]))
    cycles = hp115id.limit_cycles(condition)
    model = hp115id.limit_cycles(aircraft, alpha_deg=alpha)
    fitted = f"{np.degrees(cycles.stable.sigma_s_rad):.2f} deg" if cycles.stable else "none"
    truth = f"{np.degrees(model.stable.sigma_s_rad):.2f} deg" if model.stable else "none"
    print(f"alpha {alpha:4.1f} deg: sideslip amplitude from the tunnel fit {fitted}, "
          f"from the model {truth}")
