"""Loading and evaluating aircraft TOML files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hp115id.aircraft import Aircraft, eval_alpha_polynomial
from hp115id.errors import InputFileError, ModelError, ParameterError
from tests.conftest import DEG, HP115_TOML


def test_table1_values_are_the_papers(hp115: Aircraft) -> None:
    assert hp115.inertia.mass_kg == 2154.0
    assert (hp115.inertia.Ix_kgm2, hp115.inertia.Iz_kgm2, hp115.inertia.Ixz_kgm2) == (
        2182.0, 25430.0, 1615.0)
    assert (hp115.geometry.S_m2, hp115.geometry.s_m) == (40.18, 3.05)
    a = 0.3
    fc = hp115.at(a, "flight")
    assert fc.yp == pytest.approx(0.014 + 0.505 * a - 0.47 * a * a)
    assert fc.lp == pytest.approx(-0.132 + 0.08 * a)
    assert fc.np == pytest.approx(0.0125 * a - 0.938 * a * a)
    assert fc.yr == 0.0
    assert fc.lr == pytest.approx(0.006 + 0.54 * a)
    assert fc.nr == pytest.approx(-0.351 - 0.089 * a)


def test_inertia_ratio_is_about_12(hp115: Aircraft) -> None:
    # "The yaw/roll inertia ratio is large, being about 12."
    assert hp115.inertia.Iz_kgm2 / hp115.inertia.Ix_kgm2 == pytest.approx(12, abs=0.5)


def test_lift_and_trim_speed(hp115: Aircraft) -> None:
    # The paper: zero damping in flight at about C_L = 0.55, alpha = 19 deg.
    assert hp115.lift.CL(19 * DEG) == pytest.approx(0.55, abs=0.005)
    V = hp115.trim_speed(19 * DEG)
    weight = hp115.inertia.mass_kg * hp115.atmosphere.g_mps2
    lift = 0.5 * hp115.atmosphere.rho_kgm3 * V**2 * hp115.geometry.S_m2 * hp115.lift.CL(19 * DEG)
    assert lift == pytest.approx(weight)


def test_variants_scale_only_the_side_force(hp115: Aircraft) -> None:
    flight, sim = hp115.at(15 * DEG, "flight"), hp115.at(15 * DEG, "simulator")
    np.testing.assert_allclose(sim.y, 0.5 * flight.y)
    np.testing.assert_array_equal(sim.n, flight.n)
    np.testing.assert_array_equal(sim.l, flight.l)
    assert (sim.yp, sim.V) == (flight.yp, flight.V)


def test_gravity_terms(hp115: Aircraft) -> None:
    fc = hp115.at(20 * DEG, "flight")
    g = hp115.atmosphere.g_mps2
    assert fc.g1 == pytest.approx(g * math.cos(20 * DEG))
    assert fc.g2 == pytest.approx(-g * math.sin(20 * DEG))


def test_alpha_outside_range_is_an_error(hp115: Aircraft) -> None:
    with pytest.raises(ModelError, match=r"alpha = 40 deg is outside the model's range"):
        hp115.at(40 * DEG)
    with pytest.raises(ModelError):
        hp115.at(float("nan"))


def test_unknown_variant_names_known_ones(hp115: Aircraft) -> None:
    with pytest.raises(ParameterError, match="flight, simulator"):
        hp115.at(10 * DEG, "wind-tunnel")


def test_replace_changes_one_value(hp115: Aircraft) -> None:
    fc = hp115.at(15 * DEG)
    changed = fc.replace(n=[0.03, 0.5, -1.0])
    np.testing.assert_array_equal(changed.n, [0.03, 0.5, -1.0])
    assert changed.V == fc.V
    with pytest.raises(ParameterError, match="no parameter 'n7'"):
        fc.replace(n7=1.0)


def test_eval_alpha_polynomial() -> None:
    assert eval_alpha_polynomial([1.0, 2.0, 3.0], 2.0) == 1 + 4 + 12


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not = [toml", "not valid TOML"),
        ('name = "x"', "inertia: Field required"),
    ],
)
def test_bad_files_name_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputFileError, match=message) as info:
        Aircraft.from_toml(path)
    assert str(path) in str(info.value)


def test_wrong_type_names_key_path(tmp_path: Path) -> None:
    text = HP115_TOML.read_text().replace("mass_kg = 2154.0", 'mass_kg = "heavy"')
    path = tmp_path / "a.toml"
    path.write_text(text)
    with pytest.raises(InputFileError, match=r"inertia\.mass_kg"):
        Aircraft.from_toml(path)


def test_missing_file() -> None:
    with pytest.raises(InputFileError, match="not found"):
        Aircraft.from_toml("no/such/aircraft.toml")


def test_unknown_rotary_name(tmp_path: Path) -> None:
    text = HP115_TOML.read_text().replace("nr = [", "nq = [")
    path = tmp_path / "a.toml"
    path.write_text(text)
    with pytest.raises(InputFileError, match=r"rotary.*missing \['nr'\]"):
        Aircraft.from_toml(path)


def test_many_scaled_copies_at_once_are_the_scaled_copies(hp115: Aircraft) -> None:
    """``at_many_scaled``: copy ``d`` at its own alphas is ``scaled(factors_d).at_many``
    to rounding (the factors multiply the evaluated derivatives, not the coefficients), the
    derivatives without a factor untouched; names are checked as ``scaled`` checks them."""
    alphas = np.radians([[15.0, 21.0, 25.0], [16.0, 22.0, 30.0]])
    factors = {"n3": np.array([1.1, 0.9]), "lp": np.array([0.95, 1.02]), "yv": np.array([1.0,
                                                                                      1.3])}
    batch = hp115.at_many_scaled(alphas, factors, "flight")
    for d in range(2):
        copy = hp115.scaled({k: float(v[d]) for k, v in factors.items()})
        one = copy.at_many(alphas[d], "flight")
        cols = slice(3 * d, 3 * d + 3)
        for key in ("y", "l", "n"):
            np.testing.assert_allclose(getattr(batch, key)[:, cols], getattr(one, key),
                                       rtol=1e-14, atol=0)
        for key in ("yp", "yr", "lp", "lr", "np", "nr", "V", "g1", "g2"):
            np.testing.assert_allclose(getattr(batch, key)[cols], getattr(one, key),
                                       rtol=1e-14, atol=0)
    assert not np.array_equal(batch.n[1, :3], hp115.at_many(alphas[0], "flight").n[1])
    with pytest.raises(ParameterError, match="unknown derivative 'n9x'"):
        hp115.at_many_scaled(alphas, {"n9x": np.ones(2)})
    with pytest.raises(ParameterError, match="n7: the model's n\\(beta\\) has no beta\\^7"):
        hp115.at_many_scaled(alphas, {"n7": np.ones(2)})
    with pytest.raises(ParameterError, match="one value per copy each"):
        hp115.at_many_scaled(alphas, {"n3": np.ones(2), "lp": np.ones(3)})
    with pytest.raises(ParameterError, match="3 factors per derivative for 2 rows"):
        hp115.at_many_scaled(alphas, {"n3": np.ones(3)})
