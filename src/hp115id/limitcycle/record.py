"""Extrapolating a record file: read one channel (SI), extrapolate, and compare with the true
terminal amplitude when the record came from the simulator (its JSON sidecar names the model).

The full ingest stage (units, validation, provenance) is ``hp115id.records``; this module reads
only what it needs: a CSV whose headers carry units (``beta[rad]`` or ``beta[deg]``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id.errors import InputFileError
from hp115id.limitcycle.envelope import Extrapolation, extrapolate

ANGLE_SCALE = {"rad": 1.0, "deg": math.pi / 180, "rad/s": 1.0, "dps": math.pi / 180,
               "deg/s": math.pi / 180}


def read_channel(path: Path, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and one channel in SI units from a CSV with unit headers."""
    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        raise InputFileError(f"{path}: record not found") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not a readable CSV ({exc})") from None
    columns = {str(c).split("[")[0].strip(): str(c) for c in frame.columns}
    if "time" not in columns:
        raise InputFileError(f"{path}: no 'time[s]' column (columns: {list(frame.columns)})")
    if channel not in columns:
        raise InputFileError(f"{path}: no column for channel {channel!r} "
                             f"(columns: {list(frame.columns)})")
    header = columns[channel]
    unit = header[header.find("[") + 1:header.rfind("]")] if "[" in header else ""
    if unit not in ANGLE_SCALE:
        raise InputFileError(f"{path}: column {header!r}: unit {unit!r} not one of "
                             f"{sorted(ANGLE_SCALE)}")
    t = pd.to_numeric(frame[columns["time"]], errors="coerce").to_numpy(float)
    x = pd.to_numeric(frame[header], errors="coerce").to_numpy(float) * ANGLE_SCALE[unit]
    bad = ~(np.isfinite(t) & np.isfinite(x))
    if bad.any():
        row = int(np.argmax(bad)) + 2
        raise InputFileError(f"{path}, line {row}: non-numeric, NaN or infinite value")
    return t, x


def dominant_frequency_hz(t: np.ndarray, x: np.ndarray) -> float:
    """Frequency of the largest FFT peak of the mean-removed record (Hz)."""
    dt = float(t[1] - t[0])
    spectrum = np.abs(np.fft.rfft(x - x.mean()))
    freqs = np.fft.rfftfreq(len(x), dt)
    spectrum[0] = 0.0
    return float(freqs[int(np.argmax(spectrum))])


def extrapolate_record(path: Path, channel: str = "beta",
                       lowpass_hz: float | None = None) -> Extrapolation:
    """Extrapolate one channel of a record; its ``meta`` names the record, channel and
    low-pass and adds ``sigma_s_true`` for simulated records (``alpha_deg`` and ``variant``
    when the sidecar gives them)."""
    t, x = read_channel(path, channel)
    if lowpass_hz is None:
        lowpass_hz = 3.0 * dominant_frequency_hz(t, x)
    result = extrapolate(t, x, lowpass_hz=lowpass_hz)
    sidecar = _sidecar(path)
    meta: dict[str, Any] = {
        "record": str(path), "channel": channel, "lowpass_hz": lowpass_hz,
        "sigma_s_true": true_terminal_amplitude(sidecar) if channel == "beta" else None,
        "variant": sidecar.get("variant")}
    if sidecar.get("alpha_deg") is not None:
        meta["alpha_deg"] = sidecar["alpha_deg"]
    return dataclasses.replace(result, meta=meta)


def _sidecar(path: Path) -> dict[str, Any]:
    sidecar = path.with_suffix(".json")
    try:
        return dict(json.loads(sidecar.read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return {}


def true_terminal_amplitude(meta: dict[str, Any]) -> float | None:
    """First-harmonic sideslip amplitude of the exact stable orbit for a simulated record's
    model (from its sidecar ``meta``), or ``None`` (no model file, not a constant-alpha record,
    no cycle)."""
    model_file = meta.get("aircraft_file")
    if not model_file or meta.get("alpha_schedule") or not Path(model_file).is_file():
        return None
    from hp115id.aircraft import Aircraft
    from hp115id.dynamics import LateralDynamics
    from hp115id.limitcycle.lateral import predict_exact

    aircraft = Aircraft.from_toml(model_file)
    dyn = LateralDynamics.from_condition(aircraft.at(math.radians(meta["alpha_deg"]),
                                                     meta["variant"]))
    stable = predict_exact(dyn).stable
    return stable.sigma_s_rad if stable else None
