"""Control-input signals for simulated maneuvers: doublet, 3-2-1-1, multisine, user table.

Each signal is a small frozen dataclass, callable on time (s) and returning a deflection (rad),
vectorised over arrays of times. ``breakpoints`` lists the times of its discontinuities so the
integrator can step exactly onto them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hp115id.errors import ParameterError


class Signal(Protocol):
    """A deflection history u(t) in rad."""

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]: ...

    def breakpoints(self) -> list[float]: ...

    def describe(self) -> dict[str, Any]: ...


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class Zero:
    """No input."""

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        return np.zeros_like(np.asarray(t, dtype=float))

    def breakpoints(self) -> list[float]:
        return []

    def describe(self) -> dict[str, Any]:
        return {"kind": "none"}


@dataclass(frozen=True)
class Multistep:
    """Piecewise-constant pulses: ``levels[i] * amplitude_rad`` for ``widths[i] * unit_s``.

    A doublet is levels ``(1, -1)``, widths ``(1, 1)``; a 3-2-1-1 is levels ``(1, -1, 1, -1)``,
    widths ``(3, 2, 1, 1)``.
    """

    amplitude_rad: float
    start_s: float
    unit_s: float
    levels: tuple[float, ...]
    widths: tuple[float, ...]
    kind: str = "multistep"

    def __post_init__(self) -> None:
        _positive("pulse width", self.unit_s)
        if self.start_s < 0:
            raise ParameterError(f"input start must be >= 0 s, got {self.start_s}")

    def breakpoints(self) -> list[float]:
        edges = self.start_s + self.unit_s * np.concatenate([[0.0], np.cumsum(self.widths)])
        return [float(e) for e in edges]

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(t, dtype=float)
        edges = np.asarray(self.breakpoints())
        index = np.searchsorted(edges, t, side="right") - 1
        inside = (index >= 0) & (index < len(self.levels))
        levels = np.asarray(self.levels, dtype=float)
        return np.where(inside, self.amplitude_rad * levels[np.clip(index, 0, len(levels) - 1)],
                        0.0)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "amplitude_rad": self.amplitude_rad, "start_s": self.start_s,
                "unit_s": self.unit_s}


def doublet(amplitude_rad: float, start_s: float, pulse_s: float) -> Multistep:
    """Doublet: +A for ``pulse_s``, then -A for ``pulse_s``."""
    return Multistep(amplitude_rad, start_s, pulse_s, (1.0, -1.0), (1.0, 1.0), kind="doublet")


def multistep_3211(amplitude_rad: float, start_s: float, unit_s: float) -> Multistep:
    """3-2-1-1: +A for 3 units, -A for 2, +A for 1, -A for 1."""
    return Multistep(amplitude_rad, start_s, unit_s, (1.0, -1.0, 1.0, -1.0),
                     (3.0, 2.0, 1.0, 1.0), kind="3211")


@dataclass(frozen=True)
class Multisine:
    """Sum of harmonics of ``1/period_s`` with Schroeder phases (low peak factor), from ``start_s``.

    ``u(t) = c * sum_k cos(2 pi f_k (t - start) + phi_k)`` with ``f_k = harmonics[k] / period_s``
    and ``phi_k = -pi k (k+1) / K``; ``c`` is chosen so the peak over one period is
    ``amplitude_rad``.
    """

    amplitude_rad: float
    start_s: float
    period_s: float
    harmonics: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8)
    phases: tuple[float, ...] = field(default=())
    scale: float = field(init=False, default=1.0)

    def __post_init__(self) -> None:
        _positive("multisine period", self.period_s)
        if not self.harmonics:
            raise ParameterError("multisine needs at least one harmonic")
        if not self.phases:
            K = len(self.harmonics)
            object.__setattr__(self, "phases",
                               tuple(-math.pi * k * (k + 1) / K for k in range(K)))
        one_period = self._waves(np.linspace(0.0, self.period_s, 4001))
        object.__setattr__(self, "scale", self.amplitude_rad / float(np.max(np.abs(one_period))))

    def _waves(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        freqs = np.asarray(self.harmonics, dtype=float) / self.period_s
        phase = 2 * np.pi * np.multiply.outer(tau, freqs) + np.asarray(self.phases)
        return np.cos(phase).sum(axis=-1)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        tau = np.asarray(t, dtype=float) - self.start_s
        return np.where(tau >= 0, self.scale * self._waves(tau), 0.0)

    def breakpoints(self) -> list[float]:
        return [self.start_s]

    def describe(self) -> dict[str, Any]:
        return {"kind": "multisine", "amplitude_rad": self.amplitude_rad,
                "start_s": self.start_s, "period_s": self.period_s,
                "harmonics": list(self.harmonics)}


@dataclass(frozen=True)
class Table:
    """User table of (time s, deflection rad), linearly interpolated, held at the ends."""

    times_s: tuple[float, ...]
    values_rad: tuple[float, ...]
    source: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float)
        if len(t) < 2 or len(t) != len(self.values_rad):
            raise ParameterError(f"input table {self.source}: needs >= 2 rows of (time, value)")
        if not np.all(np.isfinite(t)) or not np.all(np.isfinite(self.values_rad)):
            raise ParameterError(f"input table {self.source}: NaN or infinite value")
        if np.any(np.diff(t) <= 0):
            row = int(np.argmax(np.diff(t) <= 0)) + 2
            raise ParameterError(
                f"input table {self.source}: time not strictly increasing at row {row}"
            )

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        return np.interp(np.asarray(t, dtype=float), self.times_s, self.values_rad)

    def breakpoints(self) -> list[float]:
        return []

    def describe(self) -> dict[str, Any]:
        return {"kind": "table", "source": self.source, "rows": len(self.times_s)}
