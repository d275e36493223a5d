"""Equation error on the paper's model: the HP 115 records have no measured force and moment
coefficients, so the state derivatives are formed by smoothed differentiation
(local cubics, Savitzky-Golay, over 1 s by default) and regressed on the states, smoothed
by the same cubics (noise on the regressors biases least squares: unsmoothed, l1 comes out
4-12 % low on the bundled doublets), and the controls:

    p'   = Lb beta + Lp p + Lr r + L_da da + L_dr dr + bias
    r'   = Nb beta + Np p + Nr r + N_da da + N_dr dr + bias
    beta' - (alpha p - r + Gphi phi + Gpsi psi) = Yb beta + Yp p + Yr r + Y_dr dr + bias

(the moment rows are decoupled for Ixz, as in :class:`LateralDynamics`). The dimensional
estimates and their covariance (conventional and coloured-residual corrected) are mapped
exactly (a linear map) to the paper's derivatives ``y1, yp, yr, l1, lp, lr, n1, np, nr`` and
controls.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from hp115id.aircraft import FlightCondition
from hp115id.errors import ParameterError
from hp115id.estimation.equation_error import EquationError
from hp115id.estimation.result import EstimationResult

FloatArray = NDArray[np.float64]
ROWS = {
    "beta_eq": {"Yb": "beta", "Yp": "p", "Yr": "r", "Y_dr": "dr", "Y_0": "1"},
    "p_dot": {"Lb": "beta", "Lp": "p", "Lr": "r", "L_da": "da", "L_dr": "dr", "L_0": "1"},
    "r_dot": {"Nb": "beta", "Np": "p", "Nr": "r", "N_da": "da", "N_dr": "dr", "N_0": "1"},
}


def _window_samples(t: FloatArray, window_s: float) -> tuple[int, float]:
    """Odd number of samples in about ``window_s`` (at least 5), and the sample interval."""
    dt = float(np.median(np.diff(t)))
    n = max(5, round(window_s / dt) | 1)
    if n >= len(t):
        raise ParameterError(f"record too short for a {window_s}-s smoothing window")
    return n, dt


def smoothed_derivative(t: FloatArray, x: FloatArray, window_s: float = 1.0) -> FloatArray:
    """Time derivative by a local cubic (Savitzky-Golay) over about ``window_s``."""
    n, dt = _window_samples(t, window_s)
    return np.asarray(savgol_filter(x, n, 3, deriv=1, delta=dt))


def smoothed(t: FloatArray, x: FloatArray, window_s: float = 1.0) -> FloatArray:
    """The same local cubic's value (the regressors are smoothed like the derivatives)."""
    n, _ = _window_samples(t, window_s)
    return np.asarray(savgol_filter(x, n, 3))


def _paper_map(fc: FlightCondition, names: list[str]) -> tuple[list[str], FloatArray,
                                                                FloatArray]:
    """Paper names and the matrix ``T`` with ``paper = T @ dimensional`` (``c`` is zero:
    kept for maps with an offset)."""
    f = fc.factors()
    K, roll, yaw, rate, ex, ez = f.side, f.roll, f.yaw, f.rate, f.ex, f.ez
    out = ["y1", "yp", "yr", "y_dr", "l1", "lp", "lr", "l_da", "l_dr",
           "n1", "np", "nr", "n_da", "n_dr"]
    T = np.zeros((len(out), len(names)))
    c = np.zeros(len(out))
    col = {n: i for i, n in enumerate(names)}
    keep = np.ones(len(out), dtype=bool)
    # The kinematic alpha p - r is on the left of the regressed equation already.
    for row, (name, scale) in enumerate((("Yb", 1 / K), ("Yp", 1 / (K * rate)),
                                         ("Yr", 1 / (K * rate)), ("Y_dr", 1 / K))):
        if name in col:
            T[row, col[name]] = scale
        else:
            keep[row] = False
    # Recouple: L = Lb + ex Nb, N = Nb + ez Lb (inverse of LateralDynamics.decouple).
    for row, (lname, nname, scale) in enumerate((("Lb", "Nb", 1.0), ("Lp", "Np", rate),
                                                  ("Lr", "Nr", rate), ("L_da", "N_da", 1.0),
                                                  ("L_dr", "N_dr", 1.0))):
        if lname not in col or nname not in col:
            keep[4 + row] = keep[9 + row] = False
            continue
        T[4 + row, col[lname]] = 1 / (roll * scale)
        T[4 + row, col[nname]] = ex / (roll * scale)
        T[9 + row, col[nname]] = 1 / (yaw * scale)
        T[9 + row, col[lname]] = ez / (yaw * scale)
    return [n for n, k in zip(out, keep, strict=True) if k], T[keep], c[keep]


