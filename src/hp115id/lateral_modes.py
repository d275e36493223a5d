"""Lateral modes of the linearised equations: Dutch roll, roll, spiral (and the heading root).

Classification: the complex pair with the largest imaginary part is the Dutch roll; of the
remaining real roots the zero root (phi and psi enter Eq. (1a) only as ``g1 phi - g2 psi``) is
the heading mode, the fastest is the roll subsidence, the other the spiral. When roll and spiral
couple into a lateral oscillation the second complex pair is named ``roll-spiral``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from hp115id.dynamics import LateralDynamics
from hp115id.errors import ModelError
from hp115id.results import Result, figure_of


@dataclass(frozen=True)
class Mode:
    """One mode of the linear system.

    Attributes
    ----------
    name : str
        ``dutch_roll``, ``roll``, ``spiral``, ``heading`` or ``roll-spiral``.
    eigenvalue : complex
        Root (1/s); for a pair, the one with positive imaginary part.
    """

    name: str
    eigenvalue: complex

    @property
    def omega_n(self) -> float:
        """Undamped natural frequency |lambda| (rad/s)."""
        return abs(self.eigenvalue)

    @property
    def frequency_hz(self) -> float:
        """Damped frequency Im(lambda) / 2 pi (Hz); zero for a real root."""
        return abs(self.eigenvalue.imag) / (2 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """-Re(lambda)/|lambda| (negative when unstable); 1 or -1 for a real root."""
        if self.omega_n == 0:
            return float("nan")
        return -self.eigenvalue.real / self.omega_n

    @property
    def time_to_half_s(self) -> float:
        """Time to halve the amplitude (s); ``inf`` when not convergent."""
        re = self.eigenvalue.real
        return math.log(2) / -re if re < 0 else math.inf

    @property
    def time_to_double_s(self) -> float:
        """Time to double the amplitude (s); ``inf`` when not divergent."""
        re = self.eigenvalue.real
        return math.log(2) / re if re > 0 else math.inf

    def to_dict(self) -> dict[str, float | str]:
        """Plain numbers for JSON and tables."""
        return {
            "mode": self.name,
            "re": self.eigenvalue.real,
            "im": self.eigenvalue.imag,
            "omega_n": self.omega_n,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "time_to_half_s": self.time_to_half_s,
            "time_to_double_s": self.time_to_double_s,
        }


@dataclass(frozen=True, repr=False)
class ModeSet(Result):
    """The modes of one flight condition; ``dutch_roll`` is always present."""

    modes: tuple[Mode, ...]

    def __getitem__(self, name: str) -> Mode:
        for mode in self.modes:
            if mode.name == name:
                return mode
        raise KeyError(name)

    @property
    def dutch_roll(self) -> Mode:
        """The Dutch-roll mode."""
        return self["dutch_roll"]

    def to_frame(self) -> pd.DataFrame:
        """One row per mode."""
        return pd.DataFrame([m.to_dict() for m in self.modes])

    def to_dict(self) -> dict[str, Any]:
        """``{"modes": [...]}``, each as in ``hp115id model --json``."""
        return {"modes": [m.to_dict() for m in self.modes]}

    def plot(self, ax: Any = None) -> Any:
        """The roots in the complex plane (1/s), named."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.5, 4))
        for i, m in enumerate(self.modes):
            z = m.eigenvalue
            xs, ys = ([z.real, z.real], [z.imag, -z.imag]) if z.imag else ([z.real], [0.0])
            ax.plot(xs, ys, "x", ms=9, color=f"C{i}", label=f"{m.name}: {z.real:.3f}"
                    + (f" +- {abs(z.imag):.3f}j" if z.imag else ""))
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("real part [1/s]")
        ax.set_ylabel("imaginary part [rad/s]")
        ax.set_title("lateral modes")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        return figure_of(ax)

    def __repr__(self) -> str:
        dr = self.dutch_roll
        return (f"ModeSet(Dutch roll {dr.frequency_hz:.3f} Hz, damping ratio "
                f"{dr.damping_ratio:.4f}; {', '.join(m.name for m in self.modes)})")


def lateral_modes(dynamics: LateralDynamics) -> ModeSet:
    """Classify the eigenvalues of the linearised lateral equations into named modes."""
    eig = dynamics.eigenvalues()
    scale = max(1.0, float(np.max(np.abs(eig))))
    is_complex = np.abs(eig.imag) > 1e-9 * scale
    pairs = sorted((e for e in eig[is_complex] if e.imag > 0), key=lambda e: -e.imag)
    reals = sorted((float(e.real) for e in eig[~is_complex]), key=abs)
    modes: list[Mode] = []
    if not pairs:
        raise ModelError("no oscillatory mode: the linear system has only real roots (no "
                         "Dutch roll at this condition)")
    modes.append(Mode("dutch_roll", complex(pairs[0])))
    if len(pairs) > 1:
        modes.append(Mode("roll-spiral", complex(pairs[1])))
    if reals:
        # phi and psi enter only as g1 phi - g2 psi: this root is exactly zero (rank 4).
        modes.append(Mode("heading", 0j))
        rest = sorted(reals[1:])  # most negative first
        if rest:
            modes.append(Mode("roll", complex(rest[0])))
        if len(rest) > 1:
            modes.append(Mode("spiral", complex(rest[1])))
    return ModeSet(tuple(modes))
