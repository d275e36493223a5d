"""The compiled orbit kernels against the reference (scipy's adaptive DOP853 through the Python
field): orbits, periods, Floquet multipliers, stability and whole continuation branches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.limitcycle import kernels
from hp115id.limitcycle.continuation import continue_branch
from hp115id.limitcycle.exact import ShootingError
from hp115id.limitcycle.lateral import exact_orbit, predict_approx, predict_exact, reduced_field

CASES = [("flight", 19.5), ("flight", 21.0), ("flight", 25.0), ("flight", 28.0),
         ("simulator", 11.5), ("simulator", 12.9), ("simulator", 14.5)]


@pytest.fixture(scope="module")
def aircraft(hp115) -> Aircraft:
    return hp115


def _dyn(aircraft: Aircraft, variant: str, alpha_deg: float) -> LateralDynamics:
    return LateralDynamics.from_condition(aircraft.at(math.radians(alpha_deg), variant))


def _sorted(values) -> np.ndarray:
    return np.sort_complex(np.asarray(values, dtype=complex))


@pytest.mark.parametrize(("variant", "alpha_deg"), CASES)
def test_compiled_orbits_match_the_reference(aircraft, variant, alpha_deg):
    dyn = _dyn(aircraft, variant, alpha_deg)
    reference = predict_exact(dyn, kernel="reference")
    compiled = predict_exact(dyn, kernel="compiled")
    assert len(compiled.cycles) == len(reference.cycles) >= 1
    for ref, fast in zip(reference.cycles, compiled.cycles, strict=True):
        assert fast.stable == ref.stable
        assert fast.sigma_s_rad == pytest.approx(ref.sigma_s_rad, rel=1e-8)
        assert fast.omega_s == pytest.approx(ref.omega_s, rel=1e-9)
        assert fast.beta_peak_rad == pytest.approx(ref.beta_peak_rad, rel=1e-8)
        np.testing.assert_allclose(fast.orbit.z0, ref.orbit.z0, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(_sorted(fast.floquet_multipliers),
                                   _sorted(ref.floquet_multipliers), rtol=0, atol=1e-9)
        for name in ("p", "r", "phi", "psi"):
            assert abs(fast.channel_phasors[name] - ref.channel_phasors[name]) \
                <= 1e-8 * abs(ref.channel_phasors[name])
        # each channel to 1e-9 of its own size (chi is ~1000 times beta)
        scale = np.max(np.abs(ref.orbit.samples), axis=1, keepdims=True)
        assert np.all(np.abs(fast.orbit.samples - ref.orbit.samples) <= 1e-9 * scale)


def test_flow_matches_scipy_on_a_transient(aircraft):
    """Away from any orbit too: the fixed-step flow and its state-transition matrix agree
    with the adaptive reference over one guessed period."""
    from hp115id.limitcycle.exact import flow_with_monodromy

    dyn = _dyn(aircraft, "flight", 23.0)
    f, jac = reduced_field(dyn)
    z0 = np.array([0.0, 0.05, -0.02, 0.01])
    z_ref, m_ref = flow_with_monodromy(f, jac, z0, 2.7)
    coef, rates = kernels.pack(dyn)
    z_fast, m_fast, _ = kernels.flow_lateral(coef, rates, z0, 2.7, monodromy=True)
    np.testing.assert_allclose(z_fast, z_ref, rtol=0, atol=1e-10)
    # to 1e-9 of the matrix's size (the reference's own rtol is 1e-10 per entry)
    assert np.max(np.abs(m_fast - m_ref)) <= 1e-9 * np.max(np.abs(m_ref))


def test_batched_shooting_equals_one_at_a_time(aircraft):
    alphas = (20.0, 22.0, 24.0, 26.0)
    starts, periods, coefs, rates, singles = [], [], [], [], []
    for alpha in alphas:
        dyn = _dyn(aircraft, "flight", alpha)
        c = predict_approx(dyn).cycles[0]
        cycle = exact_orbit(dyn, c.sigma_s_rad, c.omega_s)
        singles.append(cycle)
        coef, rate = kernels.pack(dyn)
        coefs.append(coef)
        rates.append(rate)
        starts.append(cycle.orbit.z0 * 1.02 + np.array([0.0, 1e-3, 0.0, 0.0]))
        periods.append(cycle.period_s * 0.99)
    batch = kernels.shoot_many(np.array(starts), np.array(periods), np.array(coefs),
                               np.array(rates))
    assert [orbit is not None for orbit in batch] == [True] * len(alphas)
    assert all(orbit.iterations >= 1 for orbit in batch)
    for orbit, single in zip(batch, singles, strict=True):
        assert orbit.period_s == pytest.approx(single.period_s, rel=1e-10)
        np.testing.assert_allclose(_sorted(orbit.multipliers),
                                   _sorted(single.floquet_multipliers[:-1]), atol=1e-9)


def test_compiled_shooting_reports_failure(aircraft):
    coef, rates = kernels.pack(_dyn(aircraft, "flight", 21.0))
    with pytest.raises(ShootingError, match="period guess must be positive"):
        kernels.shoot_lateral(coef, rates, np.array([0.0, 0.1, 0.0, 0.0]), -1.0)
    with pytest.raises(ShootingError):
        kernels.shoot_lateral(coef, rates, np.array([0.0, 0.1, 0.0, 0.0]), 2.5, max_iter=1)


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_compiled_continuation_matches_the_reference(aircraft, variant):
    compiled = continue_branch(aircraft, variant, points=40, step=0.01, kernel="compiled")
    reference = continue_branch(aircraft, variant, points=40, step=0.01, kernel="reference")
    assert len(compiled.frame) == len(reference.frame) > 10
    assert compiled.folds_deg == pytest.approx(reference.folds_deg, abs=1e-4)
    assert (compiled.frame.stable == reference.frame.stable).all()
    for column in ("alpha_deg", "sigma_s_rad", "omega_s", "period_s", "max_multiplier"):
        np.testing.assert_allclose(compiled.frame[column], reference.frame[column],
                                   rtol=1e-5, err_msg=column)


def test_unknown_kernel_is_refused(aircraft):
    dyn = _dyn(aircraft, "flight", 21.0)
    with pytest.raises(ValueError, match="kernel"):
        exact_orbit(dyn, 0.1, 2.5, kernel="fortran")
