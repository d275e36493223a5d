"""Filter error's gain bound (FVSysID's diag(K C) <= 1): the measure against its closed form,
the projection of a step onto the bound against the exact constrained minimum, and the
bound's effect on a simulated record."""

from __future__ import annotations

import numpy as np
import pytest

from hp115id.errors import ParameterError
from hp115id.estimation.gain_bound import (
    GainBound,
    fvsysid_gain_times_c,
    is_feasible,
    project_step,
)
from hp115id.estimation.ml import Problem, maximum_likelihood


@pytest.mark.parametrize("q", [1e-3, 0.05, 2.0])
def test_a_measured_random_walk_has_k_c_equal_to_q_sqrt_dt_over_r(q: float) -> None:
    """x' = w (density q), z = x + v (sd r): the continuous Riccati equation gives
    P = q r sqrt(dt), so K C = q sqrt(dt) / r: the bound 1 is reached where q^2 dt = r^2."""
    dt, r = 0.05, 0.01
    kc = fvsysid_gain_times_c(np.zeros((1, 1)), np.ones((1, 1)), np.array([q]),
                              np.array([r]), dt)
    assert kc[0, 0] == pytest.approx(q * np.sqrt(dt) / r, rel=1e-7)


def test_a_damped_state_against_the_scalar_riccati_root() -> None:
    """x' = a x + w: P solves 2 a P - P^2 / (r^2 dt) + q^2 = 0."""
    a, q, r, dt = -2.0, 0.3, 0.02, 0.04
    P = (a + np.sqrt(a * a + q * q / (r * r * dt))) * r * r * dt
    kc = fvsysid_gain_times_c(np.array([[a]]), np.ones((1, 1)), np.array([q]),
                              np.array([r]), dt)
    assert kc[0, 0] == pytest.approx(P / r**2, rel=1e-7)


def _random_walk_bound(dt: float = 0.05, r: float = 0.01) -> GainBound:
    """The bound on parameter vector [a, q^2]: a free, q^2 the intensity's variance."""
    def linearised(thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        P = len(thetas)
        return (np.zeros((P, 1, 1)), np.ones((P, 1, 1)),
                np.sqrt(np.maximum(thetas[:, 1:2], 0.0)))
    return GainBound(linearised, np.array([r]), dt)


def test_a_step_over_the_bound_is_projected_onto_it_in_the_metric() -> None:
    """With the constraint q^2 <= r^2 / dt (K C <= 1), the projection of theta + step in
    a metric W is the minimum of (x - target)' W (x - target) on the bound: here the
    intensity lands on the bound and the free parameter moves by the metric's coupling."""
    bound = _random_walk_bound()
    limit_var = 0.01**2 / 0.05
    theta = np.array([0.0, 0.5 * limit_var])
    step = np.array([1.0, 2.0 * limit_var])           # target q^2 = 2.5 x the limit
    W = np.array([[2.0, 0.5], [0.5, 1.0]])
    lo, hi = np.array([-np.inf, 0.0]), np.array([np.inf, np.inf])
    trial = project_step(bound, theta, step, W, lo, hi)
    assert trial[1] == pytest.approx(limit_var, rel=1e-6)
    target = theta + step
    # on the line q^2 = limit, the minimiser of the quadratic: a = ta - W01/W00 (q^2 - tq)
    expected_a = target[0] - W[0, 1] / W[0, 0] * (limit_var - target[1])
    assert trial[0] == pytest.approx(expected_a, rel=1e-6)
    assert is_feasible(bound, trial)
    inside = project_step(bound, theta, 0.1 * step, W, lo, hi)
    assert np.allclose(inside, theta + 0.1 * step)     # a feasible step is left alone


def test_a_bound_that_is_not_positive_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    """diag(K C) is never negative: a bound of 0 or below would hold every intensity at zero
    and report it as the bound's; the file's key and the estimator's argument say so."""
    from hp115id.errors import ParameterError
    from hp115id.estimation.filter_error import FilterError
    from tests.conftest import ROOT
    from tests.test_cli import run
    from tests.test_frequency_domain import clean_record

    for value in ("0", "-1"):
        code, _, err = run(["estimate", str(ROOT / "pipelines" / "hp115.toml"), "--method",
                            "fem", "--set", f"gain_bound={value}", "--quiet"], capsys)
        assert code == 2 and "estimate.fem.gain_bound" in err and "Traceback" not in err, err
    spec, frame, _ = clean_record(alpha_deg=15.0)
    with pytest.raises(ParameterError, match="gain_bound must be a positive number"):
        FilterError(spec, ["n1"], ["r"], gain_bound=0.0).fit(frame)


def test_an_intensity_without_information_is_conditioned_on_not_an_error() -> None:
    """Unbounded, filter error's intensity on a measured state can grow until the filter
    follows the measurement so closely that the likelihood no longer changes with it (Twin
    Otter maneuver 17, the relaxed form: q_p^2 = 1.3e4, its information exactly 0). Such a
    parameter is held where it is while the others are fitted (a zero diagonal made every
    Levenberg-Marquardt step singular: the fit stopped at its start), and the covariance is
    conditional on the parameters the caller names as undetermined (their se NaN), the
    others' what the fit without them gives. A singular matrix the named parameters do not
    explain still raises, naming the combination."""
    t = np.linspace(0.0, 2.0, 200)
    rng = np.random.default_rng(3)
    z = (2.0 * np.sin(3 * t) + 0.01 * rng.standard_normal(t.size))[None]

    def predict(thetas: np.ndarray) -> np.ndarray:   # the second parameter has no effect
        return (thetas[:, :1] * np.sin(3 * t))[:, None, :]

    problem = [Problem("r", z, predict)]
    start, lo, hi = np.array([0.5, 7.0]), np.array([-np.inf, 0.0]), np.full(2, np.inf)
    with pytest.raises(ParameterError, match="combination involves q_x"):
        maximum_likelihood(problem, ["k", "q_x"], start, lo, hi)
    with pytest.raises(ParameterError, match="combination involves q_x"):
        maximum_likelihood(problem, ["k", "q_x"], start, lo, hi, undetermined=lambda _: [0])
    fit = maximum_likelihood(problem, ["k", "q_x"], start, lo, hi, undetermined=lambda _: [1])
    alone = maximum_likelihood(problem, ["k"], start[:1], lo[:1], hi[:1])
    assert fit.converged and fit.theta[1] == 7.0
    assert fit.theta[0] == pytest.approx(alone.theta[0], rel=1e-9)
    assert fit.cov[0, 0] == pytest.approx(alone.cov[0, 0], rel=1e-9)
    assert fit.cov_corrected[0, 0] == pytest.approx(alone.cov_corrected[0, 0], rel=1e-9)
    assert np.isnan(fit.cov[1]).all() and np.isnan(fit.cov[:, 1]).all()
    assert np.isnan(fit.cov_corrected[1, 1])
