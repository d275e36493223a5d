"""The ``figure`` task: a figure (PNG + SVG) or table (CSV + Markdown) from result files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hp115id.app import Outcome, aircraft_from, labelled, read_result, writable
from hp115id.errors import InputFileError, ParameterError

FIGURE_KINDS = ("amplitude", "branch", "envelope", "table2", "extrapolation-table",
                "n3-comparison", "derivatives", "responses", "uncertainty", "residuals",
                "estimates-table", "model-table", "prediction-table", "static-fits",
                "spectra", "histories", "coupling-table", "quintic")


def markdown_table(table: Any) -> str:
    """A pipe table of a data frame (floats to 4 significant digits)."""
    header = "| " + " | ".join(table.columns) + " |\n|" + "---|" * len(table.columns) + "\n"
    body = "".join("| " + " | ".join(_cell(v) for v in row) + " |\n"
                   for row in table.itertuples(index=False))
    return header + body


def _cell(value: Any) -> str:
    """A table cell: floats to 4 significant digits, a missing number as a dash."""
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def write_table(table: Any, out: Path, float_format: str | None = None) -> list[Path]:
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
           alpha_deg: float = 21.0, variant: str = "flight", table: str | Path | None = None,
           fit_files: list[str] | None = None) -> Outcome:
    """Draw a figure or table of ``kind`` (:data:`FIGURE_KINDS`) from result files."""
    if kind not in FIGURE_KINDS:
        raise ParameterError(f"figure kind must be one of {', '.join(FIGURE_KINDS)}, "
                             f"got {kind!r}")
    target = Path(out)
    writable(target.with_suffix(".png"))
    extrapolations = [Path(p) for p in extrapolation_files or []]
    approx = Path(approx_file) if approx_file else None
    exact = Path(exact_file) if exact_file else None
    if kind in ("static-fits", "quintic"):   # figures of a tunnel table and its fits
        from hp115id.report.figures import save_figure

        figure_ = (_static_fits(table, fit_files, alpha_deg) if kind == "static-fits"
                   else _quintic(table, fit_files, prediction_files, alpha_deg))
        written = save_figure(figure_, target)
        return Outcome(None, written, [f"wrote {w}" for w in written])
    if kind == "prediction-table":
        table = _prediction_table(labelled(prediction_files))
    else:
        table = _table(kind, aircraft, alpha_deg, variant, extrapolations, approx, exact,
                       joint_fit, estimate_files, reference)
    if table is not None:
        fmt = "%.4g" if kind in ("table2", "extrapolation-table", "n3-comparison",
                                 "prediction-table") else None
        written = write_table(table, target, fmt)
        return Outcome(table, written, [f"wrote {written[0]} and {written[1]}"])
    fig = _figure(kind, labelled(sweep_files), labelled(branch_files), extrapolations,
                  record, approx, exact, title, labelled(prediction_files), estimate_files,
                  record_files, aircraft, variant)
    from hp115id.report.figures import save_figure

    written = save_figure(fig, target)
    return Outcome(None, written, [f"wrote {w}" for w in written])


def _extrapolations(paths: list[Path]) -> list[Any]:
    from hp115id.limitcycle.envelope import Extrapolation

    return [read_result(Extrapolation, p) for p in paths]


def _estimates(items: list[str] | None) -> dict[str, Any]:
    from hp115id.estimation.result import EstimationResult

    return {label: EstimationResult.read(p) for label, p in labelled(items).items()}


def _table(kind: str, aircraft: str | Path | None, alpha_deg: float, variant: str,
           extrapolations: list[Path], approx: Path | None, exact: Path | None,
           joint_fit: str | Path | None, estimate_files: list[str] | None,
           reference: str | Path | None) -> Any:
    from hp115id.report import comparison
    from hp115id.report import limitcycle_figures as lf

    if kind == "model-table":
        from hp115id.model_summary import model_table

        return model_table(aircraft_from(aircraft), alpha_deg, variant)
    if kind == "estimates-table":
        return comparison.estimates_table(_estimates(estimate_files), _reference(reference))
    if kind == "n3-comparison":
        from hp115id.nonlinear.n3_sources import n3_sources
        from hp115id.nonlinear.table_fits import read_fits

        if joint_fit is None:
            raise ParameterError("figure n3-comparison needs --joint-fit")
        return n3_sources(aircraft_from(aircraft), alpha_deg, variant, read_fits(joint_fit),
                          _estimates(estimate_files))
    if kind == "extrapolation-table":
        if not extrapolations:
            raise ParameterError("figure extrapolation-table needs --extrapolation files")
        return lf.extrapolation_table(_extrapolations(extrapolations))
    if kind == "coupling-table":
        if not extrapolations:
            raise ParameterError("figure coupling-table needs --extrapolation files")
        return lf.coupling_table(_extrapolations(extrapolations))
    if kind == "table2":
        from hp115id.limitcycle.lateral import LimitCycles

        if approx is None or exact is None:
            raise ParameterError("figure table2 needs --approx and --exact")
        return lf.table2(LimitCycles.read(approx), LimitCycles.read(exact))
    return None


def _static_fits(table: str | Path | None, fit_files: list[str] | None, alpha_deg: float
                 ) -> Any:
    """Fig. 6: the tunnel table and its ``COEFFICIENT=fit.json`` files."""
    from hp115id.config_files import read_json
    from hp115id.records.ingest import ingest_static_table
    from hp115id.report.study_figures import static_fits_figure

    fits = labelled(fit_files or [])
    if table is None or not fits:
        raise ParameterError("figure static-fits needs --table TABLE.csv and "
                             "--fit COEFFICIENT=FIT.json ...")
    unknown = sorted(set(fits) - {"CY", "Cl", "Cn"})
    if unknown:
        raise ParameterError(f"figure static-fits: labels must be CY, Cl or Cn, not {unknown}")
    return static_fits_figure(ingest_static_table(table),
                              {k: read_json(p, "fit") for k, p in fits.items()}, alpha_deg)


def _quintic(table: str | Path | None, fit_files: list[str] | None,
             prediction_files: list[str] | None, alpha_deg: float) -> Any:
    """The quintic study: the table's C_n with its ``LABEL=fit.json`` fits and the
    ``LABEL=predictions.json`` amplitudes they predict."""
    from hp115id.config_files import read_json
    from hp115id.records.ingest import ingest_static_table
    from hp115id.report.study_figures import quintic_figure

    if table is None or not fit_files or not prediction_files:
        raise ParameterError("figure quintic needs --table TABLE.csv, --fit LABEL=FIT.json ... "
                             "and --prediction LABEL=JSON ...")
    return quintic_figure(
        ingest_static_table(table),
        {k: read_json(p, "fit") for k, p in labelled(fit_files).items()},
        {k: read_json(p, "predictions") for k, p in labelled(prediction_files).items()},
        alpha_deg)


def _prediction_table(predictions: dict[str, Path]) -> Any:
    """Sideslip and bank amplitudes (deg) against alpha from ``predict-from-fits`` results,
    one pair of columns per label (missing where a fit predicts no limit cycle)."""
    from hp115id.config_files import read_json
    from hp115id.report.limitcycle_figures import prediction_table

    if not predictions:
        raise ParameterError("figure prediction-table needs --predictions LABEL=JSON ...")
    return prediction_table({k: read_json(p, "predictions") for k, p in predictions.items()})


def _branch_file(path: str | Path) -> Any:
    """A branch file: the specialised ``hp115id branch`` CSV (its JSON beside it), or an
    ``hp115id orbits --out FILE.json`` of any model (an :class:`OrbitBranch`)."""
    from hp115id.analysis.branches import OrbitBranch
    from hp115id.config_files import read_json
    from hp115id.limitcycle.continuation import Branch

    source = Path(path)
    if source.suffix.lower() == ".json":
        data = read_json(source, "branch")
        if isinstance(data, dict) and "orbits" in data:
            return OrbitBranch.from_json_object(data, str(source))
    return read_result(Branch, source)


def _reference(path: str | Path | None) -> Any:
    """A published-estimates table (CSV), or None."""
    if path is None:
        return None
    import pandas as pd

    if not Path(path).is_file():
        raise InputFileError(f"{path}: not found (reference data: set HP115ID_REFERENCE_DATA)")
    return pd.read_csv(path)


def _figure(kind: str, sweeps: dict[str, Path], branches: dict[str, Path],
            extrapolations: list[Path], record: str | Path | None, approx: Path | None,
            exact: Path | None, title: str, predictions: dict[str, Path],
            estimate_files: list[str] | None, record_files: list[str] | None,
            aircraft: str | Path | None, variant: str) -> Any:
    from hp115id.report import limitcycle_figures as lf
    from hp115id.report import study_figures as sf

    if kind == "amplitude":
        from hp115id.config_files import read_json
        from hp115id.limitcycle.continuation import Branch
        from hp115id.limitcycle.over_alpha import AlphaSweep

        return lf.amplitude_figure(
            {k: read_result(AlphaSweep, p) for k, p in sweeps.items()},
            {k: read_result(Branch, p) for k, p in branches.items()},
            _extrapolations(extrapolations), title,
            {k: read_json(p, "predictions") for k, p in predictions.items()})
    if kind == "branch":
        from hp115id.limitcycle.continuation import Branch

        found = {k: _branch_file(p) for k, p in branches.items()}
        return lf.branch_figure({k: b for k, b in found.items() if isinstance(b, Branch)},
                                {k: b for k, b in found.items() if not isinstance(b, Branch)})
    if kind == "envelope":
        from hp115id.api import read_record

        if record is None or not extrapolations:
            raise ParameterError("figure envelope needs --record and --extrapolation")
        return lf.envelope_figure(read_record(record), _extrapolations(extrapolations)[0])
    if kind == "derivatives":
        return _derivatives_figure(approx, sweeps, aircraft, variant)
    if kind == "responses":
        from hp115id.api import read_record

        if not record_files:
            raise ParameterError("figure responses needs --records LABEL=CSV ...")
        return sf.responses_figure({k: read_record(p) for k, p in
                                    labelled(record_files).items()}, title)
    if kind == "uncertainty":
        from hp115id.uncertainty import UncertaintyResult

        if approx is None:
            raise ParameterError("figure uncertainty needs --approx summary_approx.csv")
        return sf.uncertainty_figure(read_result(UncertaintyResult, approx),
                                     read_result(UncertaintyResult, exact) if exact else None)
    named = _estimates(estimate_files)
    if not named:
        raise ParameterError(f"figure {kind} needs --estimate LABEL=JSON")
    if kind in ("spectra", "histories"):
        return _estimation_figure(kind, named)
    return sf.residuals_figure(next(iter(named.values())))


def _estimation_figure(kind: str, named: dict[str, Any]) -> Any:
    """The Fourier-domain fit, or the recursive histories with the first result that has no
    history (a batch estimate) as the reference line."""
    from hp115id.report import estimation_figures as ef

    if kind == "spectra":
        return ef.spectra_figure(named)
    recursive = {k: r for k, r in named.items() if "history" in r.extra}
    batch = next((r for r in named.values() if "history" not in r.extra), None)
    if not recursive:
        raise ParameterError("figure histories needs a recursive result (rls, rftr, ekf, ukf)")
    first = next(iter(recursive.values()))
    names = [n for n in first.estimates if not n.endswith("_0") and not n.startswith("bias")]
    return ef.histories_figure(recursive, names[:8], batch)


def _derivatives_figure(table: Path | None, sweeps: dict[str, Path],
                        aircraft: str | Path | None, variant: str) -> Any:
    """Estimates against alpha beside the model's derivatives: from a ``modes`` stage's
    result (``--sweep model=MODES.csv``), or computed here from ``--aircraft``."""
    import numpy as np
    import pandas as pd

    from hp115id.modes_over_alpha import ModeSweep, mode_sweep
    from hp115id.report import study_figures as sf

    if table is None:
        raise ParameterError("figure derivatives needs --approx DERIVATIVES.csv")
    if not Path(table).is_file():
        raise InputFileError(f"{table}: not found (run the derivatives stage first)")
    estimates = pd.read_csv(table)
    if sweeps:
        model = read_result(ModeSweep, next(iter(sweeps.values())))
    else:
        lo, hi = estimates.alpha_deg.min() - 2, estimates.alpha_deg.max() + 2
        model = mode_sweep(aircraft_from(aircraft), variant, np.radians(np.linspace(lo, hi, 100)))
    return sf.derivatives_figure(estimates, model)
