"""n1 and n3 from the tunnel, from flight (output error, describing function) and the truth
model, each carried to the limit cycle it predicts (the loop the paper closed by hand)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.limitcycle.lateral import predict_approx


def amplitude_deg(aircraft: Aircraft, alpha_deg: float, variant: str, n1: float,
                  n3: float) -> float:
    """The stable cycle's sideslip amplitude (deg, averaging) with n1, n3 in place of the
    model's at ``alpha_deg`` (NaN when there is none)."""
    fc = aircraft.at(alpha_deg=alpha_deg, variant=variant).with_derivatives(
        {"n1": n1, "n3": n3})
    stable = predict_approx(fc.dynamics()).stable
    return math.degrees(stable.sigma_s_rad) if stable else float("nan")


def n3_sources(aircraft: Aircraft, alpha_deg: float, variant: str,
               joint_fit: Mapping[str, Any], estimates: Mapping[str, Any]) -> pd.DataFrame:
    """One row per source: n1, n3 (with se) and the predicted sideslip amplitude (deg).

    Parameters
    ----------
    aircraft : Aircraft
        The truth model (first row).
    alpha_deg : float
        Where the sources are compared (deg).
    variant : str
        Model variant.
    joint_fit : dict
        A joint Cn fit (``StaticFits.to_dict()`` of ``fit_static(..., joint_alpha_degree=K)``).
    estimates : dict
        Label -> :class:`EstimationResult` with ``n1`` and ``n3``.
    """
    truth = aircraft.at(alpha_deg=alpha_deg, variant=variant).derivatives()
    rows: list[dict[str, Any]] = [{"source": "truth model", "n1": truth["n1"], "n1_se": 0.0,
                                   "n3": truth["n3"], "n3_se": 0.0}]
    fit = next((f for f in joint_fit["fits"] if f.get("alpha_deg") is None), None)
    if fit is None:
        raise ParameterError("n3 comparison: the fits file holds no joint fit in alpha "
                             "(fit-static --joint-alpha-degree)")
    a = math.radians(alpha_deg)
    value = {k: float(np.polynomial.polynomial.polyval(a, v))
             for k, v in fit["coefficients"].items()}
    # Bootstrap sd of each alpha-polynomial coefficient combined as if independent: a bound.
    se = {k: float(np.sqrt(np.sum((np.array(v) * a ** np.arange(len(v))) ** 2)))
          for k, v in fit["stderr"].items()}
    rows.append({"source": "tunnel table (joint fit in alpha)", "n1": value["n1"],
                 "n1_se": se["n1"], "n3": value["n3"], "n3_se": se["n3"]})
    for label, result in estimates.items():
        p = result.estimates
        rows.append({"source": label, "n1": p["n1"]["value"], "n1_se": p["n1"]["se"],
                     "n3": p["n3"]["value"], "n3_se": p["n3"]["se"]})
    frame = pd.DataFrame(rows)
    frame["amplitude_deg"] = [amplitude_deg(aircraft, alpha_deg, variant, float(r["n1"]),
                                            float(r["n3"])) for r in rows]
    frame["amplitude_error_pct"] = 100 * (frame["amplitude_deg"] /
                                          frame["amplitude_deg"].iloc[0] - 1)
    return frame
