"""The vectorised averaging agrees with the reference implementation at every alpha."""

from __future__ import annotations

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.limitcycle.batch import average_many, quartic_over_alpha
from hp115id.limitcycle.lateral import predict_approx
from tests.test_continuation import subcritical_model


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_batch_quartic_equals_per_alpha(hp115: Aircraft, variant: str) -> None:
    alphas = np.radians(np.linspace(2.0, 32.0, 13))
    batch = quartic_over_alpha(hp115, variant, alphas)
    for i, a in enumerate(alphas):
        single = LateralDynamics.from_condition(hp115.at(float(a), variant)).quartic()
        np.testing.assert_allclose(batch[i], single, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_batch_averaging_equals_reference(hp115: Aircraft, variant: str) -> None:
    alphas = np.radians(np.linspace(2.0, 32.0, 61))
    cycles = average_many(quartic_over_alpha(hp115, variant, alphas), alphas)
    for i, a in enumerate(alphas):
        ref = predict_approx(LateralDynamics.from_condition(hp115.at(float(a), variant)))
        if not ref.cycles:
            assert np.isnan(cycles.sigma_s[i])
            continue
        assert cycles.sigma_s[i] == pytest.approx(ref.cycles[0].sigma_s_rad, rel=1e-9)
        assert cycles.omega_s[i] == pytest.approx(ref.cycles[0].omega_s, rel=1e-9)
        assert bool(cycles.stable[i]) == ref.cycles[0].stable


def test_batch_with_quintic_and_unstable_cycles() -> None:
    model = subcritical_model()
    alphas = np.radians(np.linspace(17.5, 21.0, 15))
    cycles = average_many(quartic_over_alpha(model, "flight", alphas), alphas)
    for i, a in enumerate(alphas):
        ref = predict_approx(LateralDynamics.from_condition(model.at(float(a), "flight")))
        if ref.cycles:
            assert cycles.sigma_s[i] == pytest.approx(ref.cycles[0].sigma_s_rad, rel=1e-8)
            assert bool(cycles.stable[i]) == ref.cycles[0].stable
        else:
            assert np.isnan(cycles.sigma_s[i])
    assert (~cycles.stable[np.isfinite(cycles.sigma_s)]).any()  # the small unstable cycles


def test_first_orbits_of_a_batch_are_exact_orbits_first_attempts(hp115: Aircraft) -> None:
    """``first_orbits`` (the averaging orbit's phasors and the shooting for every condition
    in one compiled call) finds at each alpha the orbit ``exact_orbit`` finds from the same
    averaging guess (amplitude, frequency and stability to 1e-9), and None where there is
    no guess to start from (NaN)."""
    from hp115id.limitcycle.lateral import exact_orbit, first_orbits

    alphas = np.radians([20.0, 22.0, 25.0, 28.0])
    guesses = average_many(quartic_over_alpha(hp115, "flight", alphas), alphas)
    sigma = np.append(guesses.sigma_s, np.nan)
    omega = np.append(guesses.omega_s, np.nan)
    batch = LateralDynamics.from_condition(hp115.at_many(np.append(alphas, alphas[0]),
                                                         "flight"))
    orbits = first_orbits(batch, sigma, omega)
    assert orbits[-1] is None
    for i, a in enumerate(alphas):
        orbit = orbits[i]
        assert orbit is not None
        one = exact_orbit(LateralDynamics.from_condition(hp115.at(float(a), "flight")),
                          float(sigma[i]), float(omega[i]))
        assert abs(orbit.harmonic(0)) == pytest.approx(one.sigma_s_rad, rel=1e-9)
        assert orbit.omega == pytest.approx(one.omega_s, rel=1e-9)
        assert orbit.stable == one.stable
