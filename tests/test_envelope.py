"""The sqrt(3) extrapolation and the refined growth-law fit, against known terminal amplitudes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hp115id.limitcycle.envelope import ExtrapolationError, extrapolate, extrema_envelope


def van_der_pol_record(mu: float, x0: float, duration: float, dt: float = 0.05
                       ) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration, dt)
    sol = solve_ivp(lambda _, z: [z[1], mu * (1 - z[0] ** 2) * z[1] - z[0]], (0, t[-1]),
                    [x0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853")
    return t, sol.y[0]


def test_sqrt3_rule_recovers_van_der_pol_to_2_percent() -> None:
    """mu = 0.1: lambda = (mu/2)(1 - sigma^2/4) is linear in sigma^2, where sqrt(3) is exact."""
    t, x = van_der_pol_record(0.1, 0.05, 400.0)
    result = extrapolate(t, x)
    assert result.sigma_s_sqrt3 == pytest.approx(2.0, rel=0.02)
    assert result.sigma_s_refined == pytest.approx(2.0, rel=0.005)
    assert result.lambda0 == pytest.approx(0.05, rel=0.02)
    # The inflection is where the logistic law puts it: sigma_s / sqrt(3).
    assert result.sigma_i == pytest.approx(2.0 / np.sqrt(3), rel=0.02)
    # The fitted growth law is the paper's: nu = 2 in lambda0 (1 - (sigma/sigma_s)^nu).
    assert result.growth_law[2] == pytest.approx(2.0, abs=0.05)


def test_noisy_records_scatter_matches_the_bootstrap_sd() -> None:
    """Over 8 noise seeds: the estimates scatter about as much as the bootstrap says."""
    t, x = van_der_pol_record(0.1, 0.05, 400.0)
    estimates, sds = [], []
    for seed in range(8):
        noisy = x + 0.02 * np.random.default_rng(seed).standard_normal(len(x))
        result = extrapolate(t, noisy, lowpass_hz=0.5, bootstrap=100)
        assert result.sigma_s_refined == pytest.approx(2.0, rel=0.01)
        assert result.sigma_s_sqrt3 == pytest.approx(2.0, rel=0.02)
        estimates.append(result.sigma_s_sqrt3)
        sds.append(result.sigma_s_sqrt3_sd)
    scatter = float(np.std(estimates, ddof=1))
    assert 0.4 < scatter / float(np.mean(sds)) < 2.5


def test_extrema_envelope_of_a_known_decay() -> None:
    t = np.arange(0, 60, 0.05)
    x = 0.3 * np.exp(-0.02 * t) * np.cos(2.5 * t)
    env = extrema_envelope(t, x)
    true = 0.3 * np.exp(-0.02 * env.time_s)
    np.testing.assert_allclose(env.amplitude, true, rtol=2e-3)


def test_errors_for_records_that_cannot_be_extrapolated() -> None:
    t = np.arange(0, 100, 0.05)
    with pytest.raises(ExtrapolationError, match="does not grow"):
        extrapolate(t, 0.1 * np.exp(-0.01 * t) * np.cos(2 * t))
    with pytest.raises(ExtrapolationError, match="without an inflection"):
        extrapolate(t, 0.01 * np.exp(0.02 * t) * np.cos(2 * t))
    with pytest.raises(ExtrapolationError, match="too short"):
        extrapolate(t[:100], np.cos(2 * t[:100]))
    with pytest.raises(ExtrapolationError, match="NaN"):
        extrapolate(t, np.full_like(t, np.nan))


@pytest.mark.parametrize("nu", [0.7, 1.0, 2.0, 3.5])
def test_inflection_time_is_where_the_growth_law_reaches_sigma_i(nu: float) -> None:
    """t_i is where the fitted Richards curve is at sigma_i and bends (sigma'' = 0)."""
    from hp115id.limitcycle.envelope import richards

    t = np.linspace(0.0, 400.0, 4001)
    sigma_s, k, t0 = 0.2, 0.04, 180.0
    x = richards(t, sigma_s, k, nu, t0) * np.sin(2.6 * t)
    result = extrapolate(t, x, lowpass_hz=1.5, bootstrap=0)
    law = result.growth_law
    assert richards(np.array([result.t_i]), *law)[0] == pytest.approx(result.sigma_i, rel=1e-6)
    curve = richards(t, *law)
    second = np.gradient(np.gradient(curve, t), t)
    bend = t[np.argmin(np.abs(second[200:-200])) + 200]
    assert result.t_i == pytest.approx(bend, abs=2.0)


@pytest.mark.parametrize("name", ["growth_flight_a20", "growth_simulator_a14",
                                  "coupled_flight_a21"])
def test_the_running_median_starts_the_fit_where_a_cross_validated_spline_did(
        name: str) -> None:
    """The fit's start (a running median of the envelope) leads to the optimum that a
    smoothing spline with its smoothing chosen by cross-validation led to, to the least
    squares' tolerance: the start only decides which optimum, not where it is."""
    from scipy.interpolate import make_smoothing_spline

    import hp115id
    from hp115id.limitcycle import envelope
    from hp115id.limitcycle.record import dominant_frequency_hz
    from tests.conftest import ROOT

    frame = hp115id.read_record(ROOT / "data" / "raw" / "hp115" / f"{name}.csv").frame
    t, x = frame["time"].to_numpy(), frame["beta"].to_numpy()
    points = envelope.extrema_envelope(t, x, 3 * dominant_frequency_hz(t, x))
    times, amps = points.time_s, points.amplitude
    pilot = envelope.pilot_envelope(amps)
    spline = make_smoothing_spline(times, amps)(times)
    assert np.max(np.abs(pilot - spline)) < 0.05 * np.max(amps)
    ours = envelope._fit_richards(times, amps, envelope._initial_guess(times, pilot))
    theirs = envelope._fit_richards(times, amps, envelope._initial_guess(times, spline))
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)


