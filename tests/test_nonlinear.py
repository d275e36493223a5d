"""Constrained odd-polynomial fits against tables made from known polynomials."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import ParameterError
from hp115id.limitcycle.lateral import predict_exact
from hp115id.nonlinear.conventions import to_paper
from hp115id.nonlinear.fit import OddPolynomialFit
from hp115id.nonlinear.predict import predict_from_fits
from hp115id.nonlinear.table_fits import fit_joint, fit_per_alpha
from hp115id.records.ingest import ingest_static_table
from tests.conftest import ROOT

RAW = ROOT / "data" / "raw" / "hp115"
BETA = np.radians(np.arange(-20.0, 20.01, 2.0))


def synthetic(coeffs: list[float], sigma: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    truth = sum(c * BETA ** (2 * k + 1) for k, c in enumerate(coeffs))
    return truth + sigma * rng.standard_normal(len(BETA))


def test_recovers_n1_n3_within_stderr_with_coverage() -> None:
    """Over 200 seeds the 95 % intervals (1.96 bootstrap sd) cover the truth about 95 % of
    the time; the bootstrap sd agrees with the OLS standard error."""
    truth = (0.025, 0.5)
    hits = {"n1": 0, "n3": 0}
    ratios = []
    seeds = 200
    for seed in range(seeds):
        fit = OddPolynomialFit("Cn", 3, bootstrap=100, seed=seed).fit(
            BETA, synthetic(list(truth), 3e-4, seed))
        for name, value in zip(("n1", "n3"), truth, strict=True):
            hits[name] += abs(fit.coef_[name] - value) < 1.96 * fit.stderr_[name]
        ratios.append(fit.stderr_["n3"] / fit.ols_stderr_["n3"])
    for name in hits:
        assert 0.88 <= hits[name] / seeds <= 0.99
    assert np.median(ratios) == pytest.approx(1.0, abs=0.15)


def test_degree_choice_cubic_and_quintic() -> None:
    cubic = [OddPolynomialFit("Cn", "auto", bootstrap=0, seed=s).fit(
        BETA, synthetic([0.025, 0.5], 3e-4, s)).degree_ for s in range(60)]
    quintic = [OddPolynomialFit("Cn", "auto", bootstrap=0, seed=s).fit(
        BETA, synthetic([0.025, 0.5, -3.0], 3e-4, s)).degree_ for s in range(60)]
    assert cubic.count(3) / 60 >= 0.85
    assert quintic.count(5) / 60 >= 0.95


def test_bundled_tables_pick_3_and_5() -> None:
    cubic = fit_per_alpha(ingest_static_table(RAW / "tunnel_static.csv"), "Cn", bootstrap=0)
    quintic = fit_per_alpha(ingest_static_table(RAW / "tunnel_static_quintic.csv"), "Cn",
                            bootstrap=0)
    assert sum(f["degree"] == 3 for f in cubic) >= len(cubic) - 1
    assert all(f["degree"] == 5 for f in quintic)
    assert all("lowest BIC" in f["degree_reason"] for f in cubic)


def test_constraints_are_honoured_and_reported() -> None:
    y = synthetic([0.02, -0.3], 3e-4, 1)  # the data prefer n3 < 0
    fit = OddPolynomialFit("Cn", 3, ("n3>=1e-4",), bootstrap=50,
                           context="at alpha = 12 deg").fit(BETA, y)
    assert fit.coef_["n3"] == pytest.approx(1e-4, abs=1e-7)
    (message,) = fit.active_constraints_
    assert message.startswith("n3>=1e-4 is active at alpha = 12 deg: the data prefer n3 < ")
    slope = OddPolynomialFit("Cn", 3, ("slope>=0.01[0:0.35]",), bootstrap=0).fit(BETA, y)
    grid = np.linspace(0, 0.35, 50)
    derivative = slope.coef_["n1"] + 3 * slope.coef_["n3"] * grid**2
    assert derivative.min() >= 0.01 - 1e-7
    inactive = OddPolynomialFit("Cn", 3, ("n3>=1e-4",), bootstrap=0).fit(
        BETA, synthetic([0.02, 0.5], 3e-4, 1))
    assert inactive.active_constraints_ == []


@pytest.mark.parametrize("text", ["n3>=1e-4", "n1<=0.01", "n3==0.2", "n5>=0.5"])
def test_one_bound_in_closed_form_is_cvxpys_optimum(text: str) -> None:
    # one violated bound on one coefficient (every constrained fit of the pipeline) is
    # solved on the bound in closed form; cvxpy on the same weighted problem agrees
    import cvxpy as cp

    from hp115id.nonlinear.constraints import parse_constraint
    from hp115id.nonlinear.fit import ConstrainedLeastSquares, design

    rng = np.random.default_rng(4)
    names = ["n1", "n3", "n5"]
    con = parse_constraint(text, names)
    X = design(BETA, 5)
    y = X @ np.array([0.02, -0.3, 0.1]) + 3e-4 * rng.standard_normal(len(BETA))
    w = rng.uniform(0.5, 2.0, len(BETA))
    ours = ConstrainedLeastSquares(names, [con], 5).solve(X, y, w, "at alpha = 9 deg")
    c = cp.Variable(3)
    bound = c[names.index(con.name)]
    rule = bound >= con.value if con.op == ">=" else (bound <= con.value if con.op == "<="
                                                      else bound == con.value)
    scale = float(np.max(np.abs(y)))
    cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(np.sqrt(w), X @ c - y) / scale)),
               [rule]).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                             tol_feas=1e-12)
    np.testing.assert_allclose(ours.coef, c.value, rtol=1e-6, atol=1e-9)
    assert len(ours.active) == 1 and con.text in ours.active[0]


def test_infeasible_and_malformed_constraints() -> None:
    y = synthetic([0.02, 0.5], 3e-4, 1)
    with pytest.raises(ParameterError, match="infeasible"):
        OddPolynomialFit("Cn", 3, ("n3>=1", "n3<=0.5"), bootstrap=0).fit(BETA, y)
    with pytest.raises(ParameterError, match="unknown coefficient 'q3'"):
        OddPolynomialFit("Cn", 3, ("q3>=1",), bootstrap=0).fit(BETA, y)
    with pytest.raises(ParameterError, match="expected NAME>=VALUE"):
        OddPolynomialFit("Cn", 3, ("n3 is positive",), bootstrap=0).fit(BETA, y)


def test_side_force_is_halved_into_the_papers_y() -> None:
    assert to_paper("CY", 0.4) == 0.2 and to_paper("Cn", 0.4) == 0.4
    fit = OddPolynomialFit("CY", 1, bootstrap=0).fit(BETA, -0.4 * BETA)
    assert fit.coef_["y1"] == pytest.approx(-0.2)


def test_joint_fit_recovers_polynomials_in_alpha(hp115: Aircraft) -> None:
    table = ingest_static_table(RAW / "tunnel_static.csv")
    joint = fit_joint(table, "Cn", 3, alpha_degree=2, constraints=("n3>=1e-4",), bootstrap=50)
    truth = hp115.sideslip.n
    for name, true in zip(("n1", "n3"), truth, strict=True):
        est, sd = np.array(joint["coefficients"][name]), np.array(joint["stderr"][name])
        assert np.all(np.abs(est - np.array(true)) < 4 * sd)


def test_from_tunnel_tables_to_limit_cycles_within_10_percent(hp115: Aircraft) -> None:
    """End to end: bundled tunnel table -> fits -> predicted amplitude, against the truth
    model's exact orbits, wherever a stable cycle exists."""
    table = ingest_static_table(RAW / "tunnel_static.csv")
    files = [{"fits": fit_per_alpha(table, "Cn", 3, ("n3>=1e-4",), bootstrap=0)},
             {"fits": fit_per_alpha(table, "CY", 1, bootstrap=0)},
             {"fits": fit_per_alpha(table, "Cl", 1, bootstrap=0)}]
    rows = predict_from_fits(hp115, "flight", files)
    with_cycle = [r for r in rows if r["exists"]]
    assert [r["alpha_deg"] for r in with_cycle] == [22, 26, 30]
    for r in with_cycle:
        dyn = LateralDynamics.from_condition(hp115.at(math.radians(r["alpha_deg"]), "flight"))
        exact = predict_exact(dyn).cycles[0].sigma_s_rad
        assert r["sigma_s_rad"] == pytest.approx(exact, rel=0.10)
    assert not any(r["exists"] for r in rows if r["alpha_deg"] < 19)


