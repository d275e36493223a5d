"""Eqs. (1a)-(1e), their linearisation and the quartic of Eq. (2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hp115id.aircraft import Aircraft, FlightCondition
from hp115id.dynamics import LateralDynamics, odd_polynomial, odd_polynomial_slope
from tests.conftest import DEG


def charpoly_over_s(A: np.ndarray) -> np.ndarray:
    """Characteristic polynomial of A (independent route: Faddeev-LeVerrier), divided by s."""
    n = A.shape[0]
    coeffs = [1.0]
    M = np.zeros_like(A)
    for k in range(1, n + 1):
        M = A @ M + coeffs[-1] * np.eye(n)
        coeffs.append(-np.trace(A @ M) / k)
    assert abs(coeffs[-1]) < 1e-9 * max(1.0, max(abs(c) for c in coeffs))  # the zero root
    return np.array(coeffs[1:-1])  # s^4 + a s^3 + b s^2 + c s + d, leading 1 dropped


@pytest.mark.parametrize("alpha_deg", [4, 11, 19, 25, 31])
@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_linear_quartic_is_charpoly_over_s(hp115: Aircraft, alpha_deg: float,
                                           variant: str) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(alpha_deg * DEG, variant))
    np.testing.assert_allclose(dyn.quartic()[0], charpoly_over_s(dyn.state_matrix()),
                               rtol=1e-10, atol=1e-12)


def with_beta_column(dyn: LateralDynamics, k: int) -> np.ndarray:
    A = dyn.state_matrix()
    A[:3, 0] = (dyn.Yb[k], dyn.Lb[k], dyn.Nb[k])
    return A


def test_nonlinear_rows_follow_the_affine_rule(hp115: Aircraft) -> None:
    fc = hp115.at(15 * DEG).replace(y=[-0.2, 0.3], l=[-0.16, -0.4, 0.2], n=[0.03, 0.6, -1.5])
    dyn = LateralDynamics.from_condition(fc)
    Q = dyn.quartic()
    assert Q.shape == (3, 4)
    zero = charpoly_over_s(with_beta_column(dyn, 0) * np.r_[0, 1, 1, 1, 1])
    for k in (1, 2):
        expected = charpoly_over_s(with_beta_column(dyn, k)) - zero
        np.testing.assert_allclose(Q[k], expected, rtol=1e-9, atol=1e-12)


def test_a3_has_only_the_side_force(hp115: Aircraft) -> None:
    # The paper: "-a3 = y3 (rho S V / m), with no contributions from l3 and n3 in a3".
    fc = hp115.at(15 * DEG).replace(y=[-0.2, 0.3], l=[-0.16, -0.4], n=[0.03, 0.6])
    Q = LateralDynamics.from_condition(fc).quartic()
    assert -Q[1, 0] == pytest.approx(0.3 * fc.rho * fc.S * fc.V / fc.m)


def test_a1_matches_the_paper_formula(hp115: Aircraft) -> None:
    fc = hp115.at(17 * DEG)
    ix, iz = fc.Ix / (fc.m * fc.s**2), fc.Iz / (fc.m * fc.s**2)
    ex, ez = -fc.Ixz / fc.Ix, -fc.Ixz / fc.Iz
    minus_a1 = fc.rho * fc.S * fc.V / fc.m * (
        fc.y[0] + (fc.lp / ix + fc.nr / iz - ex * fc.np / iz - ez * fc.lr / ix) / (1 - ex * ez)
    )
    assert LateralDynamics.from_condition(fc).quartic()[0, 0] == pytest.approx(-minus_a1)


def test_linearisation_is_the_jacobian_at_trim(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(21 * DEG))
    eps = 1e-7
    J = np.column_stack([
        (dyn.rhs(0, eps * e) - dyn.rhs(0, -eps * e)) / (2 * eps) for e in np.eye(5)
    ])
    np.testing.assert_allclose(J, dyn.state_matrix(), rtol=1e-6, atol=1e-9)
    x = np.array([0.2, 0.5, -0.1, 0.3, 0.0])
    J2 = np.column_stack([
        (dyn.rhs(0, x + eps * e) - dyn.rhs(0, x - eps * e)) / (2 * eps) for e in np.eye(5)
    ])
    np.testing.assert_allclose(J2, dyn.jacobian(x), rtol=1e-6, atol=1e-8)


def test_rhs_is_equations_1a_to_1e_as_printed(hp115: Aircraft) -> None:
    """Residuals of Eqs. (1a)-(1c) written out directly are zero at a random state."""
    fc = hp115.at(21 * DEG).replace(y=[-0.2, 0.1])
    dyn = LateralDynamics.from_condition(fc)
    beta, p, r, phi, psi = 0.1, 0.4, -0.05, 0.3, 0.02
    da, dr = 0.01, -0.02
    bd, pd_, rd, phid, psid = dyn.rhs(0, [beta, p, r, phi, psi], [da, dr])
    q = fc.rho * fc.S * fc.V**2
    c = fc.controls
    ps, rs = p * fc.s / fc.V, r * fc.s / fc.V
    y = fc.y[0] * beta + fc.y[1] * beta**3 + fc.yp * ps + fc.yr * rs + c["y_da"] * da \
        + c["y_dr"] * dr
    lb = fc.l[0] * beta + fc.lp * ps + fc.lr * rs + c["l_da"] * da + c["l_dr"] * dr
    nb = fc.n[0] * beta + fc.n[1] * beta**3 + fc.np * ps + fc.nr * rs + c["n_da"] * da \
        + c["n_dr"] * dr
    V, a = fc.V, fc.alpha_rad
    assert V * bd - V * a * p + V * r - fc.g1 * phi + fc.g2 * psi == pytest.approx(q / fc.m * y)
    assert pd_ - fc.Ixz / fc.Ix * rd == pytest.approx(q * fc.s / fc.Ix * lb)
    assert rd - fc.Ixz / fc.Iz * pd_ == pytest.approx(q * fc.s / fc.Iz * nb)
    assert (phid, psid) == (p, r)


def test_rhs_vectorises_over_cases(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(13 * DEG))
    X = np.random.default_rng(1).normal(size=(5, 7)) * 0.2
    batch = dyn.rhs(0, X)
    for j in range(7):
        np.testing.assert_allclose(batch[:, j], dyn.rhs(0, X[:, j]))


def test_side_acceleration(hp115: Aircraft) -> None:
    fc = hp115.at(15 * DEG)
    dyn = LateralDynamics.from_condition(fc)
    ay = dyn.side_acceleration([0.05, 0.0, 0.0, 0.0, 0.0])
    assert float(ay) == pytest.approx(fc.rho * fc.V**2 * fc.S / fc.m * fc.y[0] * 0.05)


def test_odd_polynomial_and_slope() -> None:
    c = np.array([2.0, -3.0, 0.5])
    x = np.linspace(-1, 1, 5)
    np.testing.assert_allclose(odd_polynomial(c, x), 2 * x - 3 * x**3 + 0.5 * x**5)
    np.testing.assert_allclose(odd_polynomial_slope(c, x), 2 - 9 * x**2 + 2.5 * x**4)


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    alpha_deg=st.floats(2, 32),
    y=st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=3),
    l=st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=3),
    n=st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=3),
    rates=st.lists(st.floats(-1, 1), min_size=6, max_size=6),
    ixz=st.floats(-3000, 3000),
)
def test_quartic_properties_random_models(hp115: Aircraft, alpha_deg: float, y: list[float],
                                          l: list[float], n: list[float],  # noqa: E741
                                          rates: list[float], ixz: float) -> None:
    """For random parameter sets: linear row = charpoly / s, higher rows affine in the column."""
    fc: FlightCondition = hp115.at(alpha_deg * DEG).replace(
        y=y, l=l, n=n, yp=rates[0], yr=rates[1], lp=rates[2], lr=rates[3], np=rates[4],
        nr=rates[5], Ixz=ixz,
    )
    dyn = LateralDynamics.from_condition(fc)
    Q = dyn.quartic()
    A = dyn.state_matrix()
    scale = 1.0 + np.abs(charpoly_over_s(A)).max()
    np.testing.assert_allclose(Q[0], charpoly_over_s(A), rtol=1e-8, atol=1e-10 * scale)
    zero = charpoly_over_s(A * np.r_[0, 1, 1, 1, 1])
    for k in range(1, len(Q)):
        expected = charpoly_over_s(with_beta_column(dyn, k)) - zero
        np.testing.assert_allclose(Q[k], expected, rtol=1e-8, atol=1e-10 * scale)
