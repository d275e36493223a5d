"""The coupled equations (hp115id.coupled): the paper's equations at small amplitude, consistent
attitude kinematics, alpha at twice the Dutch-roll frequency as the paper's Fig. 7 shows, and
the bundled coupled records against the theory (paper Fig. 13)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.coupled import COUPLED_STATES, CoupledDynamics, Longitudinal, simulate_coupled
from hp115id.coupling_effects import COUPLING_CASES, CouplingStudy
from hp115id.errors import ParameterError
from hp115id.limitcycle.lateral import predict_exact
from hp115id.limitcycle.record import extrapolate_record
from hp115id.simulate import simulate
from tests.conftest import DEG, ROOT
from tests.test_cli import run

RAW = ROOT / "data" / "raw" / "hp115"


def test_trimmed_level_flight_is_an_equilibrium(hp115: Aircraft) -> None:
    model = CoupledDynamics(hp115, 21 * DEG, "flight")
    x0 = model.initial_state(0.0)
    np.testing.assert_allclose(model.rhs(0.0, x0), 0.0, atol=1e-12)
    # the lateral coefficients at the trim are the paper's
    paper = hp115.at(21 * DEG, "flight").dynamics()
    lateral = model.lateral_at(21 * DEG)
    np.testing.assert_allclose(lateral["Nb"], paper.Nb, rtol=1e-9)
    assert lateral["Yp"] == pytest.approx(paper.Yp, rel=1e-9)


@pytest.mark.parametrize("alpha_deg", [15.0, 21.0])
def test_small_motions_are_those_of_the_papers_equations(hp115: Aircraft,
                                                         alpha_deg: float) -> None:
    """Linearised, the coupled equations are Eqs. (1a)-(1e) plus a decoupled longitudinal
    motion: the sideslip of the two agrees, and the difference is of second order (a tenth of
    the start gives a hundredth of the relative difference, within a factor of three)."""
    def difference(beta0_deg: float) -> float:
        paper = simulate(hp115, alpha_deg * DEG, "flight", 40.0, 0.05,
                         x0=(beta0_deg * DEG, 0, 0, 0, 0)).truth
        coupled = simulate_coupled(hp115, alpha_deg * DEG, "flight", 40.0, 0.05,
                                   beta0_rad=beta0_deg * DEG).truth
        return float(np.abs(coupled.beta - paper.beta).max() / np.abs(paper.beta).max())

    small, large = difference(0.1), difference(1.0)
    assert small < 1e-3
    assert 10 < large / small < 300


def test_the_attitude_obeys_the_euler_kinematics(hp115: Aircraft) -> None:
    """At 20-30 deg of bank the Euler angles of the integrated quaternion satisfy
    phi' = p + tan(theta) (q sin(phi) + r cos(phi)) and theta' = q cos(phi) - r sin(phi)."""
    rec = simulate_coupled(hp115, 21 * DEG, "flight", 30.0, 0.01, beta0_rad=8 * DEG).truth
    t = rec.time.to_numpy()
    phi, theta = np.unwrap(rec.phi.to_numpy()), rec.theta.to_numpy()
    p, q, r = rec.p.to_numpy(), rec.q.to_numpy(), rec.r.to_numpy()
    assert np.abs(phi).max() > 15 * DEG
    phi_dot = p + np.tan(theta) * (q * np.sin(phi) + r * np.cos(phi))
    theta_dot = q * np.cos(phi) - r * np.sin(phi)
    np.testing.assert_allclose(np.gradient(phi, t)[5:-5], phi_dot[5:-5], atol=2e-4)
    np.testing.assert_allclose(np.gradient(theta, t)[5:-5], theta_dot[5:-5], atol=2e-4)


def test_alpha_oscillates_at_twice_the_dutch_roll_frequency(hp115: Aircraft) -> None:
    """The paper (line 60): "a small-amplitude oscillation of twice the lateral frequency"
    in alpha, its mean "sensibly constant"."""
    rec = simulate_coupled(hp115, 13 * DEG, "simulator", 200.0, 0.05, beta0_rad=3 * DEG).truth
    last = rec[rec.time > 100]
    f = np.fft.rfftfreq(len(last), 0.05)

    def peak(x: np.ndarray) -> float:
        spectrum = np.abs(np.fft.rfft(x - x.mean()))
        return float(f[np.argmax(spectrum)])

    df = f[1]
    assert peak(last.alpha.to_numpy()) == pytest.approx(2 * peak(last.beta.to_numpy()),
                                                        abs=1.5 * df)
    assert abs(last.alpha.mean() - 13 * DEG) < 0.2 * DEG
    assert 0.05 * DEG < (last.alpha.max() - last.alpha.min()) / 2 < 1 * DEG


def test_longitudinal_numbers_are_checked() -> None:
    with pytest.raises(ParameterError, match="short_period_hz"):
        Longitudinal(short_period_hz=0.0)
    with pytest.raises(ParameterError, match="CD0"):
        Longitudinal(CD0=-0.1)


@pytest.mark.parametrize("name", ["coupled_simulator_a13", "coupled_flight_a21"])
def test_the_theory_overestimates_the_coupled_records_amplitude(hp115: Aircraft,
                                                                name: str) -> None:
    """The paper (line 64): the amplitude's variation with alpha "is predicted satisfactorily,
    although its magnitude is overestimated". The coupled records settle well below the exact
    orbit of the paper's equations; their extrapolation names the equations and reports the
    steady amplitude of the record's end instead of an orbit of equations it was not flown
    with."""
    ext = extrapolate_record(RAW / f"{name}.csv")
    meta = ext.meta
    assert meta["equations"] == "coupled" and meta["sigma_s_true"] is None
    assert ext.theory is None
    theory = predict_exact(hp115.at(meta["alpha_deg"] * DEG, meta["variant"]).dynamics())
    assert theory.stable is not None
    ratio = meta["sigma_end"] / theory.stable.sigma_s_rad
    assert 0.2 < ratio < 0.8, ratio
    assert meta["sigma_end_sd"] < 0.05 * meta["sigma_end"]
    assert math.isfinite(ext.sigma_s_sqrt3)


def test_coupling_study_command_writes_its_table_figure_and_result(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, table, plot = tmp_path / "study.json", tmp_path / "study.md", tmp_path / "study"
    code, _, err = run(["coupling-study", "--alpha-deg", "21", "--duration", "240",
                              "--out", str(out), "--table", str(table), "--plot", str(plot),
                              "--quiet"], capsys)
    assert code == 0, err
    study = CouplingStudy.read(out)
    frame = study.to_frame()
    assert frame["case"].iloc[0] == "paper's equations (exact orbit)"
    assert list(frame["case"].iloc[1:]) == list(COUPLING_CASES)
    assert frame["over_theory"].iloc[0] == 1.0
    # the gyroscopic coupling is what lowers the amplitude most (see the module's findings)
    by_case = frame.set_index("case")["sideslip_deg"]
    assert by_case["+ inertial coupling (all effects)"] < 0.7 * by_case[
        "+ lateral coefficients at alpha(t), V(t)"]
    assert (frame["frequency_hz"].iloc[1:] - study.theory_frequency_hz).abs().max() < 0.02
    assert table.is_file() and (tmp_path / "study.png").is_file()
    assert "| case |" in table.read_text()
    code, _, err = run(["coupling-study", "--alpha-deg", "15", "--duration", "240"], capsys)
    assert code == 2 and "no stable limit cycle" in err and "Traceback" not in err
    code, _, err = run(["coupling-study", "--duration", "100"], capsys)
    assert code == 2 and "--duration must be >= 180 s" in err


def test_flown_as_a_model_the_motion_is_the_integrators_at_the_records_tolerance(
        hp115: Aircraft) -> None:
    """The coupling study flies the equations as a compiled model (RK4, SUBSTEPS steps per
    0.1 s) where the records use DOP853 at rtol 1e-8 on the Python right-hand side: over
    200 s of the all-effects case at 21 deg the sideslip differs by under 1e-5 of its
    amplitude, what the study's three-digit ratios can never show."""
    dynamics = CoupledDynamics(hp115, 21 * DEG, "flight")
    flown = dynamics.fly(200.0, 0.1, beta0_rad=0.06)
    integrated = simulate_coupled(hp115, 21 * DEG, "flight", 200.0, 0.1,
                                  beta0_rad=0.06).truth
    assert list(flown.columns) == ["time", *COUPLED_STATES]
    np.testing.assert_array_equal(flown.time, integrated.time)
    beta = integrated.beta.to_numpy()
    assert np.max(np.abs(flown.beta.to_numpy() - beta)) < 1e-5 * np.max(np.abs(beta))
    np.testing.assert_allclose(flown.alpha, integrated.alpha, rtol=0, atol=1e-6)


