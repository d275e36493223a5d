"""x'' + F(x, x') = 0: averaging against exact orbits (Van der Pol, Rayleigh)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hp115id.errors import InputFileError
from hp115id.limitcycle.oscillator import PolynomialOscillator, Term

#: Van der Pol periods (independent literature values; mu = 1 from the issue).
VDP_PERIODS = {0.1: 6.2871, 1.0: 6.663287, 2.0: 7.6299, 5.0: 11.6122}


def test_van_der_pol_mu_1_exact() -> None:
    (cycle,) = PolynomialOscillator.van_der_pol(1.0).exact_cycles()
    assert cycle["peak"] == pytest.approx(2.008620, abs=2e-6)
    assert cycle["period"] == pytest.approx(6.663287, abs=2e-6)
    assert cycle["stable"]


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0, 2.0, 3.0, 5.0])
def test_van_der_pol_averaging_gives_amplitude_2_omega_1(mu: float) -> None:
    (cycle,) = PolynomialOscillator.van_der_pol(mu).averaged_cycles()
    assert cycle["amplitude"] == pytest.approx(2.0, rel=1e-10)
    assert cycle["omega"] == pytest.approx(1.0, rel=1e-10)
    assert cycle["stable"]


@pytest.mark.parametrize("mu", sorted(VDP_PERIODS))
def test_van_der_pol_exact_period(mu: float) -> None:
    (cycle,) = PolynomialOscillator.van_der_pol(mu).exact_cycles()
    assert cycle["period"] == pytest.approx(VDP_PERIODS[mu], abs=1e-3)
    # The exact peak stays near 2 for every mu (2.0235 at mu = 5): averaging is good on
    # amplitude even where it is poor on period.
    assert cycle["peak"] == pytest.approx(2.0, abs=0.03)


def test_rayleigh_oscillator() -> None:
    """x'' - mu (1 - x'^2/3) x' + x = 0: averaging amplitude 2 (in x), omega 1."""
    mu = 0.2
    osc = PolynomialOscillator((Term(1, 0, 1.0), Term(0, 1, -mu), Term(0, 3, mu / 3)))
    (approx,) = osc.averaged_cycles()
    assert approx["amplitude"] == pytest.approx(2.0, rel=1e-8)
    (exact,) = osc.exact_cycles()
    assert exact["amplitude"] == pytest.approx(2.0, rel=0.01)
    assert exact["omega"] == pytest.approx(1.0, rel=0.01)


def test_unstable_cycle_is_found_and_classified() -> None:
    """x'' + mu (1 - x^2) x' + x = 0 (reversed Van der Pol): an unstable cycle of amplitude 2."""
    osc = PolynomialOscillator((Term(1, 0, 1.0), Term(0, 1, 0.2), Term(2, 1, -0.2)))
    (approx,) = osc.averaged_cycles()
    assert approx["amplitude"] == pytest.approx(2.0, rel=1e-8) and not approx["stable"]
    (exact,) = osc.exact_cycles()
    assert not exact["stable"] and exact["peak"] == pytest.approx(2.0, rel=0.01)


def test_from_toml(tmp_path: Path) -> None:
    path = tmp_path / "osc.toml"
    path.write_text("[[term]]\nx = 1\nv = 0\ncoef = 1.0\n[[term]]\nx = 0\nv = 1\ncoef = -0.5\n"
                    "[[term]]\nx = 2\nv = 1\ncoef = 0.5\n")
    osc = PolynomialOscillator.from_toml(path)
    assert osc.averaged_cycles()[0]["amplitude"] == pytest.approx(2.0)
    path.write_text("[[term]]\nx = 1\n")
    with pytest.raises(InputFileError, match="term 1"):
        PolynomialOscillator.from_toml(path)