def test_fit_static_cli_contract(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from tests.test_cli import run

    out = tmp_path / "fits.json"
    code, stdout, _ = run(["fit-static", str(RAW / "tunnel_static.csv"), "--coefficient", "Cn",
                           "--degree", "auto", "--constraint", "n3>=1e-4", "--bootstrap", "20",
                           "--out", str(out), "--json"], capsys)
    assert code == 0
    data = json.loads(stdout)
    assert len(data["fits"]) == 7
    for fit in data["fits"]:
        assert {"alpha_deg", "coefficients", "stderr", "active_constraints", "aic", "bic",
                "cv_rmse", "degree"} <= set(fit)
        assert {"n1", "n3"} <= set(fit["coefficients"])
    assert json.loads(out.read_text())["fits"] == data["fits"]
    code, stdout, _ = run(["predict-from-fits", str(out), "--json"], capsys)
    assert code == 0 and len(json.loads(stdout)["predictions"]) == 7
    code, _, err = run(["fit-static", str(RAW / "tunnel_static.csv"), "--constraint",
                        "n3>=1", "--constraint", "n3<=0.5", "--out", str(tmp_path / "x.json")],
                       capsys)
    assert code == 2 and "infeasible" in err


def test_prediction_table_lines_up_fits_by_alpha() -> None:
    """The quintic study's table: a row per alpha, sideslip and bank in degrees per fit, a
    missing number where a fit predicts no cycle."""
    import math

    from hp115id.report.limitcycle_figures import prediction_table

    def row(alpha: float, sigma: float | None) -> dict[str, object]:
        return {"alpha_deg": alpha, "exists": sigma is not None, "sigma_s_rad": sigma,
                "phi_amp": None if sigma is None else 2 * sigma, "reason": None}

    table = prediction_table({"a": {"predictions": [row(22.0, 0.2), row(26.0, None)]},
                              "b": {"predictions": [row(26.0, 0.3), row(22.0, 0.1)]}})
    assert table["alpha [deg]"].tolist() == [22.0, 26.0]
    assert table["a: sideslip [deg]"][0] == pytest.approx(math.degrees(0.2))
    assert table["b: bank [deg]"][1] == pytest.approx(math.degrees(0.6))
    assert math.isnan(table["a: sideslip [deg]"][1])


def test_fig6_static_fits_figure_and_its_errors(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """`figure static-fits`: the three coefficients at the table's alpha nearest the one
    asked for, PNG and SVG written; a label that is not a coefficient is a one-line error."""
    from tests.test_cli import run

    fits = []
    for coefficient, degree in (("CY", "1"), ("Cl", "1"), ("Cn", "3")):
        out = tmp_path / f"{coefficient}.json"
        code, _, err = run(["fit-static", str(RAW / "tunnel_static.csv"), "--coefficient",
                            coefficient, "--degree", degree, "--bootstrap", "0", "--out",
                            str(out)], capsys)
        assert code == 0, err
        fits.append(f"{coefficient}={out}")
    base = ["figure", "static-fits", "--table", str(RAW / "tunnel_static.csv"),
            "--alpha-deg", "14.3"]
    code, _, err = run([*base, "--out", str(tmp_path / "fig6"),
                        *[a for f in fits for a in ("--fit", f)]], capsys)
    assert code == 0, err
    assert (tmp_path / "fig6.png").is_file() and (tmp_path / "fig6.svg").is_file()
    code, _, err = run([*base, "--out", str(tmp_path / "bad"), "--fit",
                        f"Cm={tmp_path / 'Cn.json'}"], capsys)
    assert code == 2 and "CY, Cl or Cn" in err


def test_a_table_with_one_sideslip_magnitude_fits_only_the_linear_term(tmp_path: Path,
                                                                        capsys) -> None:
    # every point at beta = 5 deg once ended the fit with a TypeError traceback (no bootstrap
    # draw could be solved); one magnitude |beta| determines n1 and nothing more
    beta = np.radians(np.array([5.0, 5.0, -5.0, -5.0, 5.0]))
    fit = OddPolynomialFit("Cn", "auto", bootstrap=50, context="at alpha = 10 deg").fit(
        beta, 0.05 * beta + 1e-4 * np.array([1, -1, 1, -1, 0]))
    assert fit.degree_ == 1 and math.isfinite(fit.stderr_["n1"])
    with pytest.raises(ParameterError, match=r"at alpha = 10 deg: .*1 distinct sideslip "
                                             r"magnitude.* degree 3 needs 2"):
        OddPolynomialFit("Cn", 3, context="at alpha = 10 deg").fit(beta, 0.05 * beta)
    zero = np.zeros(4)
    with pytest.raises(ParameterError, match=r"at alpha = 10 deg: .*no sideslip but 0"):
        OddPolynomialFit("Cn", "auto", context="at alpha = 10 deg").fit(zero, zero + 0.01)
    table = tmp_path / "t.csv"
    table.write_text("alpha[deg],beta[deg],CY,Cl,Cn\n" + "".join(
        f"10,5,{0.01 + k * 1e-4},{0.001},{0.002 + k * 1e-5}\n" for k in range(4)),
        encoding="utf-8")
    from tests.test_cli import run

    code, _, err = run(["fit-static", str(table), "--out", str(tmp_path / "f.json"),
                        "--degree", "3"], capsys)
    assert code == 2 and err.count("\n") == 1 and "alpha = 10 deg" in err


def test_a_constrained_fit_solved_again_is_the_closed_form_each_time() -> None:
    """One ConstrainedLeastSquares re-solved on twenty data sets (as the bootstrap does: the
    problem formed once, new data each time) gives each set's own optimum: with n3 >= 0.2
    active, n3 = 0.2 and n1 the weighted least squares of y - 0.2 beta^3 on beta."""
    from hp115id.nonlinear.constraints import parse_constraint
    from hp115id.nonlinear.fit import ConstrainedLeastSquares, design

    names = ["n1", "n3"]
    solver = ConstrainedLeastSquares(names, [parse_constraint("n3>=0.2", names)], 3)
    X = design(BETA, 3)
    rng = np.random.default_rng(3)
    for seed in range(20):
        y = synthetic([0.03, -0.1], 1e-3, seed)
        w = rng.uniform(0.5, 2.0, len(y))
        result = solver.solve(X, y, w)
        rest = y - 0.2 * BETA**3
        n1 = float(np.sum(w * BETA * rest) / np.sum(w * BETA**2))
        np.testing.assert_allclose(result.coef, [n1, 0.2], rtol=1e-6, atol=1e-9)
        assert result.active and "n3>=0.2 is active" in result.active[0]
