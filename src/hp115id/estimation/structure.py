"""Model-structure selection for equation error: which candidate regressors belong in a
model (SIDPAC's ``swr`` stepwise regression and ``mof`` multivariate orthogonal functions).

Stepwise regression (Klein and Morelli, sec. 5.4): starting from the bias alone, add the
candidate with the largest partial F statistic while it exceeds ``f_in``, and after each
addition drop any included regressor whose partial F falls below ``f_out``.

Orthogonal functions (Morelli 1995): orthogonalise the candidates in the order that reduces
the residual most (modified Gram-Schmidt), then keep the leading ``p`` that minimise the
predicted squared error ``PSE = SSE/N + sigma_max^2 p / N`` with
``sigma_max^2 = sum (z - mean z)^2 / N``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.errors import ParameterError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Selection:
    """The chosen regressors (candidate names, in order of entry) and the criterion trail."""

    method: str
    chosen: tuple[str, ...]
    trail: tuple[tuple[str, float], ...]


def _sse(X: FloatArray, y: FloatArray) -> float:
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    return float(r @ r)


def stepwise(X: FloatArray, y: FloatArray, names: Sequence[str], f_in: float = 4.0,
             f_out: float = 4.0) -> Selection:
    """Forward-backward stepwise regression on candidate columns ``X`` (a bias is always in)."""
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    N, n = X.shape
    if f_out > f_in:
        raise ParameterError("stepwise: f_out must not exceed f_in (the search could cycle)")
    chosen: list[int] = []
    trail: list[tuple[str, float]] = []

    def design(cols: Sequence[int]) -> FloatArray:
        return np.column_stack([np.ones(N), *(X[:, c] for c in cols)])

    for _ in range(2 * n + 2):
        base = _sse(design(chosen), y)
        best, best_f = None, 0.0
        for c in range(n):
            if c in chosen:
                continue
            sse = _sse(design([*chosen, c]), y)
            dof = N - len(chosen) - 2
            f = (base - sse) / max(sse / dof, 1e-300)
            if f > best_f:
                best, best_f = c, f
        if best is None or best_f < f_in:
            break
        chosen.append(best)
        trail.append((f"+{names[best]}", best_f))
        while len(chosen) > 1:
            full = _sse(design(chosen), y)
            dof = N - len(chosen) - 1
            partial = [((_sse(design([k for k in chosen if k != c]), y) - full)
                        / max(full / dof, 1e-300), c) for c in chosen]
            f, worst = min(partial)
            if f >= f_out:
                break
            chosen.remove(worst)
            trail.append((f"-{names[worst]}", f))
    return Selection("stepwise", tuple(names[c] for c in chosen), tuple(trail))


def orthogonal_functions(X: FloatArray, y: FloatArray, names: Sequence[str]) -> Selection:
    """Orthogonal-function selection by minimum predicted squared error."""
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    N, n = X.shape
    yc = y - y.mean()
    sigma2_max = float(yc @ yc) / N
    P = X - X.mean(axis=0)  # orthogonal to the bias
    order: list[int] = []
    residual = yc.copy()
    pse = [float(residual @ residual) / N]
    for _ in range(n):
        best, best_gain, best_q = None, 0.0, None
        for c in range(n):
            if c in order:
                continue
            q = P[:, c]
            qq = float(q @ q)
            if qq < 1e-12 * max(float(X[:, c] @ X[:, c]), 1e-300):
                continue  # dependent on those already chosen
            gain = float(q @ residual) ** 2 / qq
            if gain > best_gain:
                best, best_gain, best_q = c, gain, q
        if best is None or best_q is None:
            break
        order.append(best)
        residual = residual - best_q * (best_q @ residual) / (best_q @ best_q)
        P = P - np.outer(best_q, best_q @ P) / float(best_q @ best_q)
        pse.append(float(residual @ residual) / N + sigma2_max * len(order) / N)
    p = int(np.argmin(pse))
    trail = tuple((names[c], pse[i + 1]) for i, c in enumerate(order))
    return Selection("orthogonal", tuple(names[c] for c in order[:p]), trail)


def select_structure(record: pd.DataFrame, output: str, candidates: Mapping[str, str],
                     method: str, f_in: float = 4.0, f_out: float = 4.0) -> Selection:
    """Choose among ``candidates`` (parameter name -> regressor) for one output channel."""
    from hp115id.estimation.equation_error import regressor_column

    if output not in record:
        raise ParameterError(f"model-structure selection: output {output!r} is not in the "
                             f"record (channels: {list(record.columns)})")
    names = list(candidates)
    X = np.column_stack([regressor_column(record, candidates[n], n) for n in names])
    y = record[output].to_numpy(dtype=float)
    if method == "stepwise":
        return stepwise(X, y, names, f_in, f_out)
    if method == "orthogonal":
        return orthogonal_functions(X, y, names)
    raise ParameterError(f"selection must be 'stepwise' or 'orthogonal', not {method!r}")
