"""The ingest stage: raw file -> TimeHistory or StaticTable -> files under data/processed.

:func:`ingest_time_history` picks the reader (``auto`` by extension and content), applies the
column map and units, validates, puts digitized channels on a common uniform grid, records
provenance, and the result's ``write`` puts CSV + JSON atomically. Nothing is written when
any check fails; the raw file is only read.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id._version import __version__
from hp115id.errors import InputFileError
from hp115id.io import sha256_of
from hp115id.records import resample
from hp115id.records.formats import read_raw_channels
from hp115id.records.readers import RawChannels
from hp115id.records.timehistory import StaticTable, TimeHistory
from hp115id.records.validate import check_gaps, check_length, check_required, read_text


@dataclass(frozen=True)
class IngestOptions:
    """How to read one raw file.

    Attributes
    ----------
    format : str
        One of :data:`hp115id.records.formats.FORMATS`.
    mapping : dict
        Raw column (header name, 1-based column number or dataset name) -> standard channel.
    units : dict
        Raw column or channel -> unit, where the file does not say (or says wrongly).
    dt_s : float, optional
        Resample onto this uniform step (s); digitized data default to the median spacing of
        the densest channel.
    max_gap_s : float, optional
        Largest gap allowed between raw samples (s); default 10 x the median step.
    require : tuple of str
        Channels that must be present (e.g. ``beta, p, r, phi`` for a lateral record).
    min_samples : int
        Shortest record accepted.
    preset : str, optional
        A known file layout (:mod:`hp115id.records.presets`: ``sidpac``), under ``mapping``
        and ``units``.
    """

    format: str = "auto"
    mapping: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    dt_s: float | None = None
    max_gap_s: float | None = None
    require: tuple[str, ...] = ()
    min_samples: int = 10
    preset: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"format": self.format, "preset": self.preset,
                "map": dict(sorted(self.mapping.items())),
                "units": dict(sorted(self.units.items())), "dt_s": self.dt_s,
                "max_gap_s": self.max_gap_s, "require": list(self.require),
                "min_samples": self.min_samples}


def read_raw(path: str, options: IngestOptions) -> RawChannels:
    """Dispatch to the reader of the options' format (:mod:`hp115id.records.formats`)."""
    return read_raw_channels(path, options.format, options.mapping, options.units,
                             options.preset)


def ingest_time_history(src: str | Path, options: IngestOptions | None = None) -> TimeHistory:
    """Read, validate and (if needed) resample one record."""
    options = options or IngestOptions()
    path = str(src)
    with ThreadPoolExecutor(max_workers=1) as pool:
        # the provenance's sha256 is computed while the file is parsed (hashlib releases the
        # GIL): a tenth of a second per 100 MB that would otherwise come after the parse
        digest = pool.submit(sha256_of, path)
        return _ingest(path, options, digest)


def _ingest(path: str, options: IngestOptions, digest: Future[str]) -> TimeHistory:
    raw = read_raw(path, options)
    channels = {k: v for k, v in raw.channels.items() if k != "time"}
    if not channels:
        raise InputFileError(f"{path}: no data channels besides time")
    check_required(list(channels), options.require, path)
    resampling: dict[str, Any] = {}
    if raw.uniform:
        t = raw.channels["time"].time_s if "time" in raw.channels else \
            next(iter(channels.values())).time_s
        check_length(len(t), path, options.min_samples)
        step = float(np.median(np.diff(t)))
        max_gap = options.max_gap_s if options.max_gap_s is not None else 10 * step
        largest = check_gaps(t, path, 2 if raw.reader == "csv" else 1, max_gap)
        uniform = np.allclose(np.diff(t), step, rtol=1e-6, atol=1e-9)
        if uniform and options.dt_s is None:
            frame = pd.DataFrame({"time": t, **{k: v.values for k, v in channels.items()}})
        else:
            dt = options.dt_s or step
            grid = resample.common_grid({k: (t[0], t[-1]) for k in channels}, dt, path)
            frame = pd.DataFrame({"time": grid, **{k: resample.interpolate(t, v.values, grid)
                                                    for k, v in channels.items()}})
            resampling = {"method": "pchip", "dt_s": dt, "largest_gap_s": largest,
                          "interpolation_rms": {k: resample.leave_out_error(t, v.values)
                                                for k, v in channels.items()}}
    else:
        for _name, ch in channels.items():
            check_length(len(ch.time_s), f"{path}, dataset {ch.source!r}", 2)
        spans = {k: (float(v.time_s[0]), float(v.time_s[-1])) for k, v in channels.items()}
        densest = min(float(np.median(np.diff(v.time_s))) for v in channels.values())
        dt = options.dt_s or densest
        grid = resample.common_grid(spans, dt, path)
        check_length(len(grid), path, options.min_samples)
        gaps = {k: float(np.max(np.diff(v.time_s))) for k, v in channels.items()}
        if options.max_gap_s is not None:
            for _k, v in channels.items():
                check_gaps(v.time_s, f"{path}, dataset {v.source!r}", 1, options.max_gap_s)
        frame = pd.DataFrame({"time": grid, **{k: resample.interpolate(v.time_s, v.values, grid)
                                                for k, v in channels.items()}})
        resampling = {"method": "pchip", "dt_s": dt, "largest_gap_s": max(gaps.values()),
                      "largest_gap_by_channel_s": gaps,
                      "interpolation_rms": {k: resample.leave_out_error(v.time_s, v.values)
                                            for k, v in channels.items()}}
    units = {"time": "s", **{k: v.unit_si for k, v in channels.items()}}
    provenance = {"source": path, "sha256": digest.result(), "reader": raw.reader,
                  "options": options.to_dict(), "package": f"hp115id {__version__}",
                  "columns": {k: v.source for k, v in channels.items()}, **raw.notes}
    return TimeHistory(frame=frame, units=units, provenance=provenance, resampling=resampling)


