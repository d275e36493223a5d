"""Weighted least squares of odd polynomials in beta, with named constraints (cvxpy).

:class:`OddPolynomialFit` follows scikit-learn's rules: settings in ``__init__``, ``fit``
returns ``self``, fitted values end in ``_``. Coefficients are addressed by the paper's names in
its normalisation (``n1, n3, n5`` for C_n, ``y1, y3, y5`` for C_Y with y = C_Y/2, ``l1, ...``).

The problem is convex: when the unconstrained least-squares solution already satisfies every
constraint it is the constrained optimum too; when the one constraint is a bound on one
coefficient that it violates, the optimum is on the bound, in closed form; cvxpy (Clarabel)
solves the others (several constraints, slope bounds).
A constraint is reported *active* when the unconstrained solution violates it, with what the
data would prefer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hp115id.errors import ParameterError
from hp115id.nonlinear.constraints import Constraint, parse_constraint
from hp115id.nonlinear.conventions import COEFFICIENTS, paper_names, to_paper

FloatArray = NDArray[np.float64]
DEGREES = (1, 3, 5)


def design(beta: FloatArray, degree: int) -> FloatArray:
    """Columns beta, beta^3, ..., beta^degree."""
    return np.column_stack([beta ** (2 * k + 1) for k in range((degree + 1) // 2)])


def slope_rows(degree: int, beta_range: tuple[float, float], points: int = 41) -> FloatArray:
    """Rows whose product with the coefficients is d/dbeta of the polynomial on a grid."""
    grid = np.linspace(*beta_range, points)
    return np.column_stack([(2 * k + 1) * grid ** (2 * k) for k in range((degree + 1) // 2)])


@dataclass(frozen=True)
class SolveResult:
    coef: FloatArray
    active: list[str]


def solve(X: FloatArray, y: FloatArray, w: FloatArray, names: list[str],
          constraints: list[Constraint], degree: int, context: str = "") -> SolveResult:
    """Constrained weighted least squares; ``context`` (e.g. "at alpha = 12 deg") goes into
    messages (:class:`ConstrainedLeastSquares` once)."""
    return ConstrainedLeastSquares(names, constraints, degree).solve(X, y, w, context)


class ConstrainedLeastSquares:
    """Weighted least squares of one odd polynomial under named constraints, solved again
    and again (a bootstrap, cross-validation folds): the unconstrained solution where it
    meets every constraint, the closed form on the bound where the one constraint is a
    bound on one coefficient (:func:`_on_one_bound`), else cvxpy (Clarabel) on a problem
    formed once per number of points, its data cvxpy parameters (canonicalised once: a
    re-solve is the solver's time, a few milliseconds, where forming the problem each time
    took about 14 ms)."""

    def __init__(self, names: list[str], constraints: list[Constraint], degree: int) -> None:
        self.names, self.constraints, self.degree = names, constraints, degree
        self._problems: dict[int, tuple[Any, Any, Any, Any]] = {}

    def solve(self, X: FloatArray, y: FloatArray, w: FloatArray, context: str = ""
              ) -> SolveResult:
        """The fit of ``y`` on the columns of ``X`` with weights ``w``."""
        names, constraints, degree = self.names, self.constraints, self.degree
        sw = np.sqrt(w)
        solution, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
        unconstrained = np.asarray(solution, dtype=np.float64)
        violated = [c for c in constraints if not _holds(c, unconstrained, names, degree)]
        equalities = [c for c in constraints if c.op == "=="]
        if not violated and not equalities:
            return SolveResult(unconstrained, [])
        active = [_describe_active(c, unconstrained, names, degree, context) for c in violated]
        active += [f"{c.text} (equality) {context}".strip() for c in equalities
                   if c not in violated]
        bound = _on_one_bound(X * sw[:, None], unconstrained, constraints, names)
        if bound is not None:
            return SolveResult(bound, active)
        import cvxpy as cp

        problem, c_var, A, b = self._problem(X.shape[0], X.shape[1])
        scale = float(np.max(np.abs(y * sw))) or 1.0
        A.value, b.value = X * sw[:, None] / scale, y * sw / scale
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            raise ParameterError(f"constrained fit {context} failed in the solver: "
                                 f"{exc}") from None
        if problem.status in ("infeasible", "infeasible_inaccurate"):
            listed = ", ".join(c.text for c in constraints)
            raise ParameterError(f"constraints {listed} are infeasible together "
                                 f"{context}".strip())
        if problem.status not in ("optimal", "optimal_inaccurate") or c_var.value is None:
            raise ParameterError(f"constrained fit {context} did not solve (status "
                                 f"{problem.status})")
        return SolveResult(np.asarray(c_var.value, dtype=float), active)

    def _problem(self, rows: int, columns: int) -> tuple[Any, Any, Any, Any]:
        """``(problem, coefficients, A, b)``: minimise |A c - b|^2 under the constraints."""
        if rows not in self._problems:
            import cvxpy as cp

            c_var = cp.Variable(columns)
            A, b = cp.Parameter((rows, columns)), cp.Parameter(rows)
            cons = []
            for con in self.constraints:
                lhs = _expression(con, c_var, self.names, self.degree)
                cons.append(lhs >= con.value if con.op == ">=" else
                            lhs <= con.value if con.op == "<=" else lhs == con.value)
            self._problems[rows] = (cp.Problem(cp.Minimize(cp.sum_squares(A @ c_var - b)),
                                               cons), c_var, A, b)
        return self._problems[rows]


def _on_one_bound(design_w: FloatArray, unconstrained: FloatArray,
                  constraints: list[Constraint], names: list[str]) -> FloatArray | None:
    """The optimum when the constraints are one bound on one coefficient (``n3>=1e-4``) that
    the unconstrained solution does not meet, or one equality: a convex quadratic's minimum
    under one violated linear inequality has it active, so it is the minimum on the plane
    ``c_j = v``, ``c_u - M^-1 e_j (c_u[j] - v) / (M^-1)_jj`` with ``M = X' W X`` (Lagrange).
    What cvxpy solved there (to its tolerance, 1e-8) in 3 ms a call, most of the
    pipeline's bootstraps of constrained fits. None for anything else (cvxpy then), or when
    ``M`` is singular."""
    if len(constraints) != 1 or constraints[0].name not in names:
        return None
    j, value = names.index(constraints[0].name), constraints[0].value
    try:
        column = np.linalg.solve(design_w.T @ design_w, np.eye(len(names))[j])
    except np.linalg.LinAlgError:
        return None
    if not column[j] > 0:
        return None
    coef = unconstrained - column * (unconstrained[j] - value) / column[j]
    coef[j] = value
    return np.asarray(coef)


def _expression(con: Constraint, c: Any, names: list[str], degree: int) -> Any:
    if con.name == "slope":
        assert con.beta_range is not None
        return slope_rows(degree, con.beta_range) @ c
    if con.name not in names:
        raise ParameterError(f"constraint {con.text!r}: {con.name} is not in a degree-{degree} "
                             f"fit ({names})")
    return c[names.index(con.name)]


def _holds(con: Constraint, coef: FloatArray, names: list[str], degree: int) -> bool:
    if con.name != "slope" and con.name not in names:
        return True  # a constraint on a term this degree does not have
    value = np.atleast_1d(_expression(con, coef, names, degree))
    tol = 1e-12 * (1 + abs(con.value))
    if con.op == ">=":
        return bool(np.all(value >= con.value - tol))
    if con.op == "<=":
        return bool(np.all(value <= con.value + tol))
    return bool(np.all(np.abs(value - con.value) <= tol))


def _describe_active(con: Constraint, coef: FloatArray, names: list[str], degree: int,
                     context: str) -> str:
    if con.name == "slope":
        slope = slope_rows(degree, con.beta_range or (0, 0)) @ coef
        worst = float(slope.min() if con.op == ">=" else slope.max())
        return (f"{con.text} is active {context}: the data prefer a slope of {worst:.4g} "
                "somewhere in that range").replace("  ", " ")
    value = float(coef[names.index(con.name)])
    relation = "<" if con.op == ">=" else (">" if con.op == "<=" else "!=")
    return (f"{con.text} is active {context}: the data prefer {con.name} {relation} "
            f"{con.value:g} (unconstrained {con.name} = {value:.4g})").replace("  ", " ")


@dataclass
class OddPolynomialFit:
    """Fit an odd polynomial in beta to one tunnel coefficient.

    Parameters
    ----------
    coefficient : {"Cn", "CY", "Cl"}
        Which coefficient (tunnel, standard); results are in the paper's normalisation.
    degree : {1, 3, 5, "auto"}
        Highest odd power; ``auto`` picks the lowest BIC among 1, 3, 5.
    constraints : sequence of str
        ``n3>=1e-4`` and the like (see :mod:`hp115id.nonlinear.constraints`).
    bootstrap : int
        Resamples (over points) for the standard errors; 0 for none.
    cv_folds : int
        Folds of the cross-validated RMSE.
    seed : int
        Seed of the bootstrap and the folds.
    """

    coefficient: str = "Cn"
    degree: int | str = "auto"
    constraints: tuple[str, ...] = ()
    bootstrap: int = 200
    cv_folds: int = 5
    seed: int = 0
    context: str = ""
    coef_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    ols_stderr_: dict[str, float] = field(default_factory=dict, init=False)
    covariance_: dict[str, dict[str, float]] = field(default_factory=dict, init=False)
    active_constraints_: list[str] = field(default_factory=list, init=False)
    aic_: float = field(default=math.nan, init=False)
    bic_: float = field(default=math.nan, init=False)
    cv_rmse_: float = field(default=math.nan, init=False)
    degree_: int = field(default=0, init=False)
    degree_reason_: str = field(default="", init=False)
    candidates_: list[dict[str, float]] = field(default_factory=list, init=False)
    residuals_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)

    def __post_init__(self) -> None:
        if self.coefficient not in COEFFICIENTS:
            raise ParameterError(f"coefficient must be one of {sorted(COEFFICIENTS)}, got "
                                 f"{self.coefficient!r}")
        if self.degree not in (*DEGREES, "auto"):
            raise ParameterError(f"degree must be 1, 3, 5 or auto, got {self.degree!r}")

    def fit(self, beta_rad: FloatArray, values: FloatArray,
            weights: FloatArray | None = None) -> OddPolynomialFit:
        """Fit tunnel values (standard coefficient) against beta (rad); returns ``self``."""
        beta = np.asarray(beta_rad, dtype=float)
        y = to_paper(self.coefficient, np.asarray(values, dtype=float))
        w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float)
        if len(beta) != len(y) or len(beta) < 3:
            raise ParameterError(f"need at least 3 matching (beta, value) points "
                                 f"{self.context}".strip())
        wanted: tuple[int, ...] = DEGREES if self.degree == "auto" else (int(self.degree),)
        magnitudes = _magnitudes(beta)
        degrees = tuple(d for d in wanted if (d + 1) // 2 < len(beta)
                        and (d + 1) // 2 <= magnitudes)
        if not degrees:
            raise ParameterError(self._undetermined(magnitudes, wanted[0]))
        rng = np.random.default_rng(self.seed)
        self.candidates_ = [self._score(beta, y, w, d, rng) for d in degrees]
        if self.degree == "auto":
            best = min(self.candidates_, key=lambda c: c["bic"])
            others = ", ".join(f"degree {int(c['degree'])}: BIC {c['bic']:.1f}"
                               for c in self.candidates_ if c is not best)
            self.degree_reason_ = f"lowest BIC ({best['bic']:.1f}; {others})"
        else:
            best = self.candidates_[0]
            self.degree_reason_ = "asked for"
        self.degree_ = int(best["degree"])
        names = paper_names(self.coefficient, self.degree_)
        cons = [parse_constraint(t, self._all_names()) for t in self.constraints]
        X = design(beta, self.degree_)
        result = solve(X, y, w, names, cons, self.degree_, self.context)
        self.coef_ = dict(zip(names, result.coef.tolist(), strict=True))
        self.active_constraints_ = result.active
        self.residuals_ = y - X @ result.coef
        self.aic_, self.bic_, self.cv_rmse_ = best["aic"], best["bic"], best["cv_rmse"]
        self.ols_stderr_ = self._ols_stderr(X, y, w, names)
        self.stderr_ = self._bootstrap(beta, y, w, names, cons, rng)
        return self

    def _undetermined(self, magnitudes: int, degree: int) -> str:
        where = f"{self.context}: " if self.context else ""
        if not magnitudes:
            return (f"{where}the table holds no sideslip but 0: an odd polynomial in beta "
                    "cannot be fitted (give points at several sideslips)")
        plural = "s" if magnitudes != 1 else ""
        return (f"{where}{magnitudes} distinct sideslip magnitude{plural} |beta|: degree "
                f"{degree} needs {(degree + 1) // 2} (give points at more sideslips, or "
                "--degree 1)")

    def _all_names(self) -> list[str]:
        return paper_names(self.coefficient, 5)

    def _score(self, beta: FloatArray, y: FloatArray, w: FloatArray, degree: int,
               rng: np.random.Generator) -> dict[str, float]:
        X = design(beta, degree)
        names = paper_names(self.coefficient, degree)
        cons = [parse_constraint(t, self._all_names()) for t in self.constraints]
        solver = ConstrainedLeastSquares(names, cons, degree)
        coef = solver.solve(X, y, w, self.context).coef
        n, k = len(y), X.shape[1]
        rss = float(np.sum(w * (y - X @ coef) ** 2))
        loglik_term = n * math.log(max(rss, 1e-300) / n)
        folds = np.array_split(rng.permutation(n), min(self.cv_folds, n))
        errors = []
        for test in folds:
            train = np.setdiff1d(np.arange(n), test)
            if len(train) <= k:
                continue
            c = solver.solve(X[train], y[train], w[train]).coef
            errors.append((y[test] - X[test] @ c) ** 2)
        cv = float(np.sqrt(np.mean(np.concatenate(errors)))) if errors else math.nan
        return {"degree": degree, "aic": loglik_term + 2 * k, "bic": loglik_term +
                k * math.log(n), "cv_rmse": cv, "rss": rss}

    @staticmethod
    def _ols_stderr(X: FloatArray, y: FloatArray, w: FloatArray, names: list[str]
                    ) -> dict[str, float]:
        from statsmodels.regression.linear_model import WLS

        result = WLS(y, X, weights=w).fit()
        return dict(zip(names, np.asarray(result.bse, dtype=float).tolist(), strict=True))

    def _bootstrap(self, beta: FloatArray, y: FloatArray, w: FloatArray, names: list[str],
                   cons: list[Constraint], rng: np.random.Generator) -> dict[str, float]:
        if self.bootstrap <= 1:
            return {n: math.nan for n in names}
        draws = []
        X = design(beta, self.degree_)
        solver = ConstrainedLeastSquares(names, cons, self.degree_)
        for _ in range(self.bootstrap):
            idx = rng.integers(0, len(y), len(y))
            if _magnitudes(beta[idx]) < X.shape[1] or len(idx) <= X.shape[1]:
                continue
            try:
                draws.append(solver.solve(X[idx], y[idx], w[idx]).coef)
            except ParameterError:
                continue
        if len(draws) < 2:  # no resample determines the polynomial: no bootstrap sd
            return {n: math.nan for n in names}
        draws_array = np.asarray(draws)
        sd = np.std(draws_array, axis=0, ddof=1)
        cov = np.atleast_2d(np.cov(draws_array.T, ddof=1))
        self.covariance_ = {a: {b: float(cov[i, j]) for j, b in enumerate(names)}
                            for i, a in enumerate(names)}
        return dict(zip(names, sd.tolist(), strict=True))

    def predict(self, beta_rad: FloatArray) -> FloatArray:
        """The fitted polynomial (paper normalisation) at beta (rad)."""
        coef = np.array(list(self.coef_.values()))
        return np.asarray(design(np.asarray(beta_rad, dtype=float), self.degree_) @ coef)

    def to_dict(self) -> dict[str, Any]:
        return {"coefficient": self.coefficient, "coefficients": self.coef_,
                "stderr": self.stderr_, "ols_stderr": self.ols_stderr_,
                "covariance": self.covariance_,
                "active_constraints": self.active_constraints_, "aic": self.aic_,
                "bic": self.bic_, "cv_rmse": self.cv_rmse_, "degree": self.degree_,
                "degree_reason": self.degree_reason_, "candidates": self.candidates_}


def _magnitudes(beta: FloatArray) -> int:
    """How many distinct nonzero sideslip magnitudes ``|beta|`` (an odd polynomial's k terms
    need k of them)."""
    size = np.abs(np.asarray(beta, dtype=float))
    return len(np.unique(np.round(size[size > 1e-12], 12)))
