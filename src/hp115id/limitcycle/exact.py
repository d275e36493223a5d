"""Exact periodic orbits by shooting, with Floquet multipliers.

A periodic orbit of ``z' = f(z)`` with period T satisfies ``z(T; z0) = z0``. One component of
z0 is pinned by a phase condition (a Poincare section: for the Dutch roll ``beta(0) = 0`` with
``beta'(0) > 0``; for an oscillator ``x'(0) = 0`` at a maximum of x), leaving n unknowns (the
other components and T) for n equations. Newton's method uses the monodromy matrix from the
variational equations, so it converges quadratically from the averaging method's guess, and
works the same for stable and unstable orbits. The monodromy matrix's eigenvalues are the
Floquet multipliers (one is 1, the direction along the orbit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from hp115id.errors import ParameterError

FloatArray = NDArray[np.float64]
VectorField = Callable[[FloatArray], FloatArray]
JacobianField = Callable[[FloatArray], FloatArray]


class ShootingError(ParameterError):
    """Newton's method on the periodicity condition did not converge."""


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit found by shooting.

    Attributes
    ----------
    z0 : ndarray
        State at the phase condition (t = 0).
    period_s : float
        Period T (s).
    multipliers : ndarray of complex
        Floquet multipliers (eigenvalues of the monodromy matrix).
    samples : ndarray, shape (n_states, M)
        The orbit at M equally spaced times over one period (t_j = j T / M).
    iterations : int
        Newton iterations used.
    """

    z0: FloatArray
    period_s: float
    multipliers: np.ndarray
    samples: FloatArray
    iterations: int

    @property
    def omega(self) -> float:
        """2 pi / T (rad/s)."""
        return 2 * np.pi / self.period_s

    @property
    def stable(self) -> bool:
        """All multipliers but the trivial one inside the unit circle."""
        return bool(np.all(np.abs(self.nontrivial_multipliers()) < 1.0))

    def nontrivial_multipliers(self) -> np.ndarray:
        """Multipliers without the one closest to 1 (the flow direction)."""
        m = np.asarray(self.multipliers)
        trivial = int(np.argmin(np.abs(m - 1.0)))
        return np.delete(m, trivial)

    def harmonic(self, index: int, k: int = 1) -> complex:
        """k-th complex Fourier coefficient of component ``index``, scaled so that
        ``x(t) ~ |c| cos(k omega t + arg c)``."""
        x = self.samples[index]
        M = x.shape[0]
        return complex(2.0 / M * np.sum(x * np.exp(-2j * np.pi * k * np.arange(M) / M)))

    def peak(self, index: int) -> float:
        """max |x| over the orbit (sampled; a dense grid)."""
        return float(np.max(np.abs(self.samples[index])))

    def to_frame(self, names: tuple[str, ...] | None = None) -> pd.DataFrame:
        """The sampled orbit with a time column."""
        names = names or tuple(f"z{i}" for i in range(self.samples.shape[0]))
        M = self.samples.shape[1]
        data = {"time": np.arange(M) * self.period_s / M}
        data.update({n: self.samples[i] for i, n in enumerate(names)})
        return pd.DataFrame(data)

    def plot(self, ax: Any = None, index: int = 0, label: str = "exact orbit") -> Any:
        """Plot one component over one period."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        frame = self.to_frame()
        ax.plot(frame["time"], self.samples[index], label=label)
        ax.set_xlabel("time [s]")
        ax.legend()
        return ax.figure


def _variational_rhs(f: VectorField, jac: JacobianField, n: int) -> Callable[..., FloatArray]:
    def rhs(t: float, y: FloatArray) -> FloatArray:
        z = y[:n]
        phi = y[n:].reshape(n, n)
        return np.concatenate([f(z), (jac(z) @ phi).ravel()])

    return rhs


def flow_with_monodromy(f: VectorField, jac: JacobianField, z0: FloatArray, T: float,
                        rtol: float = 1e-10, atol: float = 1e-12) -> tuple[FloatArray, FloatArray]:
    """z(T) and the state-transition matrix dz(T)/dz0."""
    n = len(z0)
    y0 = np.concatenate([z0, np.eye(n).ravel()])
    sol = solve_ivp(_variational_rhs(f, jac, n), (0.0, T), y0, method="DOP853", rtol=rtol,
                    atol=atol)
    if not sol.success:
        raise ShootingError(f"integration failed: {sol.message}")
    y = sol.y[:, -1]
    return y[:n], y[n:].reshape(n, n)


