"""Tasks that fit the model: ``fit-static`` and ``predict-from-fits`` (tunnel tables) and
``calibrate`` (stated facts)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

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


def calibrate(facts: str | Path | None = None,
              out: str | Path = "data/processed/aircraft_calibrated.toml",
              aircraft: str | Path | None = None, table: str | Path | None = None,
              exact: bool = True,
              observed: list[str | Path] | None = None, free: list[str] | None = None,
              method: str = "approx") -> Outcome:
    """Fit free coefficients to stated facts (a facts file) and/or observed limit-cycle
    amplitudes (``observed``: ``hp115id extrapolate`` results), through the averaging method
    (or exact orbits, ``method``); write the calibrated model (TOML) and, with ``table``, the
    facts table (CSV + Markdown): per fact the stated or observed value, the model's before and
    after (averaging, exact orbits), the residual in tolerances, then the free coefficients.
    ``free`` (``NAME[=START][:LOW:HIGH]``) replaces the file's free coefficients."""
    from hp115id.calibration import FactsFile, observed_facts, parse_free
    from hp115id.calibration import calibrate as fit
    from hp115id.config_files import read_json
    from hp115id.io import write_text_atomic

    if facts is None and not observed:
        raise ParameterError("calibrate: give a FACTS file, --observed extrapolations, or both")
    if method not in ("approx", "exact"):
        raise ParameterError(f"--method must be approx or exact, got {method!r}")
    inputs = tuple(p for p in (facts, *(observed or [])) if p is not None)
    target = output(out, (".toml",), inputs=inputs)
    if table is not None:
        output(table, (".md", ".csv"), "--table")
    facts_file = FactsFile.read(facts) if facts is not None else None
    fact_list = [*(facts_file.fact if facts_file else []),
                 *observed_facts([read_json(p, "extrapolation") for p in observed or []])]
    parsed = [parse_free(item) for item in free or []]
    free_list = [f for f, _ in parsed] or (facts_file.free if facts_file else [])
    starts = {f.name: v for f, v in parsed if v is not None}
    cal = fit(aircraft_from(aircraft), fact_list, free_list, exact=exact, method=method,
              start=starts)
    header = (f"Calibrated by hp115id calibrate {facts or ''} "
              + " ".join(f"--observed {p}" for p in observed or [])
              + f" from {aircraft or 'the bundled HP 115 model'}:\n"
              + "\n".join(f"  {k} = {v['value']:.6g} +- {v['sd']:.2g} (was {v['start']:.6g})"
                          for k, v in cal.parameters.items())
              + f"\n{int(cal.facts['met'].sum())} of {len(cal.facts)} facts met within their "
                "tolerance (see the facts file for each fact's place in the paper).")
    write_text_atomic(target, cal.aircraft.to_toml_text(header))
    written = [target]
    if table is not None:
        written += _facts_table(cal, Path(table))
    return Outcome(cal, written, _calibration_lines(cal, written), json=cal.to_dict())


def _calibration_lines(cal: Any, written: list[Path]) -> list[str]:
    lines = [f"{row.fact}: stated {row.stated:g}, model {row.model:.4g} "
             f"(was {row.model_before:.4g}), residual {row.residual:+.2f} tolerances"
             + ("" if row.met else "  NOT MET") for row in cal.facts.itertuples()]
    lines += [f"{k} = {v['value']:.6g} +- {v['sd']:.2g} (was {v['start']:.6g})"
              for k, v in cal.parameters.items()]
    alone = "no single other fact (the free coefficients cannot meet it)"
    lines += [f"{fact} conflicts with: {', '.join(others) or alone}"
              for fact, others in cal.conflicts.items()]
    lines.append(f"wrote {', '.join(str(w) for w in written)}")
    return lines


def _facts_table(cal: Any, table: Path) -> list[Path]:
    import pandas as pd

    from hp115id.app.figure_tasks import write_table

    frame = cal.facts.rename(columns={
        "stated": "paper", "model_before": "model before", "model": "model (averaging)",
        "model_exact": "model (exact orbit)", "residual": "residual [tolerances]"})
    frame = frame[["fact", "paper", "tolerance", "model before", "model (averaging)",
                   "model (exact orbit)", "residual [tolerances]", "met", "where"]]
    coefficients = pd.DataFrame([
        {"fact": f"free coefficient {name}", "tolerance": p["sd"], "model before": p["start"],
         "model (averaging)": p["value"], "where": f"bounds [{p['low']:g}, {p['high']:g}]"}
        for name, p in cal.parameters.items()])
    both = pd.concat([frame, coefficients], ignore_index=True).astype(object)
    return write_table(both.where(both.notna(), ""), table.with_suffix(".md"))
