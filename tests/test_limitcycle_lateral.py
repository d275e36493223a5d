"""Averaging against exact periodic orbits of Eqs. (1a)-(1e) on the bundled HP 115 model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.limitcycle.lateral import predict_approx, predict_exact
from hp115id.simulate import simulate
from tests.conftest import DEG

# Stable cycles, away from folds (the bundled model has none): flight above 19 deg, the
# simulator variant above 11 deg (it reaches a branch point near 23.75 deg).
CASES = [("flight", a) for a in (19.5, 20, 21, 23, 25, 28, 31)] + [
    ("simulator", a) for a in (11.5, 12.9, 14, 16, 19, 22)]


@pytest.mark.parametrize(("variant", "alpha_deg"), CASES)
def test_averaging_agrees_with_exact_orbits(hp115: Aircraft, variant: str,
                                            alpha_deg: float) -> None:
    """The issue's target: 2 % in amplitude and 1 % in frequency where the cycle is stable."""
    dyn = LateralDynamics.from_condition(hp115.at(alpha_deg * DEG, variant))
    approx, exact = predict_approx(dyn), predict_exact(dyn)
    (a,), (e,) = approx.cycles, exact.cycles
    assert a.stable and e.stable
    assert a.sigma_s_rad == pytest.approx(e.sigma_s_rad, rel=0.02)
    assert a.omega_s == pytest.approx(e.omega_s, rel=0.01)
    ad, ed = a.to_dict(), e.to_dict()
    for ch in ("p", "r", "phi", "psi"):  # Table 2: amplitudes and phases
        assert ad[f"{ch}_amp"] == pytest.approx(ed[f"{ch}_amp"], rel=0.02)
        assert ad[f"{ch}_phase_deg"] == pytest.approx(ed[f"{ch}_phase_deg"], abs=2.0)


def test_exact_orbit_is_periodic_and_floquet_multipliers(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(21 * DEG))
    (cycle,) = predict_exact(dyn).cycles
    mult = np.asarray(cycle.floquet_multipliers)
    assert len(mult) == 5
    assert np.sum(np.isclose(mult, 1.0, atol=1e-6)) == 2  # flow direction and heading
    others = mult[~np.isclose(mult, 1.0, atol=1e-6)]
    assert np.all(np.abs(others) < 1)
    d = cycle.to_dict()
    assert d["period_s"] == pytest.approx(2 * math.pi / d["omega_s"])
    assert d["beta_peak_rad"] >= 0.99 * d["sigma_s_rad"]


@pytest.mark.slow
def test_exact_orbit_is_where_brute_force_integration_settles(hp115: Aircraft) -> None:
    """Slow baseline: simulate the simulator variant at 14 deg to steady state."""
    alpha = 14 * DEG
    dyn = LateralDynamics.from_condition(hp115.at(alpha, "simulator"))
    (cycle,) = predict_exact(dyn).cycles
    truth = simulate(hp115, alpha, "simulator", 700.0, 0.02, x0=(0.3, 0, 0, 0, 0)).truth
    last = truth[truth.time > 600]
    assert last.beta.abs().max() == pytest.approx(cycle.beta_peak_rad, rel=2e-3)
    bank = (last.phi.max() - last.phi.min()) / 2
    phi_peak = cycle.to_dict()["phi_amp"]
    assert bank == pytest.approx(phi_peak, rel=0.05)  # first harmonic vs peak of phi


def test_table2_like_output_on_the_simulator(hp115: Aircraft) -> None:
    """The paper's Table 2 case (alpha = 12.9 deg, simulator): roll and yaw amplitudes are of
    the paper's order (2.5 and 0.11 rad/s there, with the paper's own lost polynomials)."""
    dyn = LateralDynamics.from_condition(hp115.at(12.9 * DEG, "simulator"))
    d = predict_approx(dyn).cycles[0].to_dict()
    assert 1.0 < d["p_amp"] < 3.0
    assert 0.05 < d["r_amp"] < 0.15
    assert d["r_amp"] / d["p_amp"] == pytest.approx(0.11 / 2.5, rel=0.25)


def test_table2_sets_ours_beside_the_papers_columns(hp115: Aircraft) -> None:
    """The report's Table 2: our columns as before, the paper's as printed where it prints a
    number (missing elsewhere), and the convention-free rows derived from the same numbers."""
    import math

    from hp115id.limitcycle.lateral import predict_exact
    from hp115id.report.limitcycle_figures import PAPER_TABLE2, table2

    dyn = LateralDynamics.from_condition(hp115.at(12.9 * DEG, "simulator"))
    frame = table2(predict_approx(dyn), predict_exact(dyn)).set_index("quantity")
    assert list(frame.columns) == ["approximate (averaging)", "exact orbit",
                                   "paper: approximate", "paper: numerical integration"]
    for quantity, (approx, numerical) in PAPER_TABLE2.items():
        assert frame.loc[quantity, "paper: approximate"] == approx
        assert frame.loc[quantity, "paper: numerical integration"] == numerical
    assert math.isnan(frame.loc["amplitude in bank [deg]", "paper: approximate"])
    ours = frame["exact orbit"]
    assert ours["yaw/roll rate amplitude ratio"] == pytest.approx(
        ours["amplitude in yaw rate [rad/s]"] / ours["amplitude in roll rate [rad/s]"])
    assert ours["roll rate, peak to peak [rad/s]"] == pytest.approx(
        2 * ours["amplitude in roll rate [rad/s]"])
    difference = ours["phase of yaw rate [deg]"] - ours["phase of roll rate [deg]"]
    assert ours["phase of yaw rate less phase of roll rate [deg]"] == pytest.approx(
        (difference + 180) % 360 - 180)
    assert frame.loc["phase of yaw rate less phase of roll rate [deg]",
                     "paper: approximate"] == pytest.approx(47.2 + 68.7)
