"""The bundled HP 115 model reproduces the paper's facts (issue: foundation).

- Dutch-roll damping zero at 11 +- 1 deg (simulator variant, 1/2 y_v) and 19 +- 1.5 deg (flight);
- Dutch-roll frequency 0.3-0.5 Hz for alpha in 10-30 deg;
- n3 > 0 and about 20 n1;
- in flight, 2 deg above divergence, a sustained oscillation of 20-40 deg (about 30) in bank,
  checked by brute-force integration of the nonlinear equations to steady state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.calibration import FactsFile
from hp115id.dynamics import LateralDynamics
from hp115id.lateral_modes import lateral_modes
from hp115id.modes_over_alpha import divergence_alpha_rad, mode_sweep
from hp115id.simulate import simulate
from tests.conftest import DEG, ROOT

FACTS = ROOT / "data" / "raw" / "hp115" / "facts.toml"


def test_simulator_variant_diverges_at_11_deg(hp115: Aircraft) -> None:
    alpha = divergence_alpha_rad(hp115, "simulator")
    assert alpha is not None
    assert math.degrees(alpha) == pytest.approx(11.0, abs=1.0)


def test_flight_variant_diverges_at_19_deg(hp115: Aircraft) -> None:
    alpha = divergence_alpha_rad(hp115, "flight")
    assert alpha is not None
    assert math.degrees(alpha) == pytest.approx(19.0, abs=1.5)


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_damping_falls_through_zero_once(hp115: Aircraft, variant: str) -> None:
    """Stable below the divergence angle, unstable above it up to 30 deg."""
    sweep = mode_sweep(hp115, variant, np.radians(np.arange(4.0, 30.01, 0.5))).to_frame()
    crossing = divergence_alpha_rad(hp115, variant)
    assert crossing is not None
    below = sweep[sweep.alpha_deg < math.degrees(crossing)]
    above = sweep[sweep.alpha_deg > math.degrees(crossing)]
    assert (below.dr_re < 0).all() and (above.dr_re > 0).all()


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_dutch_roll_frequency_between_0p3_and_0p5_hz(hp115: Aircraft, variant: str) -> None:
    sweep = mode_sweep(hp115, variant, np.radians(np.arange(10.0, 30.01, 0.5))).to_frame()
    assert sweep.dr_frequency_hz.between(0.3, 0.5).all()


def test_cubic_yawing_moment_is_about_20_n1(hp115: Aircraft) -> None:
    """The paper's n3 = 20 n1 (a fact of data/raw/hp115/facts.toml, at 21 deg, within its
    tolerance 4); the calibration lets the ratio vary with alpha (14-25 over 6-30 deg), the
    cubic stabilising (n3 > 0) everywhere."""
    fact = next(f for f in FactsFile.read(FACTS).fact if f.quantity == "n3_over_n1")
    fc = hp115.at(fact.alpha_deg * DEG)
    assert fc.n[1] / fc.n[0] == pytest.approx(fact.value, abs=fact.tolerance)
    for alpha_deg in np.arange(6.0, 30.01, 2.0):
        fc = hp115.at(alpha_deg * DEG)
        assert fc.n[0] > 0 and fc.n[1] > 0


@pytest.mark.slow
def test_flight_limit_cycle_two_degrees_above_divergence_is_about_30_deg_bank(
    hp115: Aircraft,
) -> None:
    """Brute force: integrate from a small disturbance until the oscillation is steady."""
    alpha_div = divergence_alpha_rad(hp115, "flight")
    assert alpha_div is not None
    alpha = alpha_div + 2 * DEG
    result = simulate(hp115, alpha, "flight", duration_s=900.0, dt_s=0.05,
                      x0=(0.01, 0.0, 0.0, 0.0, 0.0))
    truth = result.truth
    last, before = truth[truth.time > 800], truth[(truth.time > 700) & (truth.time < 800)]
    bank_amp_deg = math.degrees((last.phi.max() - last.phi.min()) / 2)
    assert 20.0 <= bank_amp_deg <= 40.0
    assert bank_amp_deg == pytest.approx(30.0, abs=4.0)
    # Steady: the amplitude no longer grows (less than 1 % change over the last 200 s).
    earlier = (before.phi.max() - before.phi.min()) / 2
    assert math.degrees(earlier) == pytest.approx(bank_amp_deg, rel=0.01)
    # It is a limit cycle, not a divergence: a larger start decays onto the same amplitude.
    big = simulate(hp115, alpha, "flight", duration_s=600.0, dt_s=0.05,
                   x0=(0.35, 0.0, 0.0, 0.0, 0.0)).truth
    big_last = big[big.time > 500]
    assert math.degrees((big_last.phi.max() - big_last.phi.min()) / 2) == pytest.approx(
        bank_amp_deg, rel=0.02)


def test_below_divergence_small_motions_decay(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(15 * DEG))
    assert lateral_modes(dyn).dutch_roll.eigenvalue.real < 0
    truth = simulate(hp115, 15 * DEG, "flight", 120.0, 0.05, x0=(0.02, 0, 0, 0, 0)).truth
    assert truth.beta.abs()[truth.time > 100].max() < 0.2 * 0.02