@pytest.mark.parametrize("case", list(COUPLING_CASES))
def test_the_compiled_model_is_the_right_hand_side(hp115: Aircraft, case: str) -> None:
    """:meth:`CoupledDynamics.as_model` evaluates :meth:`CoupledDynamics.rhs` (the
    reference) to rounding, with every effect on or off, inputs included, at states far
    from the trim (40 deg of bank, a quaternion off unit length)."""
    dynamics = CoupledDynamics(hp115, 21 * DEG, "flight", Longitudinal(**COUPLING_CASES[case]))
    model = dynamics.as_model()
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = dynamics.initial_state(0.0)
        x[:6] += rng.normal(0, [0.15, 0.3, 0.2, 3.0, 0.05, 0.1])
        quaternion = rng.normal(0, 1, 4)
        x[6:] = quaternion / np.linalg.norm(quaternion) * (1 + rng.normal(0, 1e-3))
        u = rng.normal(0, 0.05, 2)
        expected = dynamics.rhs(0.0, x, tuple(u))
        derivative, outputs = model.evaluate(x, u)
        np.testing.assert_allclose(derivative, expected, rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(outputs, x)


def test_flying_out_of_the_tabulated_alpha_is_an_error(hp115: Aircraft) -> None:
    with pytest.raises(ParameterError, match="alpha left the model's range"):
        CoupledDynamics(hp115, 21 * DEG, "flight").fly(100.0, 0.1, beta0_rad=0.5)


def test_a_variants_larger_lift_trims_slower_and_the_coupled_trim_still_holds(
        hp115: Aircraft) -> None:
    """The paper's tunnel model had a larger lift (Discussion): ``lift_scale`` on C_L lowers
    the trimmed speed by its square root, and the coupled equations trim there too."""
    variants = dict(hp115.variants)
    variants["heavy_lift"] = variants["simulator"].model_copy(update={"lift_scale": 1.44})
    model = hp115.model_copy(update={"variants": variants})
    a = 13 * DEG
    assert model.trim_speed(a, "heavy_lift") == pytest.approx(
        model.trim_speed(a, "simulator") / 1.2, rel=1e-12)
    assert model.at(a, "heavy_lift").V == pytest.approx(model.trim_speed(a, "heavy_lift"))
    coupled = CoupledDynamics(model, a, "heavy_lift")
    np.testing.assert_allclose(coupled.rhs(0.0, coupled.initial_state(0.0)), 0.0, atol=1e-12)


def test_simulate_flies_the_coupled_equations_from_the_command_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import hp115id

    out = tmp_path / "coupled.csv"
    code, _, err = run(["simulate", "--out", str(out), "--alpha-deg", "21", "--beta0-deg",
                        "3", "--duration", "40", "--equations", "coupled", "--quiet"], capsys)
    assert code == 0, err
    record = hp115id.read_record(out)
    assert {"q", "theta", "alpha", "V"} <= set(record.channels)
    assert np.ptp(record.frame["alpha"]) > 0.01 * DEG   # alpha moves: the coupling
    code, _, err = run(["simulate", "--out", str(tmp_path / "x.csv"), "--equations", "coupled",
                        "--turbulence-sigma", "1"], capsys)
    assert code == 2 and "drop --turbulence-sigma" in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()
