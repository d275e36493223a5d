"""Constrained fit of one coefficient at 20 alphas with 200 points each, the constraint active:
one bound on one coefficient (``n3>=1e-4``, every constrained fit of the pipeline: solved on
the bound in closed form) and the same with a second, inactive bound (cvxpy, Clarabel: the
problem formed for each fit, as a fit at one alpha does, and formed once and solved again,
as its bootstrap does), against an unconstrained numpy least-squares solve of the same
problem (the floor)."""

from __future__ import annotations

import numpy as np

from benchmarks.timing import best_of
from hp115id.nonlinear.constraints import parse_constraint
from hp115id.nonlinear.fit import ConstrainedLeastSquares, design, solve

ALPHAS = 20
POINTS = 200


def run() -> None:
    """Print the times and their ratios to the floor."""
    rng = np.random.default_rng(0)
    beta = np.linspace(-0.35, 0.35, POINTS)
    X = design(beta, 3)
    ys = [0.02 * beta - 0.3 * beta**3 + 3e-4 * rng.standard_normal(POINTS)
          for _ in range(ALPHAS)]
    w = np.ones(POINTS)
    names = ["n1", "n3"]
    one = [parse_constraint("n3>=1e-4", names)]  # active: the data prefer n3 < 0
    two = [*one, parse_constraint("n1<=1", names)]

    def constrained(cons: list) -> list[np.ndarray]:
        return [solve(X, y, w, names, cons, 3).coef for y in ys]

    def floor() -> list[np.ndarray]:
        return [np.linalg.lstsq(X, y, rcond=None)[0] for y in ys]

    bound_s, fits = best_of(lambda: constrained(one))
    cvx_s, cvx_fits = best_of(lambda: constrained(two))
    formed = ConstrainedLeastSquares(names, two, 3)  # a bootstrap's solver: formed once
    formed.solve(X, ys[0], w)
    again_s, _ = best_of(lambda: [formed.solve(X, y, w) for y in ys])
    np_s, _ = best_of(floor, repeat=5)
    assert all(abs(f[1] - 1e-4) < 1e-6 for f in fits)
    gap = max(float(np.max(np.abs(a - b))) for a, b in zip(fits, cvx_fits, strict=True))
    print(f"   one bound, closed form, {ALPHAS} alphas x {POINTS} points:  {bound_s:7.4f} s "
          f"({bound_s / np_s:5.1f}x the floor)")
    print(f"   two bounds, cvxpy (Clarabel), the same fits:             {cvx_s:7.4f} s "
          f"({cvx_s / np_s:5.0f}x the floor; largest difference {gap:.1e}); the problem "
          f"formed once and solved again (a bootstrap): {again_s:7.4f} s")
    print(f"   numpy lstsq, same problem unconstrained (floor):         {np_s:7.5f} s"
          "  (a fit whose constraints are not active costs the floor)")
