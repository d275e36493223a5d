"""Lateral equations of motion (1a)-(1e) of the seed paper, their linearisation and quartic.

States ``x = (beta, p, r, phi, psi)`` in rad and rad/s; controls ``u = (da, dr)`` in rad; an
optional side gust ``v_gust`` (m/s, positive along the body y axis) makes the aerodynamic
sideslip ``beta - v_gust / V``. Equations as printed::

    V beta' - V alpha p + V r - g1 phi + g2 psi = (rho S V^2/m) [y(beta) + yp ps/V + yr rs/V + ...]
    p' - (Ixz/Ix) r' = (rho S V^2 s / Ix) [l(beta) + lp ps/V + lr rs/V + ...]
    r' - (Ixz/Iz) p' = (rho S V^2 s / Iz) [n(beta) + np ps/V + nr rs/V + ...]
    phi' = p,  psi' = r

``...`` are the control terms ``y_da da + y_dr dr`` (likewise l, n). The inertia coupling is
solved once, so the moment rows below are the *decoupled* dimensional derivatives
(``p' = Lb(beta) + Lp p + Lr r + ...``).

Eliminating p, r, phi, psi gives Eq. (2), ``D^4 beta + D^3 A(beta) + D^2 B(beta) + D C(beta)
+ D(beta) = 0``. Because the system is linear in everything but beta, the elimination is exact
and each coefficient is affine in the beta column ``(Yb_k, Lb_k, Nb_k)`` of the state matrix:
see :func:`quartic_row`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # the model imports the dynamics lazily; no cycle at run time
    from hp115id.aircraft import FlightCondition

FloatArray = NDArray[np.float64]
STATE_NAMES = ("beta", "p", "r", "phi", "psi")
CONTROL_NAMES = ("da", "dr")


def odd_polynomial(coefficients: FloatArray, x: ArrayLike) -> FloatArray:
    """Evaluate ``c[0] x + c[1] x^3 + c[2] x^5 + ...`` (Horner in x^2).

    ``coefficients`` may have trailing batch dimensions that broadcast against ``x``.
    """
    x = np.asarray(x, dtype=float)
    x2 = x * x
    acc = np.asarray(coefficients[-1], dtype=float) * np.ones_like(x)
    for c in coefficients[-2::-1]:
        acc = acc * x2 + c
    return acc * x


def odd_polynomial_slope(coefficients: FloatArray, x: ArrayLike) -> FloatArray:
    """Derivative of :func:`odd_polynomial` with respect to x."""
    x = np.asarray(x, dtype=float)
    powers = np.arange(1, 2 * len(coefficients), 2, dtype=float)
    slope_coeffs = coefficients * powers.reshape((-1,) + (1,) * (np.ndim(coefficients) - 1))
    x2 = x * x
    acc = np.asarray(slope_coeffs[-1], dtype=float) * np.ones_like(x)
    for c in slope_coeffs[-2::-1]:
        acc = acc * x2 + c
    return acc


@dataclass(frozen=True)
class LateralDynamics:
    """Dimensional coefficients of Eqs. (1a)-(1e) at one flight condition.

    Attributes
    ----------
    condition : FlightCondition
        The numbers these coefficients come from.
    Yb, Lb, Nb : ndarray
        beta-column coefficients per odd power (1/s, 1/s^2, 1/s^2): ``beta' = Yb_k beta^k + ...``,
        ``p' = Lb_k beta^k + ...``, ``r' = Nb_k beta^k + ...`` (moments decoupled for Ixz).
    Yp, Yr, Lp, Lr, Np, Nr : float
        Rate coefficients; ``Yp`` includes the kinematic ``alpha`` and ``Yr`` the ``-1``.
    Gphi, Gpsi : float
        ``g1 / V`` and ``-g2 / V`` (1/s): the phi and psi coefficients of beta'.
    B : ndarray, shape (3, 2)
        Control coefficients of (beta', p', r') per rad of (da, dr).
    """

    condition: FlightCondition
    Yb: FloatArray
    Lb: FloatArray
    Nb: FloatArray
    Yp: float
    Yr: float
    Lp: float
    Lr: float
    Np: float
    Nr: float
    Gphi: float
    Gpsi: float
    B: FloatArray

    @classmethod
    def from_condition(cls, fc: FlightCondition) -> LateralDynamics:
        """Build the dimensional coefficients from a :class:`FlightCondition`."""
        f = fc.factors()
        K, roll_force, yaw_force, rate = f.side, f.roll, f.yaw, f.rate
        ex, ez, det = f.ex, f.ez, f.det

        def decouple(L: Any, N: Any) -> tuple[Any, Any]:
            if not (isinstance(L, float) and isinstance(N, float)):  # floats: no round trip
                L, N = np.asarray(L, dtype=float), np.asarray(N, dtype=float)
            return (L - ex * N) / det, (N - ez * L) / det

        n_terms = max(len(fc.y), len(fc.l), len(fc.n))

        def pad(c: FloatArray) -> FloatArray:
            c = np.asarray(c, dtype=float)
            if len(c) == n_terms:
                return c
            out = np.zeros((n_terms, *c.shape[1:]))
            out[:len(c)] = c
            return out

        Lb, Nb = decouple(roll_force * pad(fc.l), yaw_force * pad(fc.n))  # (K,) or (K, M)
        Lp, Np = decouple(roll_force * rate * fc.lp, yaw_force * rate * fc.np)
        Lr, Nr = decouple(roll_force * rate * fc.lr, yaw_force * rate * fc.nr)
        c = fc.controls
        if np.ndim(K):  # a batch over alpha (Aircraft.at_many): controls are not batched
            Y_u = L_u = N_u = np.zeros(2)
        else:
            L_u, N_u = decouple(
                roll_force * np.array([c.get("l_da", 0.0), c.get("l_dr", 0.0)]),
                yaw_force * np.array([c.get("n_da", 0.0), c.get("n_dr", 0.0)]),
            )
            Y_u = K * np.array([c.get("y_da", 0.0), c.get("y_dr", 0.0)])
        return cls(
            condition=fc,
            Yb=K * pad(fc.y),
            Lb=Lb,
            Nb=Nb,
            Yp=_scalar(fc.alpha_rad + K * fc.yp * rate),
            Yr=_scalar(-1.0 + K * fc.yr * rate),
            Lp=_scalar(Lp),
            Lr=_scalar(Lr),
            Np=_scalar(Np),
            Nr=_scalar(Nr),
            Gphi=fc.g1 / fc.V,
            Gpsi=-fc.g2 / fc.V,
            B=np.vstack([Y_u, L_u, N_u]),
        )

    # ------------------------------------------------------------------ nonlinear equations
    def rhs(
        self,
        t: float,
        x: ArrayLike,
        u: ArrayLike = (0.0, 0.0),
        v_gust: ArrayLike = 0.0,
    ) -> FloatArray:
        """Time derivative of the state (Eqs. 1a-1e).

        Parameters
        ----------
        t : float
            Time (s); unused, for ``solve_ivp``.
        x : array_like, shape (5,) or (5, N)
            ``(beta, p, r, phi, psi)`` in rad, rad/s; a second axis runs N cases at once.
        u : array_like, shape (2,) or (2, N)
            ``(da, dr)`` in rad.
        v_gust : float or array_like, shape (N,)
            Side-gust velocity (m/s).
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        beta, p, r, phi, psi = x
        beta_air = beta - np.asarray(v_gust) / self.condition.V
        da, dr = u[0], u[1]
        B = self.B
        beta_dot = (
            odd_polynomial(self.Yb, beta_air) + self.Yp * p + self.Yr * r
            + self.Gphi * phi + self.Gpsi * psi + B[0, 0] * da + B[0, 1] * dr
        )
        p_dot = odd_polynomial(self.Lb, beta_air) + self.Lp * p + self.Lr * r + B[1, 0] * da \
            + B[1, 1] * dr
        r_dot = odd_polynomial(self.Nb, beta_air) + self.Np * p + self.Nr * r + B[2, 0] * da \
            + B[2, 1] * dr
        return np.stack([beta_dot, p_dot, r_dot, p * np.ones_like(beta), r * np.ones_like(beta)])

    def jacobian(self, x: ArrayLike) -> FloatArray:
        """State Jacobian ``d rhs / d x`` at state ``x`` (no gust, shape (5, 5))."""
        beta = float(np.asarray(x, dtype=float)[0])
        A = self.state_matrix()
        A[0, 0] = float(odd_polynomial_slope(self.Yb, beta))
        A[1, 0] = float(odd_polynomial_slope(self.Lb, beta))
        A[2, 0] = float(odd_polynomial_slope(self.Nb, beta))
        return A

    def side_acceleration(self, x: ArrayLike, u: ArrayLike = (0.0, 0.0),
                          v_gust: ArrayLike = 0.0) -> FloatArray:
        """Lateral specific force at the centre of gravity, ``ay`` (m/s^2).

        ``ay = (rho S V^2 / m) [y(beta) + yp ps/V + yr rs/V + y_da da + y_dr dr]``, what an
        accelerometer on the y axis reads.
        """
        fc = self.condition
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        beta_air = x[0] - np.asarray(v_gust) / fc.V
        f = fc.factors()
        K, rate = f.side, f.rate
        bracket = (
            odd_polynomial(self.Yb / K, beta_air) + fc.yp * rate * x[1] + fc.yr * rate * x[2]
            + fc.controls.get("y_da", 0.0) * u[0] + fc.controls.get("y_dr", 0.0) * u[1]
        )
        return np.asarray(K * fc.V * bracket)

    # ------------------------------------------------------------------ linear analysis
    def state_matrix(self) -> FloatArray:
        """Linearised state matrix about straight flight (shape (5, 5), states as STATE_NAMES)."""
        return np.array(
            [
                [self.Yb[0], self.Yp, self.Yr, self.Gphi, self.Gpsi],
                [self.Lb[0], self.Lp, self.Lr, 0.0, 0.0],
                [self.Nb[0], self.Np, self.Nr, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0, 0.0],
            ]
        )

    def control_matrix(self) -> FloatArray:
        """Control matrix (shape (5, 2), columns da, dr)."""
        return np.vstack([self.B, np.zeros((2, 2))])

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the linearised system (complex, 1/s)."""
        return np.linalg.eigvals(self.state_matrix())

    def quartic(self) -> FloatArray:
        """Coefficients of Eq. (2): one row ``[a, b, c, d]`` per odd power, the linear first.

        The linear row is the characteristic polynomial of :meth:`state_matrix` divided by s
        (the zero root comes from phi and psi entering only through ``g1 phi - g2 psi``).
        """
        rows = [quartic_row(self, k, include_constant=(k == 0)) for k in range(len(self.Yb))]
        return np.array(rows)


def _scalar(value: ArrayLike) -> float:
    """A float for one flight condition; an array passes through for a batch over alpha."""
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else arr  # type: ignore[return-value]


def quartic_row(dyn: LateralDynamics, k: int, include_constant: bool) -> FloatArray:
    """Row ``[a, b, c, d]`` of Eq. (2) for the power ``2k+1`` of beta.

    Expanding ``det(sI - A) / s`` along the beta column gives (T = Lp + Nr, Delta = Lp Nr - Lr Np)::

        a = -T              - Yb
        b =  Delta          + Yb T - Yp Lb - Yr Nb
        c = -Yb Delta + Yp (Lb Nr - Lr Nb) - Yr (Lb Np - Nb Lp) - Gphi Lb - Gpsi Nb
        d =  Gphi (Lb Nr - Lr Nb) - Gpsi (Lb Np - Nb Lp)

    Every term but the leading ``-T`` and ``Delta`` is linear in (Yb, Lb, Nb), so the row for a
    higher power is the linear part evaluated at that power's beta column (the paper's "replace
    y1 by y3"); ``include_constant`` adds the beta-free part, which belongs to the linear row.
    """
    Yb, Lb, Nb = dyn.Yb[k], dyn.Lb[k], dyn.Nb[k]
    T = dyn.Lp + dyn.Nr
    delta = dyn.Lp * dyn.Nr - dyn.Lr * dyn.Np
    roll_yaw = Lb * dyn.Nr - dyn.Lr * Nb
    yaw_roll = Lb * dyn.Np - Nb * dyn.Lp
    a = -Yb
    b = Yb * T - dyn.Yp * Lb - dyn.Yr * Nb
    c = -Yb * delta + dyn.Yp * roll_yaw - dyn.Yr * yaw_roll - dyn.Gphi * Lb - dyn.Gpsi * Nb
    d = dyn.Gphi * roll_yaw - dyn.Gpsi * yaw_roll
    if include_constant:
        a -= T
        b += delta
    return np.array([a, b, c, d], dtype=float)
