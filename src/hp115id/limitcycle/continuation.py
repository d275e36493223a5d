"""Continuation of Dutch-roll limit cycles in alpha from the Hopf point (pseudo-arclength).

Unknowns ``y = (p0, r0, chi0, T, alpha)`` with beta0 = 0 (the section); equations: the orbit
closes, ``z(T; z0, alpha) = z0`` (4), plus the pseudo-arclength condition
``t . (y - y_prev) = ds`` along the tangent t. Following arclength instead of alpha goes round
folds (where two cycles, stable and unstable, merge), which natural continuation in alpha
cannot. Stability along the branch is from the Floquet multipliers; folds are where
``d alpha / ds`` changes sign.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import HP115Error, ParameterError
from hp115id.kernel_cache import check_kernel
from hp115id.limitcycle.exact import ShootingError, flow_with_monodromy, sample_orbit
from hp115id.limitcycle.lateral import exact_orbit, predict_approx, reduced_field
from hp115id.modes_over_alpha import divergence_alpha_rad
from hp115id.results import Result, figure_of

#: Weight of alpha (rad) against the orbit unknowns in the arclength norm.
ALPHA_WEIGHT = 10.0


@dataclass(frozen=True, repr=False)
class Branch(Result):
    """A branch of limit cycles against alpha (the bifurcation diagram).

    ``frame`` columns: ``alpha_deg, sigma_s_rad`` (first harmonic of beta), ``beta_peak_rad,
    omega_s (also omega_s_rad_s), period_s, stable, max_multiplier``; ``folds_deg`` lists the
    alphas of folds.
    """

    variant: str
    hopf_alpha_deg: float
    frame: pd.DataFrame
    folds_deg: list[float]

    def to_frame(self) -> pd.DataFrame:
        """The orbits (a copy)."""
        return self.frame.copy()

    def write(self, path: str | Path) -> None:
        """The orbits as CSV, atomically."""
        from hp115id.io import atomic_write

        with atomic_write(path) as handle:
            self.frame.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")

    def to_dict(self) -> dict[str, Any]:
        """``{"variant", "hopf_alpha_deg", "folds_deg", "rows"}``."""
        return {"variant": self.variant, "hopf_alpha_deg": self.hopf_alpha_deg,
                "folds_deg": self.folds_deg, "rows": self.frame.to_dict(orient="records")}

    def __repr__(self) -> str:
        folds = ", ".join(f"{f:.2f}" for f in self.folds_deg) or "none"
        return (f"Branch({self.variant}, {len(self.frame)} orbits from the Hopf point at "
                f"{self.hopf_alpha_deg:.2f} deg, folds at {folds} deg)")

    def plot(self, ax: Any = None, label: str = "exact orbits") -> Any:
        """Amplitude against alpha: stable solid, unstable dashed, folds marked."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        f = self.frame
        amp = np.degrees(f["sigma_s_rad"].to_numpy())
        alpha = f["alpha_deg"].to_numpy()
        stable = f["stable"].to_numpy(bool)
        ax.plot(np.where(stable, alpha, np.nan), np.where(stable, amp, np.nan), "-",
                color="C0", label=f"{label}: stable")
        ax.plot(np.where(~stable, alpha, np.nan), np.where(~stable, amp, np.nan), "--",
                color="C3", label=f"{label}: unstable")
        ax.plot([self.hopf_alpha_deg], [0.0], "ko", label="Hopf point (linear divergence)")
        for fold in self.folds_deg:
            ax.axvline(fold, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("trimmed angle of attack [deg]")
        ax.set_ylabel("first-harmonic sideslip amplitude [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return figure_of(ax)


Flow = Callable[..., tuple[np.ndarray, np.ndarray | None, np.ndarray | None]]


def _flow_of(kernel: str) -> Callable[[LateralDynamics], Flow]:
    """``flow(dyn)(z0, T, monodromy, samples) -> (z(T), M or None, orbit or None)`` for the
    compiled kernels or the reference (scipy's DOP853 through the Python field)."""
    if check_kernel(kernel, "continue_branch") == "compiled":
        from hp115id.limitcycle import kernels

        def compiled(dyn: LateralDynamics) -> Flow:
            coef, rates = kernels.pack(dyn)

            def flow(z0: np.ndarray, T: float, monodromy: bool = False, samples: int = 0
                     ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
                return kernels.flow_lateral(coef, rates, z0, T, monodromy, samples)

            return flow

        return compiled

    def reference(dyn: LateralDynamics) -> Flow:
        f, jac = reduced_field(dyn)

        def flow(z0: np.ndarray, T: float, monodromy: bool = False, samples: int = 0
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
            orbit = sample_orbit(f, z0, T, samples) if samples else None
            if monodromy:
                zT, M = flow_with_monodromy(f, jac, z0, T, rtol=1e-9, atol=1e-11)
                return zT, M, orbit
            return _flow(f, z0, T), None, orbit

        return flow

    return reference


def _closing_residual(aircraft: Aircraft, variant: str, kernel: str = "compiled"
                      ) -> Callable[..., Any]:
    """``G(y) = z(T) - z0`` and, when asked, its 4x5 Jacobian and the monodromy matrix."""
    flow_at = _flow_of(kernel)

    def residual(y: np.ndarray, with_jacobian: bool
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        p0, r0, chi0, T, alpha = y
        dyn = LateralDynamics.from_condition(aircraft.at(float(alpha), variant))
        flow = flow_at(dyn)
        z0 = np.array([0.0, p0, r0, chi0])
        if not with_jacobian:
            return flow(z0, float(T))[0] - z0, None, None
        zT, M, _ = flow(z0, float(T), True)
        assert M is not None
        h = 1e-6
        dyn_h = LateralDynamics.from_condition(aircraft.at(float(alpha) + h, variant))
        zT_h = flow_at(dyn_h)(z0, float(T))[0]
        f, _ = reduced_field(dyn)
        J = np.column_stack([(M - np.eye(4))[:, 1:], f(zT), (zT_h - zT) / h])
        return zT - z0, J, M

    return residual


def _flow(f: Callable[[np.ndarray], np.ndarray], z0: np.ndarray, T: float) -> np.ndarray:
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, z: f(z), (0.0, T), z0, method="DOP853", rtol=1e-9, atol=1e-11)
    if not sol.success:
        raise ShootingError(f"integration failed: {sol.message}")
    return np.asarray(sol.y[:, -1])


def _tangent(J: np.ndarray, previous: np.ndarray | None, weights: np.ndarray) -> np.ndarray:
    """Unit null vector of the 4x5 Jacobian (in weighted coordinates), oriented along
    ``previous``."""
    _, _, vt = np.linalg.svd(J / weights)
    t = vt[-1] / weights
    t /= np.linalg.norm(t * weights)
    if previous is not None and np.dot(t * weights, previous * weights) < 0:
        t = -t
    return t


def continue_branch(
    aircraft: Aircraft,
    variant: str,
    alpha_max_deg: float | None = None,
    points: int = 100,
    step: float = 0.02,
    progress: bool = False,
    kernel: str = "compiled",
) -> Branch:
    """Follow the limit cycles from the Hopf point for ``points`` steps or until alpha leaves
    ``[Hopf - 10 deg, alpha_max]`` (default: the model's upper limit).

    Parameters
    ----------
    step : float
        Initial arclength step (weighted norm; alpha weighted by ALPHA_WEIGHT per rad).
    kernel : {"compiled", "reference"}
        The numba-compiled flow or scipy's DOP853 through the Python field (the tests compare
        the two branches).
    """
    hopf = divergence_alpha_rad(aircraft, variant)
    if hopf is None:
        raise ParameterError(f"no Hopf point: the {variant} Dutch roll does not lose its "
                             "damping in the model's alpha range")
    alpha_hi = math.radians(alpha_max_deg if alpha_max_deg is not None
                            else aircraft.alpha_range.max_deg)
    alpha_lo = max(math.radians(aircraft.alpha_range.min_deg), hopf - math.radians(10.0))
    start = _start_near_hopf(aircraft, variant, hopf, kernel)
    residual = _closing_residual(aircraft, variant, kernel)
    flow_at = _flow_of(kernel)
    weights = np.array([1.0, 1.0, 1.0, 1.0, ALPHA_WEIGHT])
    y = start
    _, J, _ = residual(y, True)
    # Orient the first tangent away from the Hopf point: the orbit's size must grow.
    tangent = _tangent(J, np.concatenate([y[:3], [0.0, 0.0]]), weights)
    rows = [_describe(aircraft, variant, y, flow_at)]
    ds = step
    for _ in tqdm(range(points - 1), desc=f"continuation ({variant})", disable=not progress,
                  leave=False):
        predicted = y + ds * tangent
        if not (alpha_lo <= predicted[4] <= alpha_hi):
            break
        y_new, J_new = _corrector(residual, predicted, tangent, y, ds, weights)
        if y_new is None:
            ds /= 2
            if ds < 1e-5:
                break
            continue
        y, tangent = y_new, _tangent(J_new, tangent, weights)
        rows.append(_describe(aircraft, variant, y, flow_at))
        if abs(float(rows[-1]["max_multiplier"]) - 1.0) < 1e-5:
            # A second multiplier at +1: a branch point (e.g. symmetry breaking) or a fold of
            # a very flat branch; pseudo-arclength alone cannot choose the branch here.
            break
        ds = min(ds * 1.3, 4 * step)
        if not (alpha_lo <= y[4] <= alpha_hi):
            break
    frame = pd.DataFrame(rows)
    frame = frame[(frame.alpha_deg >= math.degrees(alpha_lo))
                  & (frame.alpha_deg <= math.degrees(alpha_hi))].reset_index(drop=True)
    frame["hopf_alpha_deg"] = math.degrees(hopf)
    return Branch(variant, math.degrees(hopf), frame, _folds(frame))


def _corrector(residual: Callable[..., Any], y: np.ndarray, tangent: np.ndarray,
               y_prev: np.ndarray, ds: float, weights: np.ndarray,
               max_iter: int = 10) -> tuple[np.ndarray | None, np.ndarray]:
    """Chord Newton: the Jacobian of the predicted point, then cheap residual-only steps."""
    try:
        G, J, _ = residual(y, True)
    except (HP115Error, ValueError):
        return None, np.zeros((4, 5))
    A = np.vstack([J, tangent * weights**2])
    for _ in range(max_iter):
        arc = float(np.dot(tangent * weights**2, y - y_prev) - ds)
        delta = np.linalg.solve(A, -np.concatenate([G, [arc]]))
        y = y + delta
        if np.max(np.abs(delta * weights)) < 1e-9:
            return y, J
        try:
            G, _, _ = residual(y, False)
        except (HP115Error, ValueError):
            return None, J
    return None, J


def _start_near_hopf(aircraft: Aircraft, variant: str, hopf: float, kernel: str
                     ) -> np.ndarray:
    """First orbit of the branch: the smallest cycle averaging finds 0.3 deg either side of
    the Hopf point (supercritical: above it; subcritical: below), refined by shooting."""
    candidates = []
    for offset_deg in (0.3, -0.3):
        alpha = hopf + math.radians(offset_deg)
        dyn = LateralDynamics.from_condition(aircraft.at(alpha, variant))
        for c in predict_approx(dyn).cycles:
            candidates.append((c.sigma_s_rad, alpha, dyn, c))
    for _, alpha, dyn, c in sorted(candidates, key=lambda item: item[0]):
        try:
            cycle = exact_orbit(dyn, c.sigma_s_rad, c.omega_s, stable_guess=c.stable,
                                kernel=kernel)
        except ShootingError:
            continue
        assert cycle.orbit is not None and cycle.period_s is not None
        z0 = cycle.orbit.z0
        return np.array([z0[1], z0[2], z0[3], cycle.period_s, alpha])
    raise ParameterError("could not start the branch: no orbit found within 0.3 deg of the "
                         f"Hopf point at {math.degrees(hopf):.2f} deg")


def _describe(aircraft: Aircraft, variant: str, y: np.ndarray,
              flow_at: Callable[[LateralDynamics], Flow]) -> dict[str, float | bool]:
    p0, r0, chi0, T, alpha = (float(v) for v in y)
    dyn = LateralDynamics.from_condition(aircraft.at(alpha, variant))
    z0 = np.array([0.0, p0, r0, chi0])
    _, M, orbit = flow_at(dyn)(z0, T, True, 256)
    assert M is not None and orbit is not None
    multipliers = np.linalg.eigvals(M)
    nontrivial = np.delete(multipliers, int(np.argmin(np.abs(multipliers - 1.0))))
    beta = orbit[0]
    first = 2.0 / len(beta) * abs(np.sum(beta * np.exp(-2j * np.pi * np.arange(len(beta))
                                                       / len(beta))))
    return {"alpha_deg": math.degrees(alpha), "sigma_s_rad": float(first),
            "beta_peak_rad": float(np.max(np.abs(beta))), "omega_s": 2 * math.pi / T,
            "omega_s_rad_s": 2 * math.pi / T,
            "period_s": T, "stable": bool(np.all(np.abs(nontrivial) < 1.0)),
            "max_multiplier": float(np.max(np.abs(nontrivial)))}


def _folds(frame: pd.DataFrame) -> list[float]:
    a = frame["alpha_deg"].to_numpy()
    d = np.diff(a)
    idx = np.nonzero(d[:-1] * d[1:] < 0)[0]
    return [float(a[i + 1]) for i in idx]
