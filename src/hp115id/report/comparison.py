"""n1 and n3 from the tunnel, from flight (output error, describing function) and the truth
model, each carried to the limit cycle it predicts (the loop the paper closed by hand)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import InputFileError
from hp115id.limitcycle.lateral import predict_approx


def _amplitude_deg(aircraft: Aircraft, alpha_deg: float, variant: str, n1: float,
                   n3: float) -> float:
    fc = aircraft.at(math.radians(alpha_deg), variant)
    stable = predict_approx(LateralDynamics.from_condition(
        fc.replace(n=np.array([n1, n3])))).stable
    return math.degrees(stable.sigma_s_rad) if stable else float("nan")


def _read(path: Path) -> dict:
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except FileNotFoundError:
        raise InputFileError(f"{path}: result file not found (run its stage first)") from None


def n3_comparison(aircraft: Aircraft, alpha_deg: float, variant: str, joint_fit: Path,
                  estimates: dict[str, Path]) -> pd.DataFrame:
    """One row per source: n1, n3 (with se) and the predicted sideslip amplitude (deg)."""
    fc = aircraft.at(math.radians(alpha_deg), variant)
    rows = [{"source": "truth model", "n1": fc.n[0], "n1_se": 0.0, "n3": fc.n[1], "n3_se": 0.0}]
    fit = next(f for f in _read(joint_fit)["fits"] if f.get("alpha_deg") is None)
    a = math.radians(alpha_deg)
    value = {k: float(np.polynomial.polynomial.polyval(a, v))
             for k, v in fit["coefficients"].items()}
    # Bootstrap sd of each alpha-polynomial coefficient combined as if independent: a bound.
    se = {k: float(np.sqrt(np.sum((np.array(v) * a ** np.arange(len(v))) ** 2)))
          for k, v in fit["stderr"].items()}
    rows.append({"source": "tunnel table (joint fit in alpha)", "n1": value["n1"],
                 "n1_se": se["n1"], "n3": value["n3"], "n3_se": se["n3"]})
    for label, path in estimates.items():
        p = _read(path)["parameters"]
        rows.append({"source": label, "n1": p["n1"]["value"], "n1_se": p["n1"]["se"],
                     "n3": p["n3"]["value"], "n3_se": p["n3"]["se"]})
    frame = pd.DataFrame(rows)
    frame["amplitude_deg"] = [_amplitude_deg(aircraft, alpha_deg, variant, float(r["n1"]),
                                             float(r["n3"])) for r in rows]
    truth = frame["amplitude_deg"].iloc[0]
    frame["amplitude_error_pct"] = 100 * (frame["amplitude_deg"] / truth - 1)
    return frame


def estimates_table(estimates: dict[str, Path], reference: Path | None = None
                    ) -> pd.DataFrame:
    """Our estimates (label -> estimate JSON) beside published ones (a CSV with
    ``parameter`` and value/se columns, e.g. SIDPAC's example 5.1), one row per parameter."""
    rows: dict[str, dict[str, object]] = {}
    for label, path in estimates.items():
        params = _read(path).get("parameters", {})
        for name, p in params.items():
            row = rows.setdefault(name, {"parameter": name})
            row[f"{label}"] = f"{p['value']:.5f}"
            row[f"{label} se (corrected)"] = f"{p['se']:.5f} ({p['se_corrected']:.5f})"
    if reference is not None:
        if not Path(reference).is_file():
            raise InputFileError(f"{reference}: not found (reference data: set "
                                 "HP115ID_REFERENCE_DATA)")
        ref = pd.read_csv(reference)
        value_col, se_col, corr_col = ref.columns[1], ref.columns[2], ref.columns[3]
        for _, r in ref.iterrows():
            row = rows.setdefault(str(r["parameter"]), {"parameter": r["parameter"]})
            row["published"] = f"{r[value_col]:.5f}"
            row["published se (corrected)"] = f"{r[se_col]:.5f} ({r[corr_col]:.5f})"
    return pd.DataFrame(list(rows.values())).fillna("")


#: Which sections of the aircraft file are the paper's (its Table 1) and which are ours (the
#: header of data/raw/hp115/aircraft.toml says why).
PAPER_SECTIONS = ("inertia", "geometry", "rotary")


def model_table(aircraft: Aircraft, alpha_deg: float, variant: str = "flight") -> pd.DataFrame:
    """Every number of the model at one alpha, with where it comes from."""
    fc = aircraft.at(math.radians(alpha_deg), variant)
    rows: list[dict[str, object]] = []

    def add(section: str, name: str, value: float, unit: str) -> None:
        source = "paper, Table 1" if section in PAPER_SECTIONS else "ours (fitted to the " \
            "paper's stated facts)" if section == "sideslip" else "ours"
        rows.append({"quantity": name, "value": f"{value:.4g}", "unit": unit,
                     "file section": section, "source": source})

    add("inertia", "mass", fc.m, "kg")
    add("inertia", "Ix", fc.Ix, "kg m^2")
    add("inertia", "Iz", fc.Iz, "kg m^2")
    add("inertia", "Ixz", fc.Ixz, "kg m^2")
    add("geometry", "S", fc.S, "m^2")
    add("geometry", "semispan s", fc.s, "m")
    add("lift", "trim speed V", fc.V, "m/s")
    add("atmosphere", "rho", fc.rho, "kg/m^3")
    for name in ("yp", "yr", "lp", "lr", "np", "nr"):
        add("rotary", name, float(getattr(fc, name)), "per rad")
    for key in ("y", "l", "n"):
        for k, value in enumerate(getattr(fc, key)):
            add("sideslip", f"{key}{2 * k + 1}", float(value), f"per rad^{2 * k + 1}")
    for name, value in fc.controls.items():
        add("controls", name, float(value), "per rad")
    return pd.DataFrame(rows)
