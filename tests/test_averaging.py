"""The averaging method (Eqs. 4-16): exactness checks and the paper's stated sensitivities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.lateral_modes import lateral_modes
from hp115id.limitcycle.averaging import (
    average,
    cubic_closed_form,
    discriminant,
    envelope,
    solve_eq9,
)
from hp115id.limitcycle.operator import OddOperator, harmonic_gain
from tests.conftest import DEG


def lateral_operator(aircraft: Aircraft, alpha_deg: float, variant: str = "flight",
                     **changes: object) -> tuple[LateralDynamics, OddOperator]:
    fc = aircraft.at(alpha_deg * DEG, variant)
    if changes:
        fc = fc.replace(**changes)
    dyn = LateralDynamics.from_condition(fc)
    return dyn, OddOperator.from_quartic(dyn.quartic())


def test_harmonic_gain_is_the_first_fourier_coefficient_of_odd_powers() -> None:
    assert [harmonic_gain(n) for n in range(4)] == [1.0, 0.75, 0.625, 35 / 64]
    phi = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    for n in range(5):
        coefficient = 2 * np.mean(np.cos(phi) ** (2 * n + 1) * np.cos(phi))
        assert coefficient == pytest.approx(harmonic_gain(n), rel=1e-12)


def test_discriminant_is_the_full_routh_form(hp115: Aircraft) -> None:
    _, op = lateral_operator(hp115, 21)
    R = discriminant(op)
    for sigma in (0.0, 0.1, 0.3):
        A, B, C, D = op.equivalent(sigma)
        assert R(sigma**2) == pytest.approx(A * B * C - A**2 * D - C**2, rel=1e-12)
    # Eq. (15)'s numerator is -R(0): c1^2 - a1 b1 c1 + a1^2 d1.
    a1, b1, c1, d1 = op.coefficients[:, 0]
    assert -R(0.0) == pytest.approx(c1**2 - a1 * b1 * c1 + a1**2 * d1, rel=1e-12)


def test_eq9_at_zero_amplitude_is_the_linear_dutch_roll(hp115: Aircraft) -> None:
    for alpha in (12, 19, 25):
        dyn, op = lateral_operator(hp115, alpha)
        dr = lateral_modes(dyn).dutch_roll.eigenvalue
        lam, omega = solve_eq9(op, 0.0, (dr.real + 0.01, dr.imag * 1.05))
        assert lam == pytest.approx(dr.real, abs=1e-10)
        assert omega == pytest.approx(dr.imag, rel=1e-10)


def test_zero_damping_at_the_predicted_amplitude(hp115: Aircraft) -> None:
    _, op = lateral_operator(hp115, 23)
    result = average(op)
    (cycle,) = result.cycles
    lam, omega = solve_eq9(op, cycle.sigma_s, (0.001, cycle.omega_s))
    assert lam == pytest.approx(0.0, abs=1e-10)
    assert omega == pytest.approx(cycle.omega_s, rel=1e-9)
    A, _, C, _ = op.equivalent(cycle.sigma_s)
    assert cycle.omega_s == pytest.approx(math.sqrt(C / A), rel=1e-9)  # Eq. (12)
    assert cycle.stable and cycle.dlambda_dsigma < 0


def test_no_cycle_below_divergence_with_reason(hp115: Aircraft) -> None:
    _, op = lateral_operator(hp115, 15)
    result = average(op)
    assert not result.exists and result.R0 > 0 and result.dR_du0 > 0
    assert result.reason is not None and "same sign" in result.reason


def test_no_cycle_when_n3_is_negative_above_divergence(hp115: Aircraft) -> None:
    fc = hp115.at(21 * DEG)
    _, op = lateral_operator(hp115, 21, n=[fc.n[0], -fc.n[1]])
    result = average(op)
    assert not result.exists and result.reason and result.reason.startswith("no limit cycle")


def test_cubic_closed_form_is_the_first_approximation(hp115: Aircraft) -> None:
    dyn, op = lateral_operator(hp115, 21)
    result = average(op)
    sigma_15, omega_16 = cubic_closed_form(dyn.quartic())
    assert sigma_15 == pytest.approx(result.first_approximation_sigma, rel=1e-12)
    # Close to the exact root of R here (the u^2 term of R is small) but not equal to it.
    assert sigma_15 == pytest.approx(result.cycles[0].sigma_s, rel=0.01)
    assert sigma_15 != pytest.approx(result.cycles[0].sigma_s, rel=1e-6)
    A, _, C, _ = op.equivalent(sigma_15)
    assert omega_16 == pytest.approx(math.sqrt(C / A), rel=1e-12)  # Eq. (16) with X(1) = 3/4


@pytest.mark.parametrize("scale", [0.25, 0.5, 2.0, 4.0])
def test_sigma_squared_goes_as_one_over_n3_and_omega_is_independent(hp115: Aircraft,
                                                                    scale: float) -> None:
    """The paper: sigma_s^2 proportional to 1/n3; omega_s independent of n3 (cubic C_n, linear
    C_Y and C_l). With the full discriminant both hold exactly: R(u) depends on n3 u only."""
    fc = hp115.at(22 * DEG)
    _, base = lateral_operator(hp115, 22)
    _, scaled = lateral_operator(hp115, 22, n=[fc.n[0], scale * fc.n[1]])
    c0, c1 = average(base).cycles[0], average(scaled).cycles[0]
    assert c1.sigma_s**2 * scale == pytest.approx(c0.sigma_s**2, rel=1e-9)
    assert c1.omega_s == pytest.approx(c0.omega_s, rel=1e-9)


def test_second_order_operator_van_der_pol() -> None:
    """x'' + mu (x^2 - 1) x' + x = 0 written as D^2 x + D P1(x) + P2(x) with P1 = mu(x^3/3 - x)."""
    mu = 0.3
    op = OddOperator(np.array([[-mu, mu / 3], [1.0, 0.0]]))
    result = average(op)
    (cycle,) = result.cycles
    assert cycle.sigma_s == pytest.approx(2.0, rel=1e-12)
    assert cycle.omega_s == pytest.approx(1.0, rel=1e-12)
    assert cycle.stable


def test_envelope_eq13_and_eq14(hp115: Aircraft) -> None:
    _, op = lateral_operator(hp115, 21)
    result = average(op)
    sigma_s = result.cycles[0].sigma_s
    env = envelope(result, 0.01, 0.9 * sigma_s)
    t13, t14 = env.time_eq13_s, env.time_eq14_s
    assert np.all(np.diff(t13) > 0)
    # Early on both are the linear growth ln(sigma/sigma1)/lambda0.
    early = env.sigma < 0.02
    np.testing.assert_allclose(t13[early], np.log(env.sigma[early] / 0.01) / result.lambda0,
                               rtol=0.02)
    # Eq. (14) is a good approximation for a cubic nonlinearity (the paper's claim).
    assert t14[-1] == pytest.approx(t13[-1], rel=0.05)
