"""The simulator against independent truth: linear theory, the equations, its own sidecar."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import expm

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import ParameterError
from hp115id.inputs import Multisine, Table, doublet, multistep_3211
from hp115id.lateral_modes import lateral_modes
from hp115id.simulate import (
    AlphaSchedule,
    Turbulence,
    simulate,
    simulate_batch,
)
from hp115id.turbulence import dryden_side_gust
from tests.conftest import DEG, HP115_TOML


def test_small_free_response_is_the_linear_solution(hp115: Aircraft) -> None:
    """At 0.01 deg of sideslip the nonlinear response equals exp(A t) x0."""
    alpha = 14 * DEG
    x0 = np.array([0.01 * DEG, 0, 0, 0, 0])
    truth = simulate(hp115, alpha, "flight", 30.0, 0.1, x0=x0).truth
    A = LateralDynamics.from_condition(hp115.at(alpha)).state_matrix()
    # The integrator's absolute tolerance is 1e-10 per step: allow 1e-5 of the signal's size.
    atol = 1e-5 * x0[0]
    for t in (5.0, 17.3, 30.0):
        row = truth.iloc[round(t / 0.1)]
        expected = expm(A * t) @ x0
        np.testing.assert_allclose(row[["beta", "p", "r", "phi", "psi"]].to_numpy(float),
                                   expected, rtol=1e-5, atol=atol)


def test_record_oscillates_at_the_dutch_roll_frequency(hp115: Aircraft) -> None:
    alpha = 17 * DEG
    truth = simulate(hp115, alpha, "flight", 100.0, 0.05, x0=(0.001, 0, 0, 0, 0)).truth
    beta = truth.beta.to_numpy()
    ups = np.nonzero((beta[:-1] < 0) & (beta[1:] >= 0))[0]
    period = np.mean(np.diff(truth.time.to_numpy()[ups][3:]))
    dr = lateral_modes(LateralDynamics.from_condition(hp115.at(alpha))).dutch_roll
    assert 1 / period == pytest.approx(dr.frequency_hz, rel=0.005)


def test_noise_is_seeded_and_per_channel(hp115: Aircraft) -> None:
    kw = dict(duration_s=20.0, dt_s=0.05, rudder=doublet(0.02, 1.0, 1.0),
              noise_std={"beta": 0.002, "p": 0.01})
    a = simulate(hp115, 12 * DEG, seed=3, **kw)
    b = simulate(hp115, 12 * DEG, seed=3, **kw)
    c = simulate(hp115, 12 * DEG, seed=4, **kw)
    pd.testing.assert_frame_equal(a.frame, b.frame)
    assert not np.allclose(a.frame.beta, c.frame.beta)
    np.testing.assert_array_equal(a.frame.r, a.truth.r)  # no noise asked on r
    resid = a.frame.beta - a.truth.beta
    assert resid.std() == pytest.approx(0.002, rel=0.15)


def test_bad_parameters(hp115: Aircraft) -> None:
    with pytest.raises(ParameterError, match="duration"):
        simulate(hp115, 12 * DEG, duration_s=-5)
    with pytest.raises(ParameterError, match="noise on unknown channel 'q'"):
        simulate(hp115, 12 * DEG, duration_s=5, noise_std={"q": 0.1})
    with pytest.raises(ParameterError, match="initial state"):
        simulate(hp115, 12 * DEG, duration_s=5, x0=(0.0, 0.0))


def test_write_csv_with_units_and_sidecar(hp115: Aircraft, tmp_path: Path) -> None:
    result = simulate(hp115, 12 * DEG, "simulator", 5.0, 0.05, rudder=doublet(0.02, 1.0, 1.0),
                      seed=9, aircraft_path=HP115_TOML, noise_std={"beta": 0.001})
    sidecar = result.write(tmp_path / "rec.csv")
    header = (tmp_path / "rec.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["time[s]", "beta[rad]", "p[rad/s]", "r[rad/s]", "phi[rad]",
                          "psi[rad]", "ay[m/s2]"]
    meta = json.loads(sidecar.read_text())
    assert meta["variant"] == "simulator" and meta["seed"] == 9
    assert meta["alpha_deg"] == pytest.approx(12.0)
    assert len(meta["aircraft_sha256"]) == 64
    assert meta["noise_std"] == {"beta": 0.001}
    assert meta["true_parameters"]["y"] == pytest.approx(hp115.at(12 * DEG, "simulator").y)
    assert meta["inputs"]["rudder"]["kind"] == "doublet"
    back = pd.read_csv(tmp_path / "rec.csv")
    np.testing.assert_allclose(back["beta[rad]"], result.frame.beta, rtol=1e-9, atol=1e-15)
    assert not list(tmp_path.glob("*.tmp"))


def test_inputs_shapes() -> None:
    d = doublet(0.1, 1.0, 0.5)
    np.testing.assert_allclose(d([0.9, 1.2, 1.7, 2.1]), [0, 0.1, -0.1, 0])
    s = multistep_3211(1.0, 0.0, 1.0)
    np.testing.assert_allclose(s(np.arange(0.5, 8, 1.0)), [1, 1, 1, -1, -1, 1, -1, 0])
    assert s.breakpoints() == [0, 3, 5, 6, 7]
    m = Multisine(0.05, 2.0, 20.0)
    u = m(np.linspace(2.0, 22.0, 5001))
    assert np.max(np.abs(u)) == pytest.approx(0.05, rel=1e-3)
    assert m(1.0) == 0.0
    tab = Table((0.0, 1.0, 2.0), (0.0, 0.2, 0.0))
    np.testing.assert_allclose(tab([0.5, 1.5, 3.0]), [0.1, 0.1, 0.0])
    with pytest.raises(ParameterError, match="row 3"):
        Table((0.0, 1.0, 1.0), (0.0, 0.0, 0.0))


def test_rudder_doublet_yaws_nose_left_first(hp115: Aircraft) -> None:
    truth = simulate(hp115, 12 * DEG, "flight", 3.0, 0.01, rudder=doublet(0.05, 0.5, 1.0)).truth
    early = truth[(truth.time > 0.5) & (truth.time < 0.8)]
    assert (early.r.iloc[-1] < 0) and (early.dr > 0).all()


def test_dryden_gust_has_the_asked_intensity() -> None:
    """Variance and autocorrelation against the Dryden form, R(tau) = e^-x (1 - x/2), x = tau V/L.

    400 000 samples span about 1700 correlation times: sampling error of ~0.03 on each."""
    rng = np.random.default_rng(0)
    V, L, dt = 45.0, 533.0, 0.05
    gust = dryden_side_gust(400_000, dt, V, 1.5, L, rng)
    assert gust.std() == pytest.approx(1.5, rel=0.05)
    for x in (0.25, 1.0, 2.0):
        lag = round(x * L / V / dt)
        rho = np.corrcoef(gust[:-lag], gust[lag:])[0, 1]
        assert rho == pytest.approx(math.exp(-x) * (1 - x / 2), abs=0.06)


def test_turbulence_moves_the_aircraft(hp115: Aircraft) -> None:
    calm = simulate(hp115, 15 * DEG, duration_s=30.0, dt_s=0.05)
    rough = simulate(hp115, 15 * DEG, duration_s=30.0, dt_s=0.05,
                     turbulence=Turbulence(1.0), seed=2)
    assert calm.truth.beta.abs().max() == 0.0
    assert rough.truth.beta.std() > 0.002
    assert rough.truth.v_gust.std() > 0.2


def test_recovery_run_decays_as_alpha_is_reduced(hp115: Aircraft) -> None:
    schedule = AlphaSchedule(14.5 * DEG, 8 * DEG, 60.0, 10.0)
    truth = simulate(hp115, 14.5 * DEG, "simulator", 200.0, 0.1, x0=(0.25, 0, 0, 0, 0),
                     alpha_schedule=schedule).truth
    assert truth.alpha.iloc[0] == pytest.approx(14.5 * DEG)
    assert truth.alpha.iloc[-1] == pytest.approx(8 * DEG)
    assert truth.V.iloc[-1] > truth.V.iloc[0]
    sustained = truth.beta[(truth.time > 40) & (truth.time < 60)].abs().max()
    late = truth.beta[truth.time > 180].abs().max()
    assert sustained > 0.15 and late < 0.1 * sustained


def test_batch_equals_single_runs(hp115: Aircraft) -> None:
    dyn = LateralDynamics.from_condition(hp115.at(13 * DEG, "simulator"))
    x0s = np.array([[0.01, 0, 0, 0, 0], [0.2, 0, 0, 0, 0], [0.0, 0.3, 0, 0, 0]])
    batch = simulate_batch(dyn, x0s, 60.0, 0.1)
    for i, x0 in enumerate(x0s):
        single = simulate(hp115, 13 * DEG, "simulator", 60.0, 0.1, x0=x0).truth
        np.testing.assert_allclose(batch.states[i, 0], single.beta, rtol=1e-5, atol=1e-7)
    assert math.isclose(batch.time_s[-1], 60.0)