@pytest.mark.parametrize("nu", [0.5, 2.0, 7.0])
def test_the_richards_jacobian_is_its_derivative(nu: float) -> None:
    from hp115id.limitcycle.envelope import richards, richards_jacobian

    t = np.linspace(0.0, 400.0, 81)
    q = np.array([0.2, 0.04, nu, 180.0])
    steps = 1e-6 * np.abs(q)
    numeric = np.column_stack([(richards(t, *(q + h)) - richards(t, *(q - h))) / (2 * h[i])
                               for i, h in enumerate(np.diag(steps))])
    np.testing.assert_allclose(richards_jacobian(t, *q), numeric, rtol=1e-6, atol=1e-10)


def test_the_batched_bootstrap_fits_reach_scipys_minimum() -> None:
    """The bootstrap's draws are fitted all at once (Levenberg-Marquardt over the batch);
    every draw ends where scipy's least_squares, one draw at a time, ends: no higher sum of
    squares (beyond scipy's own tolerance), and the derived amplitudes within a thousandth of
    their bootstrap sd."""
    from hp115id.limitcycle import envelope

    t, x = van_der_pol_record(0.1, 0.05, 400.0)
    noisy = x + 0.02 * np.random.default_rng(3).standard_normal(len(x))
    samples = extrema_envelope(t, noisy, lowpass_hz=0.5)
    point = envelope._estimate(samples.time_s, samples.amplitude)
    fitted = point["curve"][2]
    rng = np.random.default_rng(0)
    amps = np.array([fitted + envelope._block_resample(samples.amplitude - fitted, 6, rng)
                     for _ in range(60)])
    batched = envelope._fit_richards_many(samples.time_s, amps, point["params"])
    one_by_one = np.array([envelope._fit_richards(samples.time_s, a, point["params"])
                           for a in amps])

    def cost(q: np.ndarray, a: np.ndarray) -> float:
        return float(np.sum((envelope.richards(samples.time_s, *q) - a) ** 2))

    for q, p, a in zip(batched, one_by_one, amps, strict=True):
        assert cost(q, a) <= cost(p, a) * (1 + 1e-8)
    sigma_s = batched[:, 0], one_by_one[:, 0]
    sigma_i = [s * (1 + q[:, 2]) ** (-1 / q[:, 2]) for s, q in zip(sigma_s, (batched, one_by_one),
                                                                  strict=True)]
    for ours, scipys in (sigma_s, sigma_i):
        assert np.max(np.abs(ours - scipys)) < 1e-3 * np.std(scipys, ddof=1)
    # rows still moving after the last iteration are finished by scipy's solver
    finished = envelope._fit_richards_many(samples.time_s, amps[:5], point["params"],
                                           iterations=1)
    assert np.max(np.abs(finished[:, 0] - one_by_one[:5, 0])) < 1e-3 * np.std(sigma_s[1],
                                                                             ddof=1)
