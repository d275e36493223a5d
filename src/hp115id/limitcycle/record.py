"""Extrapolating a record file: read one channel (SI), extrapolate, and compare with the true
terminal amplitude when the record came from the simulator (its JSON sidecar names the model).

Records are read by ``hp115id.records`` (a CSV whose headers carry units, ``beta[rad]`` or
``beta[deg]``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.errors import InputFileError
from hp115id.limitcycle.envelope import Extrapolation, extrapolate


def read_channel(path: Path, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and one channel in SI units from a CSV with unit headers (read by the records
    layer's reader: its errors name the file, line and column)."""
    from hp115id.records.readers import read_unit_csv

    if not Path(path).is_file():
        raise InputFileError(f"{path}: record not found")
    raw = read_unit_csv(str(path), {}, {})
    if channel not in raw.channels:
        raise InputFileError(f"{path}: no column for channel {channel!r} (channels: "
                             f"{', '.join(raw.channels)})")
    found = raw.channels[channel]
    return np.asarray(found.time_s, dtype=float), np.asarray(found.values, dtype=float)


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
        from hp115id.config_files import number

        meta["alpha_deg"] = number(sidecar["alpha_deg"], f"{path.with_suffix('.json')}: "
                                   "alpha_deg")
    meta["equations"] = sidecar.get("coupled", {}).get("equations", "paper")
    if meta["equations"] != "paper" and t[-1] - t[0] > 120.0:
        # a coupled record has no exact orbit of the paper's equations to compare with: its
        # own last 60 s (steady by then) give the terminal amplitude it reached
        end = t >= t[-1] - 60.0
        steady = steady_amplitude(t[end], x[end])
        meta["sigma_end"], meta["sigma_end_sd"] = steady.amplitude, steady.amplitude_sd
        meta["frequency_end_hz"] = steady.frequency_hz
    theory = theory_envelope(sidecar, result, float(t[-1])) if channel == "beta" else None
    return dataclasses.replace(result, meta=meta, theory=theory)


def _sidecar(path: Path) -> dict[str, Any]:
    sidecar = path.with_suffix(".json")
    try:
        return dict(json.loads(sidecar.read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return {}


def _record_model(meta: dict[str, Any]) -> Any:
    """The lateral dynamics of a simulated record's model (from its sidecar), or ``None``
    (no model file, not a constant-alpha record, or flown with equations other than the
    paper's)."""
    model_file = meta.get("aircraft_file")
    if (not model_file or meta.get("alpha_schedule") or meta.get("coupled")
            or not Path(model_file).is_file()):
        return None
    from hp115id.aircraft import Aircraft

    aircraft = Aircraft.from_toml(model_file)
    return aircraft.at(math.radians(meta["alpha_deg"]), meta["variant"]).dynamics()


def theory_envelope(meta: dict[str, Any], result: Extrapolation, t_end_s: float
                    ) -> dict[str, Any] | None:
    """The averaging theory's envelope (Eqs. 13, 14) of a simulated record's model, from the
    record's envelope at a tenth of its length up to 98.5 % of the stable cycle (Fig. 11)."""
    from hp115id.limitcycle.averaging import average, envelope
    from hp115id.limitcycle.operator import OddOperator

    dyn = _record_model(meta)
    if dyn is None:
        return None
    averaged = average(OddOperator.from_quartic(dyn.quartic()))
    times, amps = result.samples.time_s, result.samples.amplitude
    if averaged.stable is None or len(times) == 0:
        return None
    top = 0.985 * averaged.stable.sigma_s
    start = int(np.argmax(times > 0.1 * t_end_s))
    sigma_1, t_1 = float(amps[start]), float(times[start])
    if not 0 < sigma_1 < top:
        return None
    env = envelope(averaged, sigma_1, top)
    return {"t_1_s": t_1, "sigma_rad": env.sigma.tolist(),
            "time_eq13_s": env.time_eq13_s.tolist(), "time_eq14_s": env.time_eq14_s.tolist()}


def true_terminal_amplitude(meta: dict[str, Any]) -> float | None:
    """First-harmonic sideslip amplitude of the exact stable orbit for a simulated record's
    model (from its sidecar ``meta``), or ``None`` (no model file, not a constant-alpha record,
    no cycle)."""
    from hp115id.limitcycle.lateral import predict_exact

    dyn = _record_model(meta)
    if dyn is None:
        return None
    stable = predict_exact(dyn).stable
    return stable.sigma_s_rad if stable else None


@dataclasses.dataclass(frozen=True)
class SteadyAmplitude:
    """First-harmonic amplitude of a steady oscillation, by :func:`steady_amplitude`.

    Attributes
    ----------
    amplitude, amplitude_sd : float
        First-harmonic amplitude and its standard error (the channel's unit).
    frequency_hz, frequency_sd_hz : float
        Its frequency and standard error.
    """

    amplitude: float
    amplitude_sd: float
    frequency_hz: float
    frequency_sd_hz: float


def steady_amplitude(t: np.ndarray, x: np.ndarray, harmonics: int = 3) -> SteadyAmplitude:
    """Fit ``c + sum_k (a_k cos k w t + b_k sin k w t)`` (odd ``k <= harmonics``) to a steady
    periodic record by nonlinear least squares in ``w`` (started from the FFT peak); the first
    harmonic's amplitude ``sqrt(a_1^2 + b_1^2)`` with its standard error (residuals white)."""
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float) - float(t[0])
    x = np.asarray(x, dtype=float)
    ks = np.arange(1, harmonics + 1, 2)

    def design(w: float) -> np.ndarray:
        return np.column_stack([np.ones_like(t), *[f(k * w * t) for k in ks
                                                   for f in (np.cos, np.sin)]])

    def residual(p: np.ndarray) -> np.ndarray:
        X = design(p[0])
        return np.asarray(X @ p[1:] - x)

    w0 = 2 * math.pi * dominant_frequency_hz(t, x)
    linear = np.linalg.lstsq(design(w0), x, rcond=None)[0]
    fit = least_squares(residual, np.concatenate([[w0], linear]), x_scale="jac")
    J = fit.jac
    dof = max(len(x) - J.shape[1], 1)
    cov = np.linalg.pinv(J.T @ J) * float(fit.fun @ fit.fun) / dof
    a, b = fit.x[2], fit.x[3]
    amplitude = math.hypot(a, b)
    grad = np.zeros(len(fit.x))
    grad[2], grad[3] = a / amplitude, b / amplitude
    return SteadyAmplitude(amplitude, math.sqrt(float(grad @ cov @ grad)),
                           fit.x[0] / (2 * math.pi), math.sqrt(cov[0, 0]) / (2 * math.pi))
