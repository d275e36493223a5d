"""Continuation of equilibria and periodic orbits of any model (hp115id.continue_orbits,
hp115id.continue_equilibria) against analytic truth and against the HP 115's specialised
exact orbits (the paper's Eqs. 1a-1e written as a model file)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hp115id
from hp115id.errors import ParameterError
from hp115id.limitcycle.lateral import predict_exact
from tests.conftest import DEG, ROOT
from tests.test_orbits import bautin_model, hopf_model

PAPER_MODEL = ROOT / "pipelines" / "hp115_paper_model.toml"


@pytest.fixture(scope="module")
def paper_model() -> hp115id.Model:
    return hp115id.Model.from_file(PAPER_MODEL, "hp115_paper")


# ------------------------------------------------------------------ analytic branches
def test_hopf_branch_amplitude_is_sqrt_mu() -> None:
    branch = hp115id.continue_orbits(hopf_model(-0.3), None, "mu", (-0.3, 0.5), 60,
                                     guess={"x": 0.01, "y": 0.0})
    assert branch.hopf == [pytest.approx(0.0, abs=1e-9)]
    f = branch.to_frame()
    assert np.max(np.abs(f["amp_x"] - np.sqrt(f["mu"]))) < 1e-6
    assert np.max(np.abs(f["period_s"] - 2 * math.pi)) < 1e-7
    assert f["stable"].all() and not branch.folds
    assert f["mu"].max() == pytest.approx(0.5, abs=0.02)
    eq = branch.equilibria
    assert eq is not None and eq.hopf == branch.hopf
    assert (eq.frame["stable"] == (eq.frame["mu"] < 0)).all()


def test_bautin_branch_turns_at_the_fold_with_the_known_multipliers() -> None:
    branch = hp115id.continue_orbits(bautin_model(-0.4), None, "mu", (-0.4, 0.2), 100,
                                     guess={"x": 0.0, "y": 0.0})
    f = branch.to_frame()
    r2 = f["amp_x"] ** 2
    # on the branch mu = -(r^2 - r^4); the fold at mu = -1/4, r^2 = 1/2
    assert np.max(np.abs(f["mu"] + r2 - r2**2)) < 1e-6
    assert branch.folds == [pytest.approx(-0.25, abs=1e-6)]
    exact = np.exp(2 * math.pi * (f["mu"] + 3 * r2 - 5 * r2**2))
    assert np.max(np.abs(f["multiplier_max"] / exact - 1)) < 1e-5
    assert (f["stable"] == (r2 > 0.5)).all()
    assert branch.hopf == [pytest.approx(0.0, abs=1e-9)]


def test_equilibrium_branch_turns_at_folds() -> None:
    # x' = mu - x^2 + ... : the saddle-node at mu = 0 met from the stable side
    model = hp115id.Model(states=["x"], equations={"x": "mu - x**2"}, outputs={"x": "x"},
                          start={"mu": 1.0})
    branch = hp115id.continue_equilibria(model, None, "mu", (1.0, -1.0), 60, guess={"x": 1.0})
    assert branch.folds == [pytest.approx(0.0, abs=1e-6)]
    f = branch.to_frame()
    assert np.max(np.abs(f["mu"] - f["x"] ** 2)) < 1e-9
    assert (f["stable"] == (f["x"] > 0)).all()


def test_branch_round_trips_and_plots(tmp_path) -> None:
    branch = hp115id.continue_orbits(hopf_model(-0.2), None, "mu", (-0.2, 0.3), 20,
                                     guess={"x": 0.0, "y": 0.0})
    branch.to_json(tmp_path / "b.json")
    back = hp115id.OrbitBranch.read(tmp_path / "b.json")
    assert back.to_frame().equals(branch.to_frame())
    assert back.hopf == branch.hopf and back.equilibria is not None
    columns = list(branch.to_frame().columns)
    assert columns[:4] == ["mu", "period_s", "amp_x", "amp_y"]
    assert {"multiplier_max", "stable"} <= set(columns)
    assert branch.plot() is not None and branch.equilibria.plot() is not None
    assert set(branch.to_dict()) >= {"model", "vary", "folds", "hopf", "orbits"}


def test_a_range_without_a_hopf_point_names_the_range() -> None:
    with pytest.raises(ParameterError, match=r"no Hopf point .* mu in \[-0.5, -0.1\]"):
        hp115id.continue_orbits(hopf_model(-0.5), None, "mu", (-0.5, -0.1), 20,
                                guess={"x": 0.0, "y": 0.0})


def test_varying_a_name_the_model_does_not_have() -> None:
    with pytest.raises(ParameterError, match="'nu'"):
        hp115id.continue_orbits(hopf_model(), None, "nu", (0.0, 1.0), 20)


def test_starting_from_an_orbit_instead_of_a_hopf_point() -> None:
    model = bautin_model(-0.2)
    r = math.sqrt((1 + math.sqrt(1 - 0.8)) / 2)
    start = hp115id.periodic_orbit(model, None, {"x": r, "y": 0.0}, period_s=6.3)
    branch = hp115id.continue_orbits(model, None, "mu", (-0.2, 0.1), 30, start=start)
    f = branch.to_frame()
    r2 = f["amp_x"] ** 2
    assert np.max(np.abs(f["mu"] + r2 - r2**2)) < 1e-6
    assert branch.hopf == [] and f["stable"].all()


# ------------------------------------------------------------------ the HP 115
def test_paper_model_orbit_matches_the_specialised_exact_orbit(hp115, paper_model) -> None:
    exact = predict_exact(hp115.at(alpha_deg=21, variant="flight").dynamics()).stable
    orbit = hp115id.periodic_orbit(paper_model, None, {"beta": 0.9 * exact.sigma_s_rad,
                                                       "p": 0.0, "r": 0.0, "phi": 0.0,
                                                       "psi": 0.0},
                                   period_s=exact.period_s)
    assert orbit.period_s == pytest.approx(exact.period_s, rel=1e-6)
    assert orbit.harmonic("beta") == pytest.approx(exact.sigma_s_rad, rel=1e-6)
    assert orbit.multiplier_max == pytest.approx(
        max(abs(m) for m in exact.floquet_multipliers if abs(abs(m) - 1) > 1e-6), rel=1e-6)
    assert orbit.stable and orbit.neutral == 1  # phi and psi enter as one combination


def test_paper_model_branch_matches_the_specialised_exact_orbits(hp115, paper_model) -> None:
    # 60 points over the range: steps large enough that a drift along the phi-psi family
    # once turned the branch back at a spurious fold (27.4 deg)
    branch = hp115id.continue_orbits(paper_model, None, "alpha", (0.30, 0.52), 60)
    from hp115id.modes_over_alpha import divergence_alpha_rad

    assert branch.hopf[0] == pytest.approx(divergence_alpha_rad(hp115, "flight"), rel=1e-6)
    f = branch.to_frame()
    assert not branch.folds
    assert np.all(np.diff(f["alpha"]) > 0)
    assert f["alpha"].max() >= 0.52 - 1e-9
    # the amplitude grows as sqrt(alpha - alpha_Hopf): within a milliradian of the Hopf
    # point a rounding of alpha moves it more than 1e-6 (at 1e-8 rad from it, alpha's last
    # digit is 2e-5 of the amplitude), so the amplitudes are compared from there on
    away = f[f["alpha"] > branch.hopf[0] + 1e-3]
    assert len(away) > 20
    for row in away.iloc[::6].itertuples():
        exact = predict_exact(hp115.at(alpha_rad=row.alpha, variant="flight").dynamics())
        cycle = min(exact.cycles, key=lambda c: abs(c.period_s - row.period_s))
        assert row.period_s == pytest.approx(cycle.period_s, rel=1e-6)
        assert row.harmonic_beta == pytest.approx(cycle.sigma_s_rad, rel=1e-6)
        assert row.stable == cycle.stable


def test_paper_model_equilibria_lose_stability_at_the_divergence_angle(hp115,
                                                                       paper_model) -> None:
    from hp115id.modes_over_alpha import divergence_alpha_rad

    branch = hp115id.continue_equilibria(paper_model, None, "alpha", (10 * DEG, 30 * DEG), 40)
    assert branch.hopf == [pytest.approx(divergence_alpha_rad(hp115, "flight"), rel=1e-9)]


def test_a_branch_that_runs_into_a_saddle_ends_stalled_with_what_it_found() -> None:
    # wing rock's stiffness a1 phi + a5 phi^3 vanishes at the saddles phi = +-sqrt(-a1/a5):
    # as the damping a2 grows the cycle swells onto them and its period grows without bound
    # (a heteroclinic loop); the branch ends there, keeping its orbits, instead of raising
    from hp115id.model import examples

    wing_rock = examples.wing_rock()
    branch = hp115id.continue_orbits(wing_rock.model, wing_rock.truth, vary="a2",
                                     range=(-0.3, 8.0), points=100)
    assert branch.ended in ("stalled", "failed"), branch.ended_note
    f = branch.to_frame()
    saddle = math.sqrt(-wing_rock.truth["a1"] / wing_rock.truth["a5"])
    assert f["amp_phi"].iloc[-1] == pytest.approx(saddle, rel=0.03)
    assert f["period_s"].iloc[-1] > 2.5 * f["period_s"].iloc[0]
    assert f["a2"].max() < 8.0 and "saddle" in branch.ended_note
    assert branch.to_dict()["ended"] == branch.ended
