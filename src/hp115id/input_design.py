"""Input design: orthogonal, phase-optimized multisines (SIDPAC's ``mkmsswp`` idea).

The harmonics ``k / T`` of the record length ``T`` that fall in the band are dealt out to the
controls in turn, so each control has its own frequencies and the inputs are mutually
orthogonal over the record (their inner products vanish to rounding). Each control's phases
are chosen for a low relative peak factor ``RPF = (max u - min u) / (2 sqrt(2) rms u)`` (1 for
a single sinusoid): Schroeder phases to start, then the clipping iteration of Van der Ouderaa,
Schoukens and Renneboog (clip the peaks, keep the phases of the clipped signal's harmonics),
then a smooth minimisation of a high norm of the signal. Amplitudes are flat over each
control's harmonics and scaled so the largest deflection is the amplitude asked for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import minimize

from hp115id.errors import ParameterError
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]
#: control name -> the record channel it drives
CHANNELS = {"aileron": "da", "rudder": "dr", "elevator": "de"}


def relative_peak_factor(u: FloatArray) -> float:
    """``(max u - min u) / (2 sqrt(2) rms u)``: 1 for a sinusoid, about 1.4-1.7 for
    multisines with Schroeder phases."""
    rms = float(np.sqrt(np.mean(np.square(u))))
    return float((np.max(u) - np.min(u)) / (2.0 * math.sqrt(2.0) * rms))


@dataclass(frozen=True, repr=False)
class MultisineDesign(Result):
    """Orthogonal multisine inputs, one per control.

    Attributes
    ----------
    controls : tuple of str
        ``aileron``, ``rudder``, ``elevator``.
    time_s : ndarray
        Sample times over one record (s).
    signals_rad : ndarray, shape (controls, samples)
        The deflections (rad).
    harmonics : dict
        Control -> the harmonic numbers k (frequency k / T) it carries.
    phases_rad : dict
        Control -> the phase of each of its harmonics (rad).
    duration_s : float
        Record length T (s): the lowest frequency resolution is 1 / T.
    """

    controls: tuple[str, ...]
    time_s: FloatArray
    signals_rad: FloatArray
    harmonics: dict[str, list[int]]
    phases_rad: dict[str, list[float]]
    duration_s: float

    def frequencies_hz(self, control: str) -> list[float]:
        """The frequencies of a control's harmonics (Hz)."""
        return [k / self.duration_s for k in self.harmonics[control]]

    def relative_peak_factors(self) -> dict[str, float]:
        """Each control's relative peak factor."""
        return {c: relative_peak_factor(u) for c, u in zip(self.controls, self.signals_rad,
                                                           strict=True)}

    def orthogonality(self) -> float:
        """The largest normalised inner product of two different inputs (0: orthogonal)."""
        u = self.signals_rad
        norms = np.sqrt(np.sum(u * u, axis=1))
        worst = 0.0
        for i in range(len(u)):
            for j in range(i + 1, len(u)):
                worst = max(worst, abs(float(u[i] @ u[j])) / float(norms[i] * norms[j]))
        return worst

    def to_frame(self) -> pd.DataFrame:
        """``time`` (s) and one column per record channel (``da``, ``dr``, ...) in rad."""
        frame = pd.DataFrame({"time": self.time_s})
        for control, u in zip(self.controls, self.signals_rad, strict=True):
            frame[CHANNELS[control]] = u
        return frame

    def write(self, path: str | Path) -> None:
        """CSV ``time[s],da[deg],dr[deg]``: a table ``hp115id simulate --input table`` flies."""
        from hp115id.io import atomic_write

        frame = self.to_frame()
        table = pd.DataFrame({"time[s]": frame["time"]})
        for column in frame.columns[1:]:
            table[f"{column}[deg]"] = np.degrees(frame[column])
        with atomic_write(path) as handle:
            table.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")

    def to_dict(self) -> dict[str, Any]:
        """Controls, frequencies, phases, relative peak factors, orthogonality."""
        return {"controls": list(self.controls), "duration_s": self.duration_s,
                "frequencies_hz": {c: self.frequencies_hz(c) for c in self.controls},
                "phases_rad": self.phases_rad,
                "relative_peak_factor": self.relative_peak_factors(),
                "orthogonality": self.orthogonality(),
                "amplitude_deg": {c: float(np.degrees(np.max(np.abs(u))))
                                  for c, u in zip(self.controls, self.signals_rad,
                                                  strict=True)}}

    def plot(self, ax: Any = None) -> Any:
        """The inputs against time (deg)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.5))
        rpf = self.relative_peak_factors()
        for control, u in zip(self.controls, self.signals_rad, strict=True):
            ax.plot(self.time_s, np.degrees(u), lw=1, label=f"{control} (RPF {rpf[control]:.3f})")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("deflection [deg]")
        ax.set_title("orthogonal phase-optimized multisines")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        return figure_of(ax)

    def __repr__(self) -> str:
        rpf = ", ".join(f"{c} {v:.3f}" for c, v in self.relative_peak_factors().items())
        return (f"MultisineDesign({len(self.time_s)} samples over {self.duration_s:g} s; "
                f"RPF {rpf}; orthogonality {self.orthogonality():.1e})")


def _signal(t: FloatArray, k: np.ndarray, phases: np.ndarray, period: float) -> FloatArray:
    return np.cos(2 * np.pi * np.outer(t, k) / period + phases).sum(axis=1)


def _optimise_phases(t: FloatArray, k: np.ndarray, period: float, iterations: int
                     ) -> np.ndarray:
    """Phases of unit-amplitude harmonics ``k`` for a low peak factor."""
    n = len(k)
    phases = -np.pi * np.arange(n) * (np.arange(n) + 1) / n  # Schroeder
    basis = np.exp(2j * np.pi * np.outer(t, k) / period)
    best, best_rpf = phases, relative_peak_factor(_signal(t, k, phases, period))
    for _ in range(iterations):  # clip the peaks, keep the phases of what is left
        u = _signal(t, k, phases, period)
        level = 0.9 * np.max(np.abs(u))
        clipped = np.clip(u, -level, level)
        phases = np.angle(basis.conj().T @ clipped)
        rpf = relative_peak_factor(_signal(t, k, phases, period))
        if rpf < best_rpf:
            best, best_rpf = phases, rpf

    def high_norm(p: np.ndarray) -> float:
        u = _signal(t, k, p, period)
        return float(np.mean(u ** 16) ** (1 / 16))

    polished = minimize(high_norm, best, method="L-BFGS-B", options={"maxiter": 300}).x
    if relative_peak_factor(_signal(t, k, polished, period)) < best_rpf:
        best = polished
    return np.asarray(np.mod(best + np.pi, 2 * np.pi) - np.pi)


def design_multisine(controls: Sequence[str] = ("aileron", "rudder"),
                     band_hz: tuple[float, float] = (0.1, 1.5), duration_s: float = 20.0,
                     dt_s: float = 0.02, amplitude_deg: float | Sequence[float] = 2.0,
                     iterations: int = 300) -> MultisineDesign:
    """Orthogonal phase-optimized multisine inputs.

    Parameters
    ----------
    controls : sequence of str
        Which controls (``aileron``, ``rudder``, ``elevator``), each with its own harmonics.
    band_hz : (float, float)
        The frequency band (Hz).
    duration_s : float
        Record length T (s); the frequencies are the harmonics k / T in the band.
    dt_s : float
        Sample interval (s).
    amplitude_deg : float or sequence of float
        The largest deflection of each control (deg).
    iterations : int
        Clipping iterations of the phase optimisation.

    Returns
    -------
    MultisineDesign
    """
    controls = tuple(controls)
    unknown = [c for c in controls if c not in CHANNELS]
    if not controls or unknown or len(set(controls)) != len(controls):
        raise ParameterError(f"--channels: each of {', '.join(CHANNELS)} at most once, got "
                             f"{', '.join(controls) or 'none'}")
    low, high = band_hz
    if not (0 < low < high and math.isfinite(high)):
        raise ParameterError(f"--band {low}:{high}: need 0 < low < high (Hz)")
    if not (duration_s > 0 and dt_s > 0 and math.isfinite(duration_s / dt_s)):
        raise ParameterError("--duration and --dt must be positive numbers")
    if high >= 0.5 / dt_s:
        raise ParameterError(f"--band: {high:g} Hz is above the Nyquist frequency of "
                             f"--dt {dt_s:g} s ({0.5 / dt_s:g} Hz)")
    samples = round(duration_s / dt_s)
    if samples > 10_000_000:
        raise ParameterError(f"--duration/--dt: {samples} samples is too many")
    amplitudes = np.broadcast_to(np.asarray(amplitude_deg, dtype=float), (len(controls),))
    if not np.all(np.isfinite(amplitudes) & (amplitudes > 0)):
        raise ParameterError(f"--amplitude must be positive numbers (deg), got {amplitude_deg}")
    k_all = np.arange(math.ceil(low * duration_s - 1e-9), math.floor(high * duration_s + 1e-9)
                      + 1)
    if len(k_all) < 2 * len(controls):
        raise ParameterError(f"--band {low:g}:{high:g} Hz over {duration_s:g} s holds "
                             f"{len(k_all)} harmonics: too few for {len(controls)} controls "
                             "(at least two each); widen the band or lengthen the record")
    t: FloatArray = np.arange(samples, dtype=float) * dt_s
    signals, harmonics, phases = [], {}, {}
    for j, control in enumerate(controls):
        k = k_all[j::len(controls)]
        p = _optimise_phases(t, k, duration_s, iterations)
        u = _signal(t, k, p, duration_s)
        signals.append(math.radians(float(amplitudes[j])) * u / np.max(np.abs(u)))
        harmonics[control] = [int(v) for v in k]
        phases[control] = [float(v) for v in p]
    return MultisineDesign(controls, t, np.array(signals), harmonics, phases, duration_s)
