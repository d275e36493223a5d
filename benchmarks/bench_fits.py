"""Constrained fit of one coefficient at 20 alphas with 200 points each: cvxpy (Clarabel, with
the constraint active so the solver runs) against an unconstrained numpy least-squares solve of
the same problem (the floor)."""

from __future__ import annotations

import numpy as np

from benchmarks.timing import best_of
from hp115id.nonlinear.constraints import parse_constraint
from hp115id.nonlinear.fit import design, solve

ALPHAS = 20
POINTS = 200


def run() -> None:
    """Print both times and their ratio."""
    rng = np.random.default_rng(0)
    beta = np.linspace(-0.35, 0.35, POINTS)
    X = design(beta, 3)
    ys = [0.02 * beta - 0.3 * beta**3 + 3e-4 * rng.standard_normal(POINTS)
          for _ in range(ALPHAS)]
    w = np.ones(POINTS)
    names = ["n1", "n3"]
    cons = [parse_constraint("n3>=1e-4", names)]  # active: the data prefer n3 < 0

    def constrained() -> list[np.ndarray]:
        return [solve(X, y, w, names, cons, 3).coef for y in ys]

    def floor() -> list[np.ndarray]:
        return [np.linalg.lstsq(X, y, rcond=None)[0] for y in ys]

    cvx_s, fits = best_of(constrained)
    np_s, _ = best_of(floor, repeat=5)
    assert all(abs(f[1] - 1e-4) < 1e-6 for f in fits)
    print(f"   cvxpy, {ALPHAS} alphas x {POINTS} points (constraint active): {cvx_s:7.3f} s")
    print(f"   numpy lstsq, same problem unconstrained (floor):         {np_s:7.5f} s")
    print(f"   ratio cvxpy / numpy: {cvx_s / np_s:8.0f}x  (a fit whose constraints are not "
          "active costs the floor: the unconstrained solution is used)")
