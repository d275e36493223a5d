"""Tables that set our estimates beside published ones (formatting only)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pandas as pd

if TYPE_CHECKING:
    from hp115id.estimation.result import EstimationResult


def estimates_table(estimates: dict[str, EstimationResult],
                    reference: pd.DataFrame | None = None) -> pd.DataFrame:
    """Our estimates (label -> result) beside published ones (a table with ``parameter`` and
    value/se columns, e.g. SIDPAC's example 5.1), one row per parameter."""
    rows: dict[str, dict[str, object]] = {}
    for label, result in estimates.items():
        for name, p in result.estimates.items():
            row = rows.setdefault(name, {"parameter": name})
            row[f"{label}"] = f"{p['value']:.5f}"
            row[f"{label} se (corrected)"] = f"{p['se']:.5f} ({p['se_corrected']:.5f})"
    for label, result in estimates.items():
        for output, stats in result.fit.items():
            row = rows.setdefault(f"R² {output}", {"parameter": f"R² {output}"})
            row[label] = f"{stats['r2']:.4f}"
        for k, (re, im) in enumerate(result.extra.get("eigenvalues") or [], start=1):
            row = rows.setdefault(f"eigenvalue {k} [1/s]", {"parameter": f"eigenvalue {k} [1/s]"})
            row[label] = f"{re:.4f}" + (f" {'+-'[im < 0]} {abs(im):.4f}j" if im else "")
    if reference is not None:
        ref = reference
        value_col, se_col, corr_col = ref.columns[1], ref.columns[2], ref.columns[3]
        for _, r in ref.iterrows():
            row = rows.setdefault(str(r["parameter"]), {"parameter": r["parameter"]})
            row["published"] = f"{r[value_col]:.5f}"
            row["published se (corrected)"] = f"{r[se_col]:.5f} ({r[corr_col]:.5f})"
    return pd.DataFrame(list(rows.values())).fillna("")