def sample_orbit(f: VectorField, z0: FloatArray, T: float, points: int = 512,
                 rtol: float = 1e-10, atol: float = 1e-12) -> FloatArray:
    """The orbit at ``points`` equally spaced times over one period."""
    t_eval = np.arange(points) * T / points
    sol = solve_ivp(lambda t, z: f(z), (0.0, T), z0, method="DOP853", t_eval=t_eval,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise ShootingError(f"integration failed: {sol.message}")
    return np.asarray(sol.y)


def settle_onto_section(
    f: VectorField,
    z0: FloatArray,
    phase_index: int,
    T_guess: float,
    direction: float,
    periods: float = 30.0,
    backward: bool = False,
) -> tuple[FloatArray, float]:
    """Integrate ``periods`` guessed periods (backward in time for an unstable orbit) and
    return the state at the last crossing of ``z[phase_index] = 0`` in ``direction`` and the
    time between the last two crossings: a good start for :func:`shoot` when the averaging
    guess is poor (strongly nonlinear oscillations)."""
    sign = -1.0 if backward else 1.0

    def event(t: float, z: FloatArray) -> float:
        return float(z[phase_index])

    event.direction = direction * sign  # type: ignore[attr-defined]
    sol = solve_ivp(lambda t, z: sign * f(z), (0.0, periods * T_guess), z0, method="DOP853",
                    events=event, rtol=1e-9, atol=1e-12)
    times, states = sol.t_events[0], sol.y_events[0]
    if len(times) < 3:
        raise ShootingError("the motion does not return to the section: no periodic orbit "
                            "near the guess")
    return np.asarray(states[-1], dtype=float), float(times[-1] - times[-2])


def shoot(
    f: VectorField,
    jac: JacobianField,
    z0_guess: FloatArray,
    T_guess: float,
    phase_index: int,
    tol: float = 1e-10,
    max_iter: int = 30,
    samples: int = 512,
) -> PeriodicOrbit:
    """Find a periodic orbit by Newton's method on ``z(T) - z0 = 0``.

    Parameters
    ----------
    f, jac : callables
        Vector field and its Jacobian, functions of the state.
    z0_guess : ndarray
        Starting state; ``z0_guess[phase_index]`` is held fixed (the Poincare section).
    T_guess : float
        Starting period (s).
    phase_index : int
        The pinned component.
    tol : float
        Convergence on the size of the Newton step, relative to the state scale.
    """
    z = np.asarray(z0_guess, dtype=float).copy()
    n = len(z)
    free = [i for i in range(n) if i != phase_index]
    T = float(T_guess)
    if not (np.isfinite(T) and T > 0):
        raise ShootingError(f"period guess must be positive, got {T_guess}")
    scale = max(1e-12, float(np.max(np.abs(z))))
    for iteration in range(1, max_iter + 1):
        zT, M = flow_with_monodromy(f, jac, z, T)
        residual = zT - z
        J = np.column_stack([(M - np.eye(n))[:, free], f(zT)])
        try:
            step = np.linalg.solve(J, -residual)
        except np.linalg.LinAlgError:
            raise ShootingError("singular shooting Jacobian (no isolated orbit here)") from None
        # Damp steps that would flip the period or leap far from the guess.
        limit = 0.5 * max(scale, 1e-6)
        factor = min(1.0, limit / max(1e-300, float(np.max(np.abs(step[:-1])))),
                     0.5 * T / max(1e-300, abs(step[-1])))
        z[free] += factor * step[:-1]
        T += factor * step[-1]
        scale = max(1e-12, float(np.max(np.abs(z))))
        if factor == 1.0 and np.max(np.abs(step[:-1])) < tol * scale and abs(step[-1]) < tol * T:
            _, M = flow_with_monodromy(f, jac, z, T)
            return PeriodicOrbit(z0=z, period_s=T, multipliers=np.linalg.eigvals(M),
                                 samples=sample_orbit(f, z, T, samples), iterations=iteration)
    raise ShootingError(f"shooting did not converge in {max_iter} Newton iterations "
                        f"(last period {T:.6g} s, residual {np.max(np.abs(residual)):.3g})")
