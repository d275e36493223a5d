"""The ``figure`` task: a figure (PNG + SVG) or table (CSV + Markdown) from result files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hp115id.app import Outcome, aircraft_from, labelled
from hp115id.errors import ParameterError

FIGURE_KINDS = ("amplitude", "branch", "envelope", "table2", "extrapolation-table",
                "n3-comparison", "derivatives", "responses", "uncertainty", "residuals",
                "estimates-table", "model-table")


def markdown_table(table: Any) -> str:
    """A pipe table of a data frame (floats to 4 significant digits)."""
    header = "| " + " | ".join(table.columns) + " |\n|" + "---|" * len(table.columns) + "\n"
    body = "".join("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                     for v in row) + " |\n"
                   for row in table.itertuples(index=False))
    return header + body


def _write_table(table: Any, out: Path, float_format: str | None = None) -> list[Path]:
    from hp115id.io import write_text_atomic

    csv, md = out.with_suffix(".csv"), out.with_suffix(".md")
    write_text_atomic(csv, table.to_csv(index=False, float_format=float_format))
    write_text_atomic(md, markdown_table(table))
    return [csv, md]


def figure(kind: str, out: str | Path, sweep_files: list[str] | None = None,
           branch_files: list[str] | None = None,
           extrapolation_files: list[str | Path] | None = None,
           record: str | Path | None = None, approx_file: str | Path | None = None,
           exact_file: str | Path | None = None, title: str = "",
           prediction_files: list[str] | None = None, joint_fit: str | Path | None = None,
           estimate_files: list[str] | None = None, record_files: list[str] | None = None,
           reference: str | Path | None = None, aircraft: str | Path | None = None,
           alpha_deg: float = 21.0, variant: str = "flight") -> Outcome:
    """Draw a figure or table of ``kind`` (:data:`FIGURE_KINDS`) from result files."""
    if kind not in FIGURE_KINDS:
        raise ParameterError(f"figure kind must be one of {', '.join(FIGURE_KINDS)}, "
                             f"got {kind!r}")
    target = Path(out)
    extrapolations = [Path(p) for p in extrapolation_files or []]
    approx = Path(approx_file) if approx_file else None
    exact = Path(exact_file) if exact_file else None
    table = _table(kind, aircraft, alpha_deg, variant, extrapolations, approx, exact,
                   joint_fit, estimate_files, reference)
    if table is not None:
        fmt = "%.4g" if kind in ("table2", "extrapolation-table", "n3-comparison") else None
        written = _write_table(table, target, fmt)
        return Outcome(table, written, [f"wrote {written[0]} and {written[1]}"])
    fig = _figure(kind, labelled(sweep_files), labelled(branch_files), extrapolations,
                  record, approx, exact, title, labelled(prediction_files), estimate_files,
                  record_files, aircraft, variant)
    from hp115id.report.figures import save_figure

    written = save_figure(fig, target)
    return Outcome(None, written, [f"wrote {w}" for w in written])


def _table(kind: str, aircraft: str | Path | None, alpha_deg: float, variant: str,
           extrapolations: list[Path], approx: Path | None, exact: Path | None,
           joint_fit: str | Path | None, estimate_files: list[str] | None,
           reference: str | Path | None) -> Any:
    from hp115id.report import comparison
    from hp115id.report import limitcycle_figures as lf

    if kind == "model-table":
        return comparison.model_table(aircraft_from(aircraft), alpha_deg, variant)
    if kind == "estimates-table":
        return comparison.estimates_table(labelled(estimate_files),
                                          Path(reference) if reference else None)
    if kind == "n3-comparison":
        if joint_fit is None:
            raise ParameterError("figure n3-comparison needs --joint-fit")
        return comparison.n3_comparison(aircraft_from(aircraft), alpha_deg, variant,
                                        Path(joint_fit), labelled(estimate_files))
    if kind == "extrapolation-table":
        if not extrapolations:
            raise ParameterError("figure extrapolation-table needs --extrapolation files")
        return lf.extrapolation_table(extrapolations)
    if kind == "table2":
        if approx is None or exact is None:
            raise ParameterError("figure table2 needs --approx and --exact")
        return lf.table2(approx, exact)
    return None


def _figure(kind: str, sweeps: dict[str, Path], branches: dict[str, Path],
            extrapolations: list[Path], record: str | Path | None, approx: Path | None,
            exact: Path | None, title: str, predictions: dict[str, Path],
            estimate_files: list[str] | None, record_files: list[str] | None,
            aircraft: str | Path | None, variant: str) -> Any:
    from hp115id.report import limitcycle_figures as lf
    from hp115id.report import study_figures as sf

    if kind == "amplitude":
        return lf.amplitude_figure(sweeps, branches, extrapolations, title, predictions)
    if kind == "branch":
        return lf.branch_figure(branches)
    if kind == "envelope":
        if record is None or not extrapolations:
            raise ParameterError("figure envelope needs --record and --extrapolation")
        return lf.envelope_figure(Path(record), extrapolations[0])
    if kind == "derivatives":
        if approx is None:
            raise ParameterError("figure derivatives needs --approx DERIVATIVES.csv")
        return sf.derivatives_figure(approx, aircraft_from(aircraft), variant)
    if kind == "responses":
        if not record_files:
            raise ParameterError("figure responses needs --records LABEL=CSV ...")
        return sf.responses_figure(labelled(record_files))
    if kind == "uncertainty":
        if approx is None:
            raise ParameterError("figure uncertainty needs --approx summary_approx.csv")
        return sf.uncertainty_figure(approx, exact)
    estimates = list(labelled(estimate_files).values())
    if not estimates:
        raise ParameterError("figure residuals needs --estimate LABEL=JSON")
    return sf.residuals_figure(estimates[0])