def ingest_static_table(src: str | Path, options: IngestOptions | None = None) -> StaticTable:
    """A tunnel table: ``alpha``, ``beta`` and coefficients ``CY, Cl, Cn`` (body axes)."""

    options = options or IngestOptions(format="csv")
    path = str(src)
    frame = _read_table(path, options)
    coeffs = [c for c in ("CY", "Cl", "Cn") if c in frame.columns]
    for needed in ("alpha", "beta"):
        if needed not in frame.columns:
            raise InputFileError(f"{path}: static table needs an {needed!r} column "
                                 "(e.g. alpha[deg])")
    if not coeffs:
        raise InputFileError(f"{path}: static table has none of the columns CY, Cl, Cn")
    counts = frame.groupby("alpha").size()
    if counts.min() < 3:
        alpha = float(counts.index[int(np.argmin(counts.to_numpy()))])
        raise InputFileError(f"{path}: only {int(counts.min())} points at alpha = "
                             f"{math.degrees(alpha):g} deg (need >= 3 per alpha)")
    sidecar = Path(path).with_suffix(".json")
    reference: dict[str, float] = {}
    if sidecar.is_file():
        from hp115id.config_files import number, read_json

        meta = read_json(sidecar, "table sidecar")
        for key in ("reference_area_m2", "reference_span_m"):
            if isinstance(meta, dict) and key in meta:
                reference[key] = number(meta[key], f"{sidecar}: {key}")
    provenance = {"source": path, "sha256": sha256_of(path), "reader": "static-csv",
                  "options": options.to_dict(), "package": f"hp115id {__version__}"}
    return StaticTable(frame[["alpha", "beta", *coeffs]].reset_index(drop=True), reference,
                       provenance)


def _read_table(path: str, options: IngestOptions) -> pd.DataFrame:
    import io

    from hp115id.records.readers import resolve, to_si
    from hp115id.records.units import split_header
    from hp115id.records.validate import numeric_columns

    text = read_text(path)
    try:
        table = pd.read_csv(io.StringIO(text), dtype=str, skipinitialspace=True,
                            keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputFileError(f"{path}: not a readable CSV table ({exc})".replace("\n", " ")) \
            from None
    numeric = numeric_columns(table, path, first_line=2)
    out = {}
    for header in table.columns:
        base, unit = split_header(str(header))
        name, unit = resolve(base, unit, options.mapping, options.units, path)
        values, _ = to_si(numeric[header].to_numpy(), unit, name, path)
        out[name] = values
    return pd.DataFrame(out)


def ingest_one(src: str | Path, out: str | Path, options: IngestOptions,
               compat: bool = False, kinematics: str = "euler"
               ) -> tuple[Path, dict[str, Any] | None]:
    """Ingest one file (``format = "static"`` for a tunnel table) and write it; the lateral
    compatibility report is added to the sidecar and returned when ``compat``."""
    from hp115id.records.compat import check_lateral

    if options.format == "static":
        table = ingest_static_table(src, options)
        return table.write(out), None
    th = ingest_time_history(src, options)
    report = check_lateral(th, kinematics) if compat else None
    if report is not None:
        th.provenance["compatibility"] = report
    return th.write(out), report


def ingest_config(config: str | Path, progress: bool = False) -> list[Path]:
    """Every ``[[ingest]]`` entry of a pipeline TOML: ``src, out`` and optionally ``format,
    map = {COL = CHANNEL}, units = {COL = UNIT}, dt, max_gap, require = [...]``. Paths are
    relative to the TOML's folder, ``${HP115ID_REFERENCE_DATA}`` expands."""
    import os

    from tqdm import tqdm

    from hp115id.config_files import read_toml

    path = Path(config)
    raw = read_toml(path, "pipeline")
    entries = raw.get("ingest")
    if not isinstance(entries, list) or not entries:
        raise InputFileError(f"{path}: no [[ingest]] entries")
    reference = os.environ.get("HP115ID_REFERENCE_DATA", "../shared/reference-data")
    written = []
    for i, entry in enumerate(tqdm(entries, desc="ingest", disable=not progress), 1):
        where = f"{path}, ingest entry {i}"
        try:
            src = str(entry["src"]).replace("${HP115ID_REFERENCE_DATA}", reference)
            out = Path(str(entry["out"]))
        except (KeyError, TypeError):
            raise InputFileError(f"{where}: needs 'src' and 'out'") from None
        options = IngestOptions(
            format=str(entry.get("format", "auto")),
            mapping={str(k): str(v) for k, v in dict(entry.get("map", {})).items()},
            units={str(k): str(v) for k, v in dict(entry.get("units", {})).items()},
            dt_s=entry.get("dt"), max_gap_s=entry.get("max_gap"),
            require=tuple(entry.get("require", ())),
        )
        base = path.parent
        src_path = Path(src) if Path(src).is_absolute() else base / src
        out_path = out if out.is_absolute() else base / out
        sidecar, _ = ingest_one(src_path, out_path, options)
        written += [out_path, sidecar]
    return written
