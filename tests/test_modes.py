"""Mode classification of the linearised equations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.lateral_modes import Mode, lateral_modes
from tests.conftest import DEG


def test_modes_partition_the_eigenvalues(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(15 * DEG))
    modes = lateral_modes(dyn)
    names = [m.name for m in modes.modes]
    assert names == ["dutch_roll", "heading", "roll", "spiral"]
    eig = sorted(dyn.eigenvalues(), key=lambda e: (e.real, e.imag))
    mine = [modes.dutch_roll.eigenvalue, modes.dutch_roll.eigenvalue.conjugate(),
            modes["heading"].eigenvalue, modes["roll"].eigenvalue, modes["spiral"].eigenvalue]
    np.testing.assert_allclose(sorted(mine, key=lambda e: (e.real, e.imag)), eig, atol=1e-12)
    assert modes["roll"].eigenvalue.real < modes["spiral"].eigenvalue.real < 0


def test_mode_numbers() -> None:
    m = Mode("dutch_roll", complex(-0.1, 2.0))
    assert m.frequency_hz == pytest.approx(2.0 / (2 * math.pi))
    assert m.damping_ratio == pytest.approx(0.1 / math.hypot(0.1, 2.0))
    assert m.time_to_half_s == pytest.approx(math.log(2) / 0.1)
    assert m.time_to_double_s == math.inf
    assert Mode("x", complex(0.2, 1.0)).time_to_double_s == pytest.approx(math.log(2) / 0.2)


def test_to_frame(hp115: Aircraft) -> None:
    frame = lateral_modes(LateralDynamics.from_condition(hp115.at(10 * DEG))).to_frame()
    assert list(frame["mode"]) == ["dutch_roll", "heading", "roll", "spiral"]
    assert {"re", "im", "frequency_hz", "damping_ratio"} <= set(frame.columns)
