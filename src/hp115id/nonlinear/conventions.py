"""Tunnel coefficients against the paper's normalisation, stated once.

The tunnel gives standard body-axis coefficients: C_Y = Y / (q S), C_l = L / (q S b),
C_n = N / (q S b), q = rho V^2 / 2. The paper uses C_l, C_n = moment / (rho V^2 S s) and
y = C_Y / 2. With b = 2 s, ``q S b = rho V^2 S s``, so **C_l and C_n are the same numbers in
both**, and only the side force is halved: ``y = C_Y / 2``.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

Value = TypeVar("Value", float, np.ndarray)

#: Tunnel coefficient -> (paper prefix, factor from tunnel to paper).
COEFFICIENTS: dict[str, tuple[str, float]] = {"CY": ("y", 0.5), "Cl": ("l", 1.0),
                                              "Cn": ("n", 1.0)}


def paper_names(coefficient: str, degree: int) -> list[str]:
    """``["n1", "n3", ...]`` up to ``degree`` for ``Cn`` (likewise y, l)."""
    prefix, _ = COEFFICIENTS[coefficient]
    return [f"{prefix}{k}" for k in range(1, degree + 1, 2)]


def to_paper(coefficient: str, values: Value) -> Value:
    """Tunnel coefficient value -> paper normalisation (C_Y -> y = C_Y/2; C_l, C_n unchanged)."""
    return values * COEFFICIENTS[coefficient][1]