def paper_regression(record: pd.DataFrame, fc: FlightCondition, window_s: float = 1.0
                     ) -> tuple[pd.DataFrame, dict[str, dict[str, str]]]:
    """The regression the paper's equation error solves: the record with the smoothed
    states and derivatives (``beta_eq``, ``p_dot``, ``r_dot``) added, and the regressors of
    each row (a control that does not move is left out)."""
    missing = [c for c in ("time", "beta", "p", "r", "phi", "da", "dr") if c not in record]
    if missing:
        raise ParameterError(f"equation error: record lacks channel(s) {missing}")
    frame = record.copy()
    if "psi" not in frame:
        frame["psi"] = 0.0
    t = frame["time"].to_numpy(dtype=float)
    d = {k: smoothed_derivative(t, frame[k].to_numpy(dtype=float), window_s)
         for k in ("beta", "p", "r")}
    for k in ("beta", "p", "r", "phi", "psi"):  # noise on regressors biases least squares
        frame[k] = smoothed(t, frame[k].to_numpy(dtype=float), window_s)
    g_phi, g_psi = fc.g1 / fc.V, -fc.g2 / fc.V
    frame["beta_eq"] = d["beta"] - (fc.alpha_rad * frame["p"] - frame["r"]
                                    + g_phi * frame["phi"] + g_psi * frame["psi"])
    frame["p_dot"], frame["r_dot"] = d["p"], d["r"]
    quiet = [u for u in ("da", "dr") if np.ptp(frame[u].to_numpy(dtype=float)) == 0]
    rows = {out: {n: reg for n, reg in terms.items() if reg not in quiet}
            for out, terms in ROWS.items()}
    return frame, rows


def to_paper(fc: FlightCondition, dimensional: dict[str, float],
             covariances: list[FloatArray]) -> tuple[list[str], FloatArray, list[FloatArray]]:
    """The paper's derivatives from the dimensional ones (biases dropped) and each given
    covariance of the dimensional ones mapped likewise."""
    names = [n for n in dimensional if not n.endswith("_0")]
    out, T, c = _paper_map(fc, names)
    values = T @ np.array([dimensional[n] for n in names]) + c
    index = [list(dimensional).index(n) for n in names]
    mapped = [T @ cov[np.ix_(index, index)] @ T.T for cov in covariances]
    return out, values, mapped


def paper_equation_error(record: pd.DataFrame, fc: FlightCondition,
                         window_s: float = 1.0) -> EstimationResult:
    """Equation error on one HP 115 record at the condition ``fc`` (its trim alpha); a
    control that does not move in the record is left out (its derivatives are not
    reported)."""
    frame, rows = paper_regression(record, fc, window_s)
    ee = EquationError(rows).fit(frame)
    order = list(ee.params_)
    out, values, (paper_cov, paper_cov_c) = to_paper(
        fc, ee.params_, [ee.cov_.loc[order, order].to_numpy(),
                         ee.cov_corrected_.loc[order, order].to_numpy()])
    params = {n: {"value": float(values[i]), "se": float(np.sqrt(paper_cov[i, i])),
                  "se_corrected": float(np.sqrt(paper_cov_c[i, i]))}
              for i, n in enumerate(out)}
    return EstimationResult("ee", params, ee.fit_, pd.DataFrame(paper_cov, index=out,
                                                                columns=out),
                            extra={"model": "paper", "derivative_window_s": window_s,
                                   "dimensional": ee.result().estimates})
