"""Fits of a static table: one per alpha, or one joint fit with coefficients polynomial in
alpha, and the files they are written to (the input of ``predict-from-fits``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id._version import __version__
from hp115id.errors import InputFileError, ParameterError
from hp115id.nonlinear.constraints import parse_constraint
from hp115id.nonlinear.conventions import paper_names, to_paper
from hp115id.nonlinear.fit import OddPolynomialFit, design
from hp115id.records.timehistory import StaticTable
from hp115id.results import Result, figure_of


def fit_per_alpha(table: StaticTable, coefficient: str, degree: int | str = "auto",
                  constraints: tuple[str, ...] = (), bootstrap: int = 200,
                  seed: int = 0) -> list[dict[str, Any]]:
    """One :class:`OddPolynomialFit` per alpha of the table."""
    if coefficient not in table.frame.columns:
        raise ParameterError(f"the table has no {coefficient} column "
                             f"(columns: {list(table.frame.columns)})")
    fits = []
    for alpha in table.alphas_rad():
        rows = table.frame[table.frame["alpha"] == alpha]
        context = f"at alpha = {math.degrees(alpha):.4g} deg"
        model = OddPolynomialFit(coefficient, degree, constraints, bootstrap, seed=seed,
                                 context=context)
        model.fit(rows["beta"].to_numpy(), rows[coefficient].to_numpy())
        fits.append({"alpha_deg": math.degrees(float(alpha)), **model.to_dict()})
    return fits


def fit_joint(table: StaticTable, coefficient: str, degree: int, alpha_degree: int,
              constraints: tuple[str, ...] = (), bootstrap: int = 200,
              seed: int = 0) -> dict[str, Any]:
    """Coefficients smooth in alpha: ``c_k(alpha) = sum_j a_kj alpha^j`` (alpha in rad), one
    least-squares problem over the whole table; named constraints hold at every table alpha."""
    if degree not in (1, 3, 5):
        raise ParameterError("a joint fit needs --degree 1, 3 or 5 (not auto)")
    frame = table.frame
    beta, alpha = frame["beta"].to_numpy(), frame["alpha"].to_numpy()
    y = to_paper(coefficient, frame[coefficient].to_numpy())
    names = paper_names(coefficient, degree)
    J = alpha_degree + 1
    X = np.column_stack([design(beta, degree)[:, k] * alpha**j
                         for k in range(len(names)) for j in range(J)])
    alphas = table.alphas_rad()
    cons = [parse_constraint(t, paper_names(coefficient, 5)) for t in constraints]
    expanded = _expand_constraints(cons, names, alphas, J)
    coef, active = _solve_joint(X, y, expanded)
    fitted = coef.reshape(len(names), J)
    resid = y - X @ coef
    n, k = len(y), X.shape[1]
    rss = float(np.sum(resid**2))
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(bootstrap):
        idx = rng.integers(0, n, n)
        try:
            draws.append(_solve_joint(X[idx], y[idx], expanded)[0])
        except ParameterError:
            continue
    sd = (np.std(draws, axis=0, ddof=1).reshape(len(names), J) if len(draws) > 2
          else np.full((len(names), J), math.nan))
    return {
        "alpha_deg": None, "coefficient": coefficient, "degree": degree,
        "alpha_degree": alpha_degree,
        "coefficients": {nm: fitted[i].tolist() for i, nm in enumerate(names)},
        "stderr": {nm: sd[i].tolist() for i, nm in enumerate(names)},
        "coefficients_at_alpha": [
            {"alpha_deg": math.degrees(a), **{nm: float(np.polyval(fitted[i][::-1], a))
                                              for i, nm in enumerate(names)}} for a in alphas],
        "active_constraints": active, "aic": n * math.log(rss / n) + 2 * k,
        "bic": n * math.log(rss / n) + k * math.log(n), "cv_rmse": math.nan,
    }


def _expand_constraints(cons: list[Any], names: list[str], alphas: np.ndarray,
                        J: int) -> list[tuple[np.ndarray, str, float, str]]:
    rows = []
    for con in cons:
        if con.name == "slope":
            raise ParameterError("slope constraints are for per-alpha fits only")
        if con.name not in names:
            continue
        i = names.index(con.name)
        for a in alphas:
            row = np.zeros(len(names) * J)
            row[i * J:(i + 1) * J] = a ** np.arange(J)
            rows.append((row, con.op, con.value,
                         f"{con.text} at alpha = {math.degrees(a):.4g} deg"))
    return rows


def _solve_joint(X: np.ndarray, y: np.ndarray, rows: list[tuple[np.ndarray, str, float, str]]
                 ) -> tuple[np.ndarray, list[str]]:
    unconstrained, *_ = np.linalg.lstsq(X, y, rcond=None)

    def ok(r: np.ndarray, op: str, v: float, c: np.ndarray) -> bool:
        value = float(r @ c)
        return value >= v - 1e-12 if op == ">=" else (value <= v + 1e-12 if op == "<=" else
                                                        abs(value - v) < 1e-12)

    violated = [r for r in rows if not ok(r[0], r[1], r[2], unconstrained)]
    if not violated:
        return unconstrained, []
    import cvxpy as cp

    c = cp.Variable(X.shape[1])
    cons = [(r @ c >= v) if op == ">=" else ((r @ c <= v) if op == "<=" else (r @ c == v))
            for r, op, v, _ in rows]
    scale = float(np.max(np.abs(y))) or 1.0
    problem = cp.Problem(cp.Minimize(cp.sum_squares(X @ c - y) / scale**2), cons)
    problem.solve(solver=cp.CLARABEL)
    if problem.status in ("infeasible", "infeasible_inaccurate"):
        raise ParameterError("the joint fit's constraints are infeasible together")
    if c.value is None:
        raise ParameterError(f"joint fit did not solve (status {problem.status})")
    active = [f"{text} is active: the data prefer otherwise" for _, _, _, text in violated]
    return np.asarray(c.value, dtype=float), active


@dataclass(frozen=True, repr=False)
class StaticFits(Result):
    """Constrained odd-polynomial fits of one tunnel coefficient against sideslip.

    Attributes
    ----------
    fits : list of dict
        One per alpha (or one joint fit): ``alpha_deg``, ``coefficient``, ``degree``,
        ``coefficients`` (``n1, n3, ...`` or ``y1, ...``, ``l1, ...``), ``stderr``
        (bootstrap), ``ols_stderr``, ``covariance``, ``candidates`` with their AIC/BIC/CV,
        ``active_constraints``.
    source : dict
        Provenance of the table.
    options : dict
        How the fits were made (coefficient, degree, constraints, joint_alpha_degree).
    """

    fits: list[dict[str, Any]]
    source: dict[str, Any]
    options: dict[str, Any]
    generator: str = f"hp115id {__version__}"

    def to_dict(self) -> dict[str, Any]:
        """``{"fits", "source", "options", "generator"}`` (the fits file)."""
        return {"fits": self.fits, "source": self.source, "options": self.options,
                "generator": self.generator}

    def to_frame(self) -> pd.DataFrame:
        """One row per (alpha, polynomial coefficient): value and bootstrap stderr."""
        rows = []
        for fit in self.fits:
            for name, value in fit["coefficients"].items():
                rows.append({"alpha_deg": fit["alpha_deg"], "coefficient": fit["coefficient"],
                             "degree": fit["degree"], "name": name, "value": value,
                             "stderr": fit.get("stderr", {}).get(name)})
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None) -> Any:
        """Each fitted polynomial coefficient against alpha with 2-sigma bars."""
        import matplotlib.pyplot as plt

        frame = self.to_frame()
        per_alpha = frame[frame["alpha_deg"].notna()]
        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        for name, group in per_alpha.groupby("name"):
            se = group["stderr"].astype(float).fillna(0.0)
            ax.errorbar(group["alpha_deg"], group["value"], yerr=2 * se, fmt="o-", capsize=3,
                        label=f"{name} +- 2 se")
        ax.set_xlabel("angle of attack alpha [deg]")
        ax.set_ylabel(f"{self.options.get('coefficient', '')} polynomial coefficient [1/rad^k]")
        ax.set_title("constrained odd-polynomial fits (cf. paper Fig. 6)")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return figure_of(ax)

    def __repr__(self) -> str:
        where = "joint" if self.fits and self.fits[0]["alpha_deg"] is None else \
            f"{len(self.fits)} alphas"
        return (f"StaticFits({self.options.get('coefficient')}, {where}, degrees "
                f"{sorted({f['degree'] for f in self.fits})})")


def write_fits(path: str | Path, fits: list[dict[str, Any]], table: StaticTable,
               options: dict[str, Any]) -> StaticFits:
    """``{"fits": [...], "source": ..., "options": ...}`` as JSON, atomically."""
    result = StaticFits(fits, table.provenance, options)
    result.to_json(path)
    return result


def read_fits(path: str | Path) -> dict[str, Any]:
    """A fits file written by :func:`write_fits`."""
    from hp115id.config_files import read_json

    source = Path(path)
    data = read_json(source, "fits")
    if not isinstance(data, dict) or "fits" not in data:
        raise InputFileError(f"{source}: no 'fits' list (write it with hp115id fit-static)")
    return data
