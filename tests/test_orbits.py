"""Periodic orbits, trim and modes of any model (hp115id.analysis) against analytic truth:
the Hopf normal form, the Bautin (generalized Hopf) normal form, Van der Pol; Floquet
multipliers and the neutral directions of a symmetry."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import hp115id
from hp115id.analysis.equilibrium import TrimError
from hp115id.analysis.orbit import ShootingError, floquet, neutral_directions
from hp115id.errors import ComputationError, ParameterError


def hopf_model(mu: float = 0.25) -> hp115id.Model:
    """Supercritical Hopf normal form: r' = mu r - r^3, theta' = 1 (amplitude sqrt(mu))."""
    return hp115id.Model(states=["x", "y"],
                         equations={"x": "mu*x - y - x*(x**2 + y**2)",
                                    "y": "x + mu*y - y*(x**2 + y**2)"},
                         outputs={"x": "x"}, start={"mu": mu}, name="hopf")


def bautin_model(mu: float = -0.2) -> hp115id.Model:
    """Generalized Hopf normal form: r' = mu r + r^3 - r^5, theta' = 1."""
    return hp115id.Model(states=["x", "y"], define={"r2": "x**2 + y**2"},
                         equations={"x": "mu*x - y + x*(r2 - r2**2)",
                                    "y": "x + mu*y + y*(r2 - r2**2)"},
                         outputs={"x": "x"}, start={"mu": mu}, name="bautin")


def van_der_pol(mu: float = 1.0) -> hp115id.Model:
    return hp115id.Model(states=["x", "v"],
                         equations={"x": "v", "v": "mu*(1 - x**2)*v - x"},
                         outputs={"x": "x"}, start={"mu": mu}, name="van_der_pol")


# ------------------------------------------------------------------ analytic orbits
def test_hopf_normal_form_orbit_is_the_circle_of_radius_sqrt_mu() -> None:
    orbit = hp115id.periodic_orbit(hopf_model(0.25), None, {"x": 0.4, "y": 0.0}, period_s=6.0)
    assert orbit.amplitudes()["amp_x"] == pytest.approx(0.5, rel=1e-6)
    assert orbit.amplitudes()["amp_y"] == pytest.approx(0.5, rel=1e-6)
    assert orbit.period_s == pytest.approx(2 * math.pi, rel=1e-8)
    # the radial multiplier: exp(d(mu r - r^3)/dr * T) = exp(-2 mu 2 pi)
    assert orbit.multiplier_max == pytest.approx(math.exp(-2 * 0.25 * 2 * math.pi), rel=1e-6)
    assert orbit.stable
    radius = np.hypot(orbit.samples[:, 0], orbit.samples[:, 1])
    assert np.max(np.abs(radius - 0.5)) < 1e-6


def test_bautin_normal_form_has_the_two_cycles_and_their_multipliers() -> None:
    mu = -0.2
    model = bautin_model(mu)
    for r2, stable in (((1 + math.sqrt(1 + 4 * mu)) / 2, True),
                       ((1 - math.sqrt(1 + 4 * mu)) / 2, False)):
        r = math.sqrt(r2)
        orbit = hp115id.periodic_orbit(model, None, {"x": 1.02 * r, "y": 0.0}, period_s=6.0)
        assert orbit.amplitudes()["amp_x"] == pytest.approx(r, rel=1e-6)
        exact = math.exp(2 * math.pi * (mu + 3 * r2 - 5 * r2**2))
        assert orbit.multiplier_max == pytest.approx(exact, rel=1e-5)
        assert orbit.stable is stable


def test_van_der_pol_period_and_amplitude_match_the_known_values() -> None:
    # mu = 1: T = 6.663286859323..., max x = 2.00861986... (e.g. Strogatz; checked here
    # against a long solve_ivp run to steady state as well)
    orbit = hp115id.periodic_orbit(van_der_pol(1.0), None, {"x": 2.0, "v": 0.0},
                                   period_s=6.5, steps=2000)
    assert orbit.period_s == pytest.approx(6.663286859323, rel=1e-7)
    assert orbit.peaks()["peak_x"] == pytest.approx(2.0086198, rel=1e-6)
    assert orbit.stable and 0 < orbit.multiplier_max < 1


def test_van_der_pol_against_integration_to_steady_state() -> None:
    from scipy.integrate import solve_ivp

    mu = 2.0
    orbit = hp115id.periodic_orbit(van_der_pol(mu), None, {"x": 2.0, "v": 0.0},
                                   period_s=7.5, steps=2000)
    sol = solve_ivp(lambda t, z: [z[1], mu * (1 - z[0]**2) * z[1] - z[0]], (0, 400),
                    [0.1, 0.0], rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(300, 400, 200001)
    x = sol.sol(t)[0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    crossings = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    assert orbit.period_s == pytest.approx(float(np.mean(np.diff(crossings))), rel=1e-6)
    assert orbit.amplitudes()["amp_x"] == pytest.approx(0.5 * (x.max() - x.min()), rel=1e-5)


def test_multipliers_of_a_linear_flow_are_its_exponentials() -> None:
    # an orbit of the Hopf form seen through floquet(): the trivial multiplier is set apart
    orbit = hp115id.periodic_orbit(hopf_model(0.25), None, {"x": 0.4, "y": 0.0}, period_s=6.0)
    moduli = sorted(abs(complex(m)) for m in orbit.multipliers)
    assert moduli[-1] == pytest.approx(1.0, abs=1e-6)  # the trivial one
    assert orbit.neutral == 0


def test_neutral_directions_found_when_the_trivial_multiplier_is_only_near_one() -> None:
    # the discrete flow keeps a symmetry's multiplier 1 to rounding, the trivial one only to
    # the integration error: the neutral direction must be found all the same
    M = np.diag([1 + 1e-7, 1.0, 0.5])
    across = neutral_directions(M, np.array([1.0, 0.0, 0.0]))
    assert across.shape == (1, 3)
    assert abs(across[0, 1]) == pytest.approx(1.0)
    _, largest, stable, neutral = floquet(M, np.array([1.0, 0.0, 0.0]))
    assert neutral == 1 and largest == pytest.approx(0.5) and stable


def test_neutral_directions_exclude_the_flow_itself() -> None:
    M = np.diag([1.0, 1.0, 0.5])
    across = neutral_directions(M, np.array([1.0, 0.0, 0.0]))
    assert across.shape == (1, 3) and abs(across[0, 1]) == pytest.approx(1.0)
    assert neutral_directions(np.diag([1.0, 0.3, 0.5]), np.array([1.0, 0.0, 0.0])).shape[0] == 0


def test_orbit_guess_from_a_simulated_motion() -> None:
    model = van_der_pol(1.0)
    t = np.arange(0, 60, 0.02)
    sim = model.simulate(None, pd.DataFrame({"time": t, "x": 0 * t}), x0={"x": 0.5, "v": 0.0})
    orbit = hp115id.periodic_orbit(model, None, sim, steps=2000)
    assert orbit.period_s == pytest.approx(6.663286859323, rel=1e-7)


def test_orbit_result_round_trips_and_tables(tmp_path) -> None:
    orbit = hp115id.periodic_orbit(hopf_model(0.25), None, {"x": 0.4, "y": 0.0}, period_s=6.0)
    back = hp115id.PeriodicOrbit.read(tmp_path / "o.json") if orbit.to_json(
        tmp_path / "o.json") else None
    assert back is not None and back.period_s == orbit.period_s
    assert np.array_equal(back.samples, orbit.samples)
    row = orbit.to_frame()
    assert list(row.columns) == ["period_s", "amp_x", "amp_y", "peak_x", "peak_y",
                                 "harmonic_x", "harmonic_y", "multiplier_max", "stable"]
    assert row["harmonic_x"].iloc[0] == pytest.approx(0.5, rel=1e-6)  # a pure sine
    data = orbit.to_dict()
    assert data["frequency_hz"] == pytest.approx(1 / (2 * math.pi), rel=1e-8)
    assert orbit.plot() is not None


# ------------------------------------------------------------------ trim and modes
def test_trim_and_modes_of_the_hopf_form() -> None:
    model = hopf_model(0.25)
    eq = hp115id.trim(model, None, guess={"x": 0.1, "y": 0.05})
    assert max(abs(eq.states["x"]), abs(eq.states["y"])) < 1e-12
    md = hp115id.modes(model, None, at=eq)
    eig = np.sort_complex(np.asarray(md.eigenvalues))
    assert np.allclose(eig, [0.25 - 1j, 0.25 + 1j], atol=1e-12)
    frame = md.to_frame()
    assert frame["frequency_hz"].iloc[0] == pytest.approx(1 / (2 * math.pi), rel=1e-10)
    assert frame["damping_ratio"].iloc[0] == pytest.approx(-0.25 / math.hypot(0.25, 1))
    ss = md.to_control()
    assert np.allclose(np.sort_complex(ss.poles()), eig)


def test_trim_with_a_free_input_solves_for_it() -> None:
    model = hp115id.Model(states=["x"], inputs=["u"], equations={"x": "-a*x + u - 1"},
                          outputs={"x": "x"}, start={"a": 2.0})
    eq = hp115id.trim(model, None, fix={"x": 0.5}, free=["u"])
    assert eq.inputs["u"] == pytest.approx(2.0, abs=1e-12)
    back = hp115id.Equilibrium.from_json_object(__import__("json").loads(eq.to_json()))
    assert back.inputs == eq.inputs


# ------------------------------------------------------------------ bad input
def test_a_guess_that_does_not_converge_is_a_computation_error() -> None:
    with pytest.raises(ShootingError, match="guess") as info:
        hp115id.periodic_orbit(hopf_model(-0.5), None, {"x": 0.4, "y": 0.0}, period_s=6.0)
    assert isinstance(info.value, ComputationError)


def test_trim_that_finds_nothing_is_a_computation_error() -> None:
    model = hp115id.Model(states=["x"], equations={"x": "x**2 + 1"}, outputs={"x": "x"})
    with pytest.raises(TrimError, match="no equilibrium"):
        hp115id.trim(model, None, guess={"x": 0.3})


def test_unknown_names_and_free_inputs_are_parameter_errors() -> None:
    model = hopf_model()
    with pytest.raises(ParameterError, match="'z' is not a state"):
        hp115id.periodic_orbit(model, None, {"z": 0.4}, period_s=6.0)
    with pytest.raises(ParameterError, match="mu"):
        hp115id.periodic_orbit(model, {"muu": 1.0}, {"x": 0.4, "y": 0.0}, period_s=6.0)
    with pytest.raises(ParameterError, match="input"):
        hp115id.trim(model, None, free=["u"])
    with pytest.raises(ParameterError, match="period"):
        hp115id.periodic_orbit(model, None, {"x": 0.4, "y": 0.0}, period_s=-1.0)


def test_shooting_that_falls_onto_the_equilibrium_is_an_error_not_an_orbit() -> None:
    # the closing equations hold at the equilibrium too: from inside the cycle (r = 0.076,
    # the cycle at 0.14) Newton's step heads for it; below the Hopf point (no cycle) the
    # orbit once "converged" with an amplitude of 7e-10
    for mu in (0.0196, -0.002):
        with pytest.raises(ShootingError, match="equilibrium"):
            hp115id.periodic_orbit(hopf_model(mu), None, {"x": 0.0758, "y": 0.0},
                                   period_s=6.28)
