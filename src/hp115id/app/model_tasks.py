"""Tasks on the linear model: ``model`` (one alpha), ``modes`` (against alpha), ``plot-modes``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hp115id.app import (
    DEG,
    Outcome,
    aircraft_from,
    count,
    finite,
    labelled,
    output,
    read_result,
    writable,
    write_json,
    write_table_result,
)
from hp115id.errors import ParameterError
from hp115id.model_summary import format_summary, model_summary


def model(aircraft: str | Path | None = None, alpha_deg: float = 19.0,
          variant: str = "flight", out: str | Path | None = None) -> Outcome:
    """The model at one alpha: the numbers of Eqs. (1a)-(1e), the quartic, the modes."""
    if out is not None:
        output(out, (".json",))
    summary = model_summary(aircraft_from(aircraft), finite(alpha_deg, "--alpha-deg") * DEG,
                            variant)
    return Outcome(summary, write_json(summary, out), format_summary(summary), json=summary)


def modes(out: str | Path, aircraft: str | Path | None = None, variant: str = "flight",
          alpha_deg_from: float = 2.0, alpha_deg_to: float = 32.0, points: int = 61,
          quiet: bool = False) -> Outcome:
    """Linear modes against alpha (the paper's Fig. 12), written as CSV."""
    from hp115id.modes_over_alpha import mode_sweep

    output(out, (".csv",))
    count(points, "--points", 2)
    finite(alpha_deg_from, "--alpha-deg-from")
    finite(alpha_deg_to, "--alpha-deg-to")
    sweep = mode_sweep(aircraft_from(aircraft), variant,
                       np.linspace(alpha_deg_from, alpha_deg_to, points) * DEG,
                       progress=not quiet)
    written = write_table_result(sweep, out)
    zero = sweep.divergence_alpha_deg()
    where = f"{zero:.2f} deg" if zero is not None else "not in range"
    return Outcome(sweep, written,
                   [f"wrote {out}; Dutch-roll damping crosses zero at {where}"])


def plot_modes(sweeps: list[str], out: str | Path, records: list[str] | None = None,
               t_start: float = 0.0, methods: list[str] | None = None,
               aircraft: str | Path | None = None) -> Outcome:
    """Dutch-roll frequency and damping against alpha from ``modes`` CSVs (Fig. 12), with the
    root of each free-oscillation record (``LABEL=CSV``, from ``t_start`` s; its alpha and
    variant from the record's JSON sidecar) by each of ``methods``: ``timevector`` (the
    phasor fit, the default) and ``oe`` (output error on the paper's linear model of
    ``aircraft``), with error bars of two standard deviations."""
    chosen = list(methods or ["timevector"])
    unknown = [m for m in chosen if m not in ("timevector", "oe")]
    if unknown:
        raise ParameterError(f"--method must be timevector or oe, got {unknown}")
    from hp115id.modes_over_alpha import ModeSweep
    from hp115id.report.figures import mode_sweep_figure, save_figure

    writable(Path(out).with_suffix(".png"))
    results = {label: read_result(ModeSweep, path) for label, path in labelled(sweeps).items()}
    points = [_record_root(label, Path(path), t_start, method, aircraft)
              for label, path in labelled(records or []).items() for method in chosen]
    written = save_figure(mode_sweep_figure(results, points), out)
    return Outcome(points, written, [f"wrote {w}" for w in written])


def _record_root(label: str, path: Path, t_start: float, method: str = "timevector",
                 aircraft: str | Path | None = None) -> dict[str, Any]:
    from hp115id.api import read_record
    from hp115id.config_files import read_json
    from hp115id.estimation.record_roots import output_error_root
    from hp115id.estimation.time_vector import free_oscillation_root

    sidecar = path.with_suffix(".json")
    meta = read_json(sidecar, "record sidecar") if sidecar.is_file() else {}
    if "alpha_deg" not in meta:
        raise ParameterError(f"{path}: plot-modes --records needs the record's trim alpha "
                             f"in its sidecar {sidecar} ('alpha_deg')")
    from hp115id.config_files import number

    meta["alpha_deg"] = number(meta["alpha_deg"], f"{sidecar}: alpha_deg")
    frame = read_record(path).frame
    if method == "oe":
        fc = aircraft_from(aircraft).at(alpha_deg=float(meta["alpha_deg"]),
                                        variant=str(meta.get("variant", "flight")))
        root = output_error_root(frame, fc)  # the whole record: input and free oscillation
    else:
        root = free_oscillation_root(frame, t_start)
    return {"label": label, "alpha_deg": float(meta["alpha_deg"]), "method": method,
            "variant": str(meta.get("variant", "")), **root}
