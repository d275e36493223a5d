"""Tasks on tunnel tables: ``fit-static`` and ``predict-from-fits``."""

from __future__ import annotations

import math
from pathlib import Path

from hp115id.app import Outcome, aircraft_from, count, output, write_json
from hp115id.errors import ParameterError


def fit_static(table: str | Path, coefficient: str = "Cn", degree: str = "auto",
               constraint: list[str] | None = None, joint_alpha_degree: int | None = None,
               bootstrap: int = 200, out: str | Path | None = None) -> Outcome:
    """Constrained odd-polynomial fits of a tunnel coefficient against sideslip (cvxpy)."""
    from hp115id.api import fit_static as fit

    if degree not in ("1", "3", "5", "auto"):
        raise ParameterError(f"--degree must be 1, 3, 5 or auto, got {degree!r}")
    if coefficient not in ("Cn", "CY", "Cl"):
        raise ParameterError(f"--coefficient must be Cn, CY or Cl, got {coefficient!r}")
    count(bootstrap, "--bootstrap", 0, 100_000)
    target = Path(out) if out else Path("data/processed/fits") / \
        f"{Path(table).stem}_{coefficient}.json"
    output(target, (".json",), inputs=(table,))
    if joint_alpha_degree is not None and degree == "auto":
        raise ParameterError("--joint-alpha-degree needs --degree 1, 3 or 5")
    result = fit(table, coefficient, degree if degree == "auto" else int(degree),
                 tuple(constraint or ()), joint_alpha_degree, bootstrap)
    result = type(result)(result.fits, result.source, {**result.options, "degree": degree})
    result.to_json(target)
    lines = []
    for f in result.fits:
        where = f"alpha = {f['alpha_deg']:g} deg" if f["alpha_deg"] is not None else "joint"
        coeffs = ", ".join(f"{k} = {v}" for k, v in f["coefficients"].items())
        lines.append(f"{where}: degree {f['degree']}: {coeffs}")
        lines.extend(f"  {note}" for note in f["active_constraints"])
    lines.append(f"wrote {target}")
    return Outcome(result, [target], lines, json={"fits": result.fits})


def predict_from_fits(fits: list[str | Path], aircraft: str | Path | None = None,
                      variant: str = "flight", method: str = "approx",
                      out: str | Path | None = None) -> Outcome:
    """Limit cycles predicted from fitted polynomials over the fitted alpha range."""
    from hp115id.nonlinear.predict import predict_from_fits as predict
    from hp115id.nonlinear.table_fits import read_fits

    if out is not None:
        output(out, (".json",), inputs=tuple(fits))
    rows = predict(aircraft_from(aircraft), variant, [read_fits(f) for f in fits], method)
    result = {"predictions": rows}
    lines = []
    for r in rows:
        if r["exists"]:
            lines.append(f"alpha = {r['alpha_deg']:g} deg: sideslip amplitude "
                         f"{math.degrees(r['sigma_s_rad']):.2f} deg (model "
                         f"{math.degrees(r['model_sigma_s_rad'] or float('nan')):.2f}), bank "
                         f"{math.degrees(r['phi_amp']):.1f} deg")
        else:
            lines.append(f"alpha = {r['alpha_deg']:g} deg: no stable limit cycle")
    return Outcome(result, write_json(result, out), lines, json=result)
