"""Uncertainty carried to the limit cycle: Monte Carlo against the delta method, averaging
against exact orbits draw by draw, existence against the divergence angle."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.modes_over_alpha import (
    divergence_alpha_fast,
    divergence_alpha_many,
    divergence_alpha_rad,
)
from hp115id.parallel import JoblibBackend, run_tasks
from hp115id.uncertainty import (
    RelativeCovariance,
    UncertaintyStudy,
    from_estimate,
    limit_cycle_draw,
    limit_cycle_draws,
    predict_cycles,
)
from tests.conftest import HP115_TOML

NAMES = ("n1", "n3", "nr", "lp")


def small() -> RelativeCovariance:
    """Relative sd 1 % (n1), 2 % (n3), 0.5 % (nr, lp), n1 and n3 correlated (rho 0.5). The
    damping derivatives are kept small: the Dutch-roll damping crosses zero slowly, so the
    divergence angle moves about 1 deg per 1 % of lp (a 3 % sd on nr and lp would put it
    anywhere between 17 and 25 deg)."""
    sd = np.array([0.01, 0.02, 0.005, 0.005])
    corr = np.eye(4)
    corr[0, 1] = corr[1, 0] = 0.5
    return RelativeCovariance(NAMES, corr * np.outer(sd, sd))


def test_relative_covariance_from_an_estimate(tmp_path: Path) -> None:
    path = tmp_path / "est.json"
    path.write_text(json.dumps({
        "parameters": {"a": {"value": 2.0, "se": 0.1, "se_corrected": 0.2},
                       "b": {"value": -4.0, "se": 0.4, "se_corrected": 0.4}},
        "covariance": {"a": {"a": 0.01, "b": 0.02}, "b": {"a": 0.02, "b": 0.16}}}))
    names, cov, _ = from_estimate(path, ["a", "b"], "conventional")
    assert names == ["a", "b"]
    np.testing.assert_allclose(cov, [[0.0025, -0.0025], [-0.0025, 0.01]])
    _, corrected, _ = from_estimate(path, ["a", "b"])
    np.testing.assert_allclose(np.sqrt(np.diag(corrected)), [0.1, 0.1])
    with pytest.raises(ParameterError, match=r"no estimate of \['c'\]"):
        from_estimate(path, ["c"])
    with pytest.raises(ParameterError, match="already come from another source"):
        RelativeCovariance.combine([(["a"], np.eye(1), "x"), (["a"], np.eye(1), "y")])


def test_fast_divergence_angle_is_brents(hp115: Aircraft) -> None:
    for variant in ("flight", "simulator"):
        fast = divergence_alpha_fast(hp115, variant)
        brent = divergence_alpha_rad(hp115, variant)
        assert fast is not None and brent is not None
        assert math.degrees(abs(fast - brent)) < 1e-3


def test_divergence_angles_of_many_copies_at_once_are_each_copys(hp115: Aircraft) -> None:
    """``divergence_alpha_many`` (two batched eigenvalue computations for every copy) gives
    ``divergence_alpha_fast`` of each scaled copy to 1e-9 rad, NaN for a copy whose
    Dutch roll stays damped over the whole range (n_r twenty times the model's)."""
    factors = {"lp": np.array([1.0, 0.97, 1.03, 1.0]), "nr": np.array([1.0, 1.02, 0.98, 20.0])}
    many = divergence_alpha_many(hp115, "flight", factors)
    for d in range(4):
        one = divergence_alpha_fast(hp115.scaled({k: float(v[d]) for k, v in factors.items()}),
                                    "flight")
        if d == 3:
            assert one is None and math.isnan(many[d])
        else:
            assert one is not None and many[d] == pytest.approx(one, abs=1e-9)
    assert len(set(many[:3].tolist())) == 3


def test_a_chunk_of_draws_at_once_is_each_draw() -> None:
    """The batched draws (``limit_cycle_draws``: one averaging and two eigenvalue batches per
    chunk) give what each draw gives alone, by either method, the nominal task included; a
    chunk of tasks from different studies is computed study by study."""
    for method, alphas in (("approx", [19.0, 22.0, 26.0]), ("exact", [23.0])):
        study = UncertaintyStudy(HP115_TOML, "flight", small(), alphas, method, seed=5)
        work = study.tasks(6)
        alone = [limit_cycle_draw(task) for task in work]
        assert json.dumps(limit_cycle_draws(work)) == json.dumps(alone)
        assert alone[0]["eps"] == [0.0] * len(NAMES)
    other = UncertaintyStudy(HP115_TOML, "simulator", small(), [13.0], seed=5).tasks(2)
    mixed = [work[1], other[1], work[2]]
    assert json.dumps(limit_cycle_draws(mixed)) == json.dumps(
        [limit_cycle_draw(task) for task in mixed])
    chunked = run_tasks(limit_cycle_draw, work, chunk_size=4)
    assert json.dumps(chunked.results) == json.dumps(alone)


def test_monte_carlo_matches_the_delta_method_away_from_onset() -> None:
    """Small uncertainties, alphas above divergence (19.0 deg, sd 0.5 deg here): the
    linearisation holds, so the Monte Carlo sd of sigma_s and the delta-method sd agree
    within 10 % (2000 draws: the sampling error of an sd is 1.6 %). At 19.2 deg sigma_s goes
    as sqrt(alpha - alpha_div) and a cycle does not always exist: flagged."""
    study = UncertaintyStudy(HP115_TOML, "flight", small(), [19.2, 21.0, 24.0, 28.0],
                             seed=7).run(2000, JoblibBackend(2))
    frame = study.summary()
    well_above = frame[frame.alpha_deg >= 21]
    ratio = well_above.sigma_s_delta_sd_rad / well_above.sigma_s_sd_rad
    assert np.all(np.abs(ratio - 1) < 0.10), ratio.tolist()
    assert not well_above.disagree.any()
    assert bool(frame.loc[frame.alpha_deg == 19.2, "disagree"].iloc[0])
    # A stable cycle exists exactly where alpha is above the draw's divergence angle.
    assert study.result_ is not None
    draws = [r for r in study.result_.results[1:] if r is not None]
    div = np.array([r["divergence_alpha_deg"] for r in draws])
    p_above = float(np.mean(div < 19.2))
    assert frame.p_exists.iloc[0] == pytest.approx(p_above, abs=0.01)
    d = study.divergence()
    assert d["delta_sd_deg"] == pytest.approx(d["sd_deg"], rel=0.1)


def test_same_draws_give_the_same_answer_whatever_the_backend() -> None:
    study = UncertaintyStudy(HP115_TOML, "flight", small(), [22.0], seed=3)
    a = study.run(60).result_
    b = study.run(60, JoblibBackend(2), chunk_size=7).result_
    assert a is not None and b is not None
    assert json.dumps(a.results) == json.dumps(b.results)


@pytest.mark.slow
def test_exact_orbits_follow_the_averaging_draw_by_draw() -> None:
    """The same 12 draws through exact periodic orbits and through averaging: per draw the
    amplitudes agree within 0.5 % (the averaging's own error on this model is <= 0.22 %)."""
    exact = UncertaintyStudy(HP115_TOML, "flight", small(), [23.0], "exact", seed=11)
    approx = UncertaintyStudy(HP115_TOML, "flight", small(), [23.0], "approx", seed=11)
    ex = exact.run(12).result_
    ap = approx.run(12).result_
    assert ex is not None and ap is not None
    for e, a in zip(ex.results, ap.results, strict=True):
        assert e is not None and a is not None
        assert e["eps"] == a["eps"]
        assert e["sigma_s_rad"][0] == pytest.approx(a["sigma_s_rad"][0], rel=5e-3)


def test_nominal_draw_is_the_nominal_prediction(hp115: Aircraft) -> None:
    study = UncertaintyStudy(HP115_TOML, "flight", small(), [21.0, 25.0])
    nominal = limit_cycle_draw(study.tasks(2)[0])
    direct = predict_cycles(hp115, "flight", [21.0, 25.0], "approx")
    assert nominal["sigma_s_rad"] == direct["sigma_s_rad"]
    assert nominal["eps"] == [0.0] * 4
    with pytest.raises(ParameterError, match="--draws must be at least 2"):
        study.tasks(1)


# ---------------------------------------------------------------- command line
def _config(tmp_path: Path) -> Path:
    estimate = tmp_path / "est.json"
    estimate.write_text(json.dumps({
        "parameters": {"lp": {"value": -0.11, "se": 0.0005, "se_corrected": 0.0006},
                       "n3": {"value": 0.44, "se": 0.009, "se_corrected": 0.01}},
        "covariance": {"lp": {"lp": 2.5e-7, "n3": 0.0}, "n3": {"lp": 0.0, "n3": 8.1e-5}}}))
    config = tmp_path / "p.toml"
    config.write_text(f'name = "u"\naircraft = "{HP115_TOML}"\n[uncertainty]\n'
                      'alpha_deg_from = 20\nalpha_deg_to = 26\npoints = 4\nseed = 5\n'
                      f'[[uncertainty.sources]]\nestimate = "{estimate}"\n'
                      'parameters = ["lp", "n3"]\n')
    return config


def test_uncertainty_command_writes_and_resumes(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    from tests.test_cli import run

    config, out = _config(tmp_path), tmp_path / "out"
    code, stdout, _ = run(["uncertainty", str(config), "--draws", "40", "--out", str(out)],
                          capsys)
    assert code == 0 and "(0 reused)" in stdout
    summary = json.loads((out / "summary_approx.json").read_text())
    assert summary["draws"] == 40 and len(summary["alphas"]) == 4
    assert set(summary["parameters"]) == {"lp", "n3"}
    first = (out / "summary_approx.csv").read_text()
    code, stdout, _ = run(["uncertainty", str(config), "--draws", "40", "--out", str(out),
                           "--jobs", "2"], capsys)
    assert code == 0 and "(41 reused)" in stdout
    assert (out / "summary_approx.csv").read_text() == first
    code, _, err = run(["uncertainty", str(config), "--draws", "40", "--out", str(out),
                        "--seed", "6"], capsys)
    assert code == 2 and "holds results of a different sweep" in err


def test_grid_sweep_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    from tests.test_cli import run

    out = tmp_path / "map.csv"
    code, stdout, _ = run(["sweep", "--aircraft", str(HP115_TOML), "--grid",
                           "alpha_deg=20:26:4", "--grid", "n3=0.5:2:3", "--grid", "yv=1:1.2:2",
                           "--jobs", "2", "--out", str(out)], capsys)
    assert code == 0 and "6 of 6 grid points x 4 alphas" in stdout
    frame = pd.read_csv(out)
    assert len(frame) == 24 and {"n3_factor", "yv_factor", "alpha_deg"} <= set(frame)
    # sigma_s^2 n3 is invariant when n3 is scaled (the averaging's exact property).
    at = frame[(frame.yv_factor == 1.0) & (frame.alpha_deg == 24.0)]
    product = at.sigma_s_rad**2 * at.n3_factor
    assert np.ptp(product) < 1e-9 * product.mean()
    assert not out.with_name(out.name + ".partial.jsonl").exists()
    for bad, message in (("n3=1:2", "expected PARAM=FROM:TO:N"),
                         ("q7=1:2:3", "unknown derivative 'q7'")):
        code, _, err = run(["sweep", "--grid", bad, "--out", str(out)], capsys)
        assert code == 2 and message in err, err
