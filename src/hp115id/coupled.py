"""The lateral motion with what the paper's Eqs. (1a)-(1e) leave out: finite attitude and the
longitudinal motion it couples to.

The averaging theory, like the paper's Eqs. (1a)-(1e), treats the motion as purely lateral at a
fixed angle of attack and speed, with the small-angle gravity terms ``g1 phi - g2 psi``. The
paper's simulator was "free to respond longitudinally" and its alpha oscillated "at twice the
lateral frequency" (paper, lines 60 and 151). :class:`CoupledDynamics` flies the same aircraft
with

- the attitude as a unit quaternion integrated from the body rates (p, q, r), gravity resolved
  exactly along the body axes (so phi and psi are finite rotations, not small angles);
- speed, alpha and q as states: ``V' = g (d . v - D / W + T / W)`` (``v`` the unit vector
  along the velocity in body axes; thrust along the path, held at the trim drag),
  ``alpha' = q - tan(beta) (p cos(alpha) + r sin(alpha)) + (g / (V cos(beta))) (d_z cos(alpha)
  - d_x sin(alpha) - L / W)`` (lift from the model's lift curve, equal to the weight W at the
  trim), and ``q' = M_alpha (alpha - alpha_0) + M_q q + ((Iz - Ix) p r + Ixz (r^2 - p^2)) / Iy``;
- the inertial coupling ``(Iy - Iz) q r + Ixz p q`` and ``(Ix - Iy) p q - Ixz q r`` in the roll
  and yaw equations;
- every lateral derivative (and the kinematic ``alpha p`` of Eq. 1a) at the instantaneous
  alpha and speed.

``d = (d_x, d_y, d_z)`` is the unit vector down in body axes. Linearised about the trim (wings
level, ``theta = alpha_0``) these equations are the paper's (1a)-(1e) plus a decoupled
longitudinal motion (short period and phugoid): :func:`hp115id.simulate.simulate` and
:func:`simulate_coupled` agree to second order in the amplitude (tested), so whatever
separates their limit cycles is the finite-amplitude kinematics and the coupling.
:func:`hp115id.coupling_effects.coupling_study` adds the effects one at a time.

Two forms of the same equations: :meth:`CoupledDynamics.rhs` in Python floats (the reference,
integrated by DOP853 at rtol 1e-8 for the records: :func:`simulate_coupled`) and
:meth:`CoupledDynamics.as_model`, the same operations as an :class:`hp115id.Model` compiled to
machine code, which :meth:`CoupledDynamics.fly` integrates by RK4 in milliseconds (the coupling
study's long runs). Their right-hand sides agree to rounding (tested).

WHICH NUMBERS ARE OURS: the paper gives neither the pitching moment nor I_y nor the drag. The
short period is set by its frequency and damping (:class:`Longitudinal`, defaults 0.5 Hz and
0.5) from which ``M_alpha`` and ``M_q`` follow with the lift slope; ``I_y = I_z - I_x`` (the
thin-plate rule) unless given; the drag is ``CD0 + C_L tan(alpha)``. A constant-speed model
with the flight path free would be wrong here: the lift lost to the bank of the oscillation
makes the path steepen without end (nothing restores it), tilting the gravity terms of the
lateral equations; with the speed free, the phugoid holds the path near level, as in flight.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id._version import __version__
from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.errors import ParameterError
from hp115id.inputs import Signal, Zero
from hp115id.io import sha256_of
from hp115id.simulate import (
    RECORD_UNITS,
    SimulationResult,
    checked_noise,
    integrate,
    time_grid,
    with_measurement_noise,
)

if TYPE_CHECKING:
    from hp115id.model import Model

FloatArray = NDArray[np.float64]

#: The coupled model's states, in order (rad, rad/s; e0..e3 the attitude quaternion).
COUPLED_STATES = ("beta", "p", "r", "V", "alpha", "q", "e0", "e1", "e2", "e3")
#: Half-width of the alpha band (rad) over which the lateral coefficients are tabulated.
_ALPHA_BAND_RAD = math.radians(8.0)
#: Degree of the polynomial in alpha that carries each lateral coefficient (the model's are
#: polynomials of lower degree at constant speed, so the fit is exact to rounding).
_ALPHA_DEGREE = 6
#: RK4 steps per sample of :meth:`CoupledDynamics.fly`: at the study's 0.1 s, over 200 s
#: of the all-effects case at 21 deg, the sideslip differs from DOP853's at rtol 1e-8 by
#: 6e-6 of its amplitude (1e-4 with 4 steps), the steady amplitude by 2e-8.
SUBSTEPS = 8


@dataclass(frozen=True)
class Longitudinal:
    """The longitudinal numbers the paper does not give (ours).

    Attributes
    ----------
    short_period_hz : float
        Undamped frequency of the short period at the trim (Hz).
    short_period_damping : float
        Its damping ratio.
    Iy_kgm2 : float, optional
        Pitch inertia; default ``Iz - Ix`` (thin plate).
    CD0 : float
        Zero-lift drag in ``C_D = CD0 + C_L tan(alpha)`` (a slender wing's drag at high alpha
        is mostly its normal force's component along the path); the thrust, along the path,
        stays at the trim drag.
    inertial_coupling : bool
        Keep the gyroscopic terms (``q r``, ``p q`` in roll and yaw, ``p r``, ``r^2 - p^2`` in
        pitch); off only to see what they do.
    aerodynamic_coupling : bool
        Evaluate the lateral coefficients at the instantaneous alpha and speed; off (frozen at
        the trim) only to see what that does.
    """

    short_period_hz: float = 0.5
    short_period_damping: float = 0.5
    Iy_kgm2: float | None = None
    CD0: float = 0.01
    inertial_coupling: bool = True
    aerodynamic_coupling: bool = True

    def __post_init__(self) -> None:
        if not (self.short_period_hz > 0 and math.isfinite(self.short_period_hz)):
            raise ParameterError(f"short_period_hz must be > 0, got {self.short_period_hz!r}")
        if not (self.short_period_damping > 0 and math.isfinite(self.short_period_damping)):
            raise ParameterError("short_period_damping must be > 0, got "
                                 f"{self.short_period_damping!r}")
        if self.Iy_kgm2 is not None and not self.Iy_kgm2 > 0:
            raise ParameterError(f"Iy_kgm2 must be > 0, got {self.Iy_kgm2!r}")
        if not (self.CD0 >= 0 and math.isfinite(self.CD0)):
            raise ParameterError(f"CD0 must be >= 0, got {self.CD0!r}")


class CoupledDynamics:
    """Coupled lateral-longitudinal equations of one aircraft trimmed at ``alpha0_rad``.

    Parameters
    ----------
    aircraft : Aircraft
        The model (its lift curve gives the lift and the lift slope).
    alpha0_rad : float
        Trimmed angle of attack.
    variant : str
        Model variant.
    longitudinal : Longitudinal
        The short period and pitch inertia.
    """

    def __init__(self, aircraft: Aircraft, alpha0_rad: float, variant: str = "flight",
                 longitudinal: Longitudinal | None = None) -> None:
        self.longitudinal = longitudinal or Longitudinal()
        self.trim = aircraft.at(alpha0_rad, variant)
        self.alpha0_rad = alpha0_rad
        self.V = self.trim.V
        self.g = aircraft.atmosphere.g_mps2
        fc = self.trim
        self.Ix, self.Iz, self.Ixz = fc.Ix, fc.Iz, fc.Ixz
        self.Iy = self.longitudinal.Iy_kgm2 or (fc.Iz - fc.Ix)
        # (k11, k12, k21, k22): the extra roll and yaw moments to p' and r' (Ixz coupling)
        self._inertia_inv = np.linalg.inv(
            np.array([[fc.Ix, -fc.Ixz], [-fc.Ixz, fc.Iz]])).ravel().tolist()
        self._lift = aircraft.lift
        self._lift_scale = aircraft.variant(variant).lift_scale
        self._CL0 = aircraft.lift.CL(alpha0_rad)
        # per unit weight (the lift at the trim is the weight): thrust = the trim drag
        self._thrust = self.drag_coefficient(alpha0_rad) / (self._lift_scale * self._CL0)
        self._table(aircraft, variant)
        self._trim_row = [float(c) for c in self._coef[0]]   # the table at alpha0
        h = 1e-5
        slope = (aircraft.lift.CL(alpha0_rad + h) - aircraft.lift.CL(alpha0_rad - h)) / (2 * h)
        self.Z_alpha = self.g / self.V * slope / self._CL0          # 1/s
        omega = 2 * math.pi * self.longitudinal.short_period_hz
        self.M_q = self.Z_alpha - 2 * self.longitudinal.short_period_damping * omega
        self.M_alpha = -omega**2 - self.Z_alpha * self.M_q

    def _table(self, aircraft: Aircraft, variant: str) -> None:
        """The lateral coefficients at the trimmed speed as polynomials in alpha."""
        lo = max(math.radians(aircraft.alpha_range.min_deg), self.alpha0_rad - _ALPHA_BAND_RAD)
        hi = min(math.radians(aircraft.alpha_range.max_deg), self.alpha0_rad + _ALPHA_BAND_RAD)
        self.alpha_limits_rad = (lo, hi)
        grid = np.linspace(lo, hi, 41)
        rows = [self._flatten(LateralDynamics.from_condition(
            aircraft.at(float(a), variant).replace(V=self.V))) for a in grid]
        self._n_terms = len(LateralDynamics.from_condition(self.trim).Yb)
        self._coef = np.polynomial.polynomial.polyfit(grid - self.alpha0_rad, np.array(rows),
                                                      _ALPHA_DEGREE)

    @staticmethod
    def _flatten(d: LateralDynamics) -> FloatArray:
        return np.concatenate([d.Yb, d.Lb, d.Nb, [d.Yp, d.Yr, d.Lp, d.Lr, d.Np, d.Nr],
                               np.ravel(d.B)])

    def lateral_at(self, alpha_rad: float, V: float | None = None) -> dict[str, Any]:
        """The lateral coefficients the equations use (as
        :class:`~hp115id.dynamics.LateralDynamics` names them; frozen at the trim when
        ``aerodynamic_coupling`` is off) at ``alpha_rad`` and speed ``V`` (default the trimmed
        speed): the sideslip and control columns scale as ``V^2`` (moments) and ``V`` (side
        force, as ``rho S V / m``), the rate columns as ``V``; ``Yp - alpha`` and ``Yr + 1``
        do not depend on V."""
        Yb, Lb, Nb, rates, B = self._coefficients(alpha_rad, self.V if V is None else V)
        out: dict[str, Any] = {"Yb": np.array(Yb), "Lb": np.array(Lb), "Nb": np.array(Nb),
                               "B": np.array(B).reshape(3, 2)}
        out.update(zip(("Yp", "Yr", "Lp", "Lr", "Np", "Nr"), rates, strict=True))
        return out

    def initial_state(self, beta0_rad: float = 0.0) -> FloatArray:
        """Trimmed level flight (wings level, ``theta = alpha_0``) with a sideslip."""
        half = self.alpha0_rad / 2
        return np.array([beta0_rad, 0.0, 0.0, self.V, self.alpha0_rad, 0.0,
                         math.cos(half), 0.0, math.sin(half), 0.0])

    def drag_coefficient(self, alpha_rad: float) -> float:
        """``C_D = CD0 + C_L tan(alpha)``."""
        return (self.longitudinal.CD0
                + self._lift_scale * self._lift.CL(alpha_rad) * math.tan(alpha_rad))

    def _coefficients(self, alpha: float, V: float) -> tuple[list[float], ...]:
        """The lateral coefficients as plain floats (the right-hand side's fast path, and the
        one place they are scaled): the beta columns (Yb, Lb, Nb) per odd power, the rates
        (Yp, Yr, Lp, Lr, Np, Nr) and B by rows."""
        if self.longitudinal.aerodynamic_coupling:
            lo, hi = self.alpha_limits_rad
            if not lo <= alpha <= hi:
                raise self._outside_alpha(alpha)
            d = alpha - self.alpha0_rad
            acc = self._coef[-1]
            for row in self._coef[-2::-1]:   # Horner in alpha - alpha0
                acc = acc * d + row
            v, ratio = acc.tolist(), V / self.V
        else:
            v, ratio = self._trim_row, 1.0
        k, r2 = self._n_terms, ratio * ratio
        Yp, Yr, Lp, Lr, Np, Nr = v[3 * k:3 * k + 6]
        B = v[3 * k + 6:]
        return ([ratio * c for c in v[:k]], [r2 * c for c in v[k:2 * k]],
                [r2 * c for c in v[2 * k:3 * k]],
                [Yp, Yr, ratio * Lp, ratio * Lr, ratio * Np, ratio * Nr],
                [ratio * B[0], ratio * B[1], r2 * B[2], r2 * B[3], r2 * B[4], r2 * B[5]])

    def rhs(self, t: float, x: FloatArray, u: Sequence[float] = (0.0, 0.0)) -> FloatArray:
        """Time derivative of the state (:data:`COUPLED_STATES`)."""
        beta, p, r, V, alpha, q, e0, e1, e2, e3 = x.tolist()
        Yb, Lb, Nb, (Yp, Yr, Lp, Lr, Np, Nr), B = self._coefficients(alpha, V)
        da, dr = u
        inv = 1.0 / math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        f0, f1, f2, f3 = e0 * inv, e1 * inv, e2 * inv, e3 * inv
        # the unit vector down in body axes: the third column of the earth-to-body rotation
        dx, dy = 2 * (f1 * f3 - f0 * f2), 2 * (f2 * f3 + f0 * f1)
        dz = f0 * f0 - f1 * f1 - f2 * f2 + f3 * f3
        g = self.g
        sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
        beta_dot = (_odd(Yb, beta) + Yp * p + Yr * r + B[0] * da + B[1] * dr
                    + g / V * (-dx * ca * sb + dy * cb - dz * sa * sb))
        gyro = 1.0 if self.longitudinal.inertial_coupling else 0.0
        roll = gyro * ((self.Iy - self.Iz) * q * r + self.Ixz * p * q)
        yaw = gyro * ((self.Ix - self.Iy) * p * q - self.Ixz * q * r)
        k11, k12, k21, k22 = self._inertia_inv
        p_dot = (_odd(Lb, beta) + Lp * p + Lr * r + B[2] * da + B[3] * dr
                 + k11 * roll + k12 * yaw)
        r_dot = (_odd(Nb, beta) + Np * p + Nr * r + B[4] * da + B[5] * dr
                 + k21 * roll + k22 * yaw)
        # forces per unit weight: lift and drag at (alpha, V); thrust = the trim drag
        per_weight = (V / self.V) ** 2 / (self._lift_scale * self._CL0)
        lift = self._lift_scale * self._lift.CL(alpha) * per_weight
        drag = self.drag_coefficient(alpha) * per_weight - self._thrust
        V_dot = g * (dx * ca * cb + dy * sb + dz * sa * cb - drag)
        alpha_dot = q - math.tan(beta) * (p * ca + r * sa) + g / (V * cb) * (dz * ca - dx * sa
                                                                             - lift)
        q_dot = (self.M_alpha * (alpha - self.alpha0_rad) + self.M_q * q
                 + gyro * ((self.Iz - self.Ix) * p * r + self.Ixz * (r * r - p * p)) / self.Iy)
        norm = 1.0 - (e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)   # pulls |e| back to 1
        return np.array([
            beta_dot, p_dot, r_dot, V_dot, alpha_dot, q_dot,
            0.5 * (-e1 * p - e2 * q - e3 * r) + norm * e0,
            0.5 * (e0 * p + e2 * r - e3 * q) + norm * e1,
            0.5 * (e0 * q + e3 * p - e1 * r) + norm * e2,
            0.5 * (e0 * r + e1 * q - e2 * p) + norm * e3])

    def side_acceleration(self, x: FloatArray, u: Sequence[float]) -> float:
        """Lateral specific force (m/s^2): the side force of Eq. (1a) at the state's alpha
        and speed."""
        beta, p, r, V, alpha = (float(v) for v in x[:5])
        Yb, _, _, (Yp, Yr, *_), B = self._coefficients(alpha, V)
        return (_odd(Yb, beta) + (Yp - alpha) * p + (Yr + 1.0) * r + B[0] * u[0]
                + B[1] * u[1]) * V

    def as_model(self, substeps: int = SUBSTEPS) -> Model:
        """These equations as an :class:`hp115id.Model` (compiled to machine code, integrated
        by RK4 with ``substeps`` steps per sample): the same operations as :meth:`rhs`, its
        numbers as the model's constants, the inputs ``da`` and ``dr``, the states as outputs
        (``beta`` as ``beta_out``...). :meth:`rhs` stays the reference (tested equal to the
        model's right-hand side to rounding); the model flies long runs in milliseconds where
        an adaptive integrator calling :meth:`rhs` takes seconds."""
        from hp115id.model import Model

        lon = self.longitudinal
        k = self._n_terms
        constants: dict[str, float | str] = {}
        define: dict[str, float | str] = {}
        if lon.aerodynamic_coupling:   # the table in alpha - alpha0 (Horner), scaled by V
            define["d"] = f"alpha - {self.alpha0_rad!r}"
            for j, column in enumerate(self._coef.T):
                define[f"v{j}"] = _horner_expression(column.tolist(), "d")
            define["ratio"] = f"V/{self.V!r}"
        else:
            constants.update({f"v{j}": c for j, c in enumerate(self._trim_row)})
            constants["ratio"] = 1.0
        define["r2"] = "ratio*ratio"
        for i in range(k):
            define.update({f"Yb{i}": f"ratio*v{i}", f"Lb{i}": f"r2*v{k + i}",
                           f"Nb{i}": f"r2*v{2 * k + i}"})
        b = 3 * k
        define.update({"Yp": f"v{b}", "Yr": f"v{b + 1}", "Lp": f"ratio*v{b + 2}",
                       "Lr": f"ratio*v{b + 3}", "Np": f"ratio*v{b + 4}",
                       "Nr": f"ratio*v{b + 5}", "B0": f"ratio*v{b + 6}",
                       "B1": f"ratio*v{b + 7}", **{f"B{i}": f"r2*v{b + 6 + i}"
                                                   for i in range(2, 6)}})
        k11, k12, k21, k22 = self._inertia_inv
        constants.update({
            "gravity": self.g, "Ix": self.Ix, "Iy": self.Iy, "Iz": self.Iz, "Ixz": self.Ixz,
            "k11": k11, "k12": k12, "k21": k21, "k22": k22,
            "gyro": 1.0 if lon.inertial_coupling else 0.0, "Malpha": self.M_alpha,
            "Mq": self.M_q, "alpha0": self.alpha0_rad, "V0": self.V,
            "lift_scale": self._lift_scale, "CL0": self._CL0, "CD0": lon.CD0,
            "thrust": self._thrust})
        define.update(_KINEMATICS)
        define["CL"], lift_constants = self._lift_expression()
        constants.update(lift_constants)
        define.update(_FORCES)
        equations = {state: equation.format(
            Yb=_odd_expression([f"Yb{i}" for i in range(k)], "beta"),
            Lb=_odd_expression([f"Lb{i}" for i in range(k)], "beta"),
            Nb=_odd_expression([f"Nb{i}" for i in range(k)], "beta"))
            for state, equation in _EQUATIONS.items()}
        return Model(COUPLED_STATES, ("da", "dr"), {f"{s}_out": s for s in COUPLED_STATES},
                     equations, constants=constants, define=define, substeps=substeps,
                     name="coupled equations")

    def _lift_expression(self) -> tuple[str, dict[str, float]]:
        """C_L(alpha) as :meth:`hp115id.aircraft.LiftCurve.CL` computes it, and the
        constants it names."""
        if self._lift.model == "polynomial":
            return _horner_expression(list(self._lift.coefficients), "alpha"), {}
        return "Kp*sa*ca*ca + Kv*sa*sa*ca", {"Kp": self._lift.Kp, "Kv": self._lift.Kv}

    def fly(self, duration_s: float, dt_s: float, beta0_rad: float = 0.0,
            substeps: int = SUBSTEPS) -> pd.DataFrame:
        """The motion without inputs from :meth:`initial_state` (``beta0_rad``), flown by
        :meth:`as_model`: ``time`` and the states (:data:`COUPLED_STATES`) every ``dt_s``.

        Raises
        ------
        ParameterError
            Where alpha leaves the range the lateral coefficients are tabulated over (at a
            sample: :meth:`rhs` checks every evaluation).
        """
        t = time_grid(duration_s, dt_s)
        columns = {"time": t, "da": np.zeros_like(t), "dr": np.zeros_like(t),
                   **{f"{s}_out": np.zeros_like(t) for s in COUPLED_STATES}}
        model = self.as_model(substeps)
        flown = model.simulate(None, pd.DataFrame(columns),
                               x0=dict(zip(COUPLED_STATES,
                                           self.initial_state(beta0_rad).tolist(),
                                           strict=True))).frame
        frame = pd.DataFrame({"time": t, **{s: flown[f"state_{s}"].to_numpy()
                                            for s in COUPLED_STATES}})
        if self.longitudinal.aerodynamic_coupling:
            self._check_alpha(frame["alpha"].to_numpy())
        return frame

    def _check_alpha(self, alpha: FloatArray) -> None:
        """:meth:`_outside_alpha` for the first sample of ``alpha`` outside the table."""
        lo, hi = self.alpha_limits_rad
        outside = (alpha < lo) | (alpha > hi)
        if np.any(outside):
            raise self._outside_alpha(float(alpha[outside][0]))

    def _outside_alpha(self, alpha: float) -> ParameterError:
        """The error for an alpha outside the range the lateral coefficients are tabulated
        over (:meth:`rhs` at an evaluation, :meth:`fly` at a sample)."""
        lo, hi = self.alpha_limits_rad
        return ParameterError(f"alpha left the model's range in the coupled motion: "
                              f"{math.degrees(alpha):.2f} deg outside "
                              f"[{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg")

    def describe(self) -> dict[str, float | str]:
        """The numbers the coupled equations add (JSON-ready)."""
        return {"equations": "coupled", **asdict(self.longitudinal), "Iy_kgm2_used": self.Iy,
                "M_alpha_per_s2": self.M_alpha, "M_q_per_s": self.M_q,
                "Z_alpha_per_s": self.Z_alpha, "V_mps": self.V}


def _odd(coefficients: list[float], x: float) -> float:
    """``c0 x + c1 x^3 + ...`` on floats (:func:`hp115id.dynamics.odd_polynomial` on numpy
    arrays costs more than the whole right-hand side here)."""
    x2, acc = x * x, 0.0
    for c in reversed(coefficients):
        acc = acc * x2 + c
    return acc * x


def _horner_expression(coefficients: list[float], x: str) -> str:
    """``c0 + c1 x + ...`` as an expression, in Horner's order (as :meth:`_coefficients` and
    :func:`hp115id.aircraft.eval_alpha_polynomial` evaluate it)."""
    expression = repr(float(coefficients[-1]))
    for c in coefficients[-2::-1]:
        expression = f"({expression})*{x} + {float(c)!r}"
    return expression


def _odd_expression(names: list[str], x: str) -> str:
    """:func:`_odd` as an expression of the named coefficients (``x2`` the square of x)."""
    expression = names[-1]
    for c in names[-2::-1]:
        expression = f"({expression})*{x}2 + {c}"
    return f"({expression})*{x}"


#: :meth:`CoupledDynamics.rhs`'s kinematics, as defines of :meth:`CoupledDynamics.as_model`.
_KINEMATICS = {
    "norm2": "e0*e0 + e1*e1 + e2*e2 + e3*e3", "inv": "1/sqrt(norm2)",
    "f0": "e0*inv", "f1": "e1*inv", "f2": "e2*inv", "f3": "e3*inv",
    "dx": "2*(f1*f3 - f0*f2)", "dy": "2*(f2*f3 + f0*f1)",
    "dz": "f0*f0 - f1*f1 - f2*f2 + f3*f3",
    "sa": "sin(alpha)", "ca": "cos(alpha)", "sb": "sin(beta)", "cb": "cos(beta)",
    "beta2": "beta*beta",
    "roll": "gyro*((Iy - Iz)*q*r + Ixz*p*q)", "yaw": "gyro*((Ix - Iy)*p*q - Ixz*q*r)",
}
#: Its forces per unit weight (``CL`` defined before them).
_FORCES = {
    "per_weight": "(V/V0)**2/(lift_scale*CL0)",
    "lift": "lift_scale*CL*per_weight",
    "drag": "(CD0 + lift_scale*CL*tan(alpha))*per_weight - thrust",
    "unit": "1 - norm2",
}
#: Its state equations ({Yb}, {Lb}, {Nb}: the odd polynomials in beta).
_EQUATIONS = {
    "beta": "{Yb} + Yp*p + Yr*r + B0*da + B1*dr + gravity/V*(-dx*ca*sb + dy*cb - dz*sa*sb)",
    "p": "{Lb} + Lp*p + Lr*r + B2*da + B3*dr + k11*roll + k12*yaw",
    "r": "{Nb} + Np*p + Nr*r + B4*da + B5*dr + k21*roll + k22*yaw",
    "V": "gravity*(dx*ca*cb + dy*sb + dz*sa*cb - drag)",
    "alpha": "q - tan(beta)*(p*ca + r*sa) + gravity/(V*cb)*(dz*ca - dx*sa - lift)",
    "q": "Malpha*(alpha - alpha0) + Mq*q + gyro*((Iz - Ix)*p*r + Ixz*(r*r - p*p))/Iy",
    "e0": "0.5*(-e1*p - e2*q - e3*r) + unit*e0",
    "e1": "0.5*(e0*p + e2*r - e3*q) + unit*e1",
    "e2": "0.5*(e0*q + e3*p - e1*r) + unit*e2",
    "e3": "0.5*(e0*r + e1*q - e2*p) + unit*e3",
}


def euler_angles(e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Bank, pitch and heading (rad) from quaternions ``e`` of shape (4, N)."""
    e = e / np.linalg.norm(e, axis=0)
    e0, e1, e2, e3 = e
    phi = np.arctan2(2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2)
    theta = np.arcsin(np.clip(-2 * (e1 * e3 - e0 * e2), -1.0, 1.0))
    psi = np.unwrap(np.arctan2(2 * (e1 * e2 + e0 * e3), e0**2 + e1**2 - e2**2 - e3**2))
    return phi, theta, psi


def simulate_coupled(
    aircraft: Aircraft,
    alpha_rad: float,
    variant: str = "flight",
    duration_s: float = 60.0,
    dt_s: float = 0.05,
    beta0_rad: float = 0.0,
    aileron: Signal | None = None,
    rudder: Signal | None = None,
    noise_std: dict[str, float] | None = None,
    longitudinal: Longitudinal | None = None,
    seed: int = 0,
    aircraft_path: str | None = None,
    progress: bool = False,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> SimulationResult:
    """Simulate one record of the coupled motion (the same channels as
    :func:`hp115id.simulate.simulate`, plus ``q`` and ``theta``; ``phi``, ``psi`` are the
    Euler bank and heading and ``alpha`` the instantaneous angle of attack).

    Parameters are those of :func:`~hp115id.simulate.simulate`, with ``beta0_rad`` the initial
    sideslip from trimmed level flight, ``longitudinal`` the short period (ours) and
    ``rtol``/``atol`` the integrator's tolerances (:func:`~hp115id.simulate.integrate`).
    """
    t = time_grid(duration_s, dt_s)
    aileron, rudder = aileron or Zero(), rudder or Zero()
    noise_std = checked_noise(noise_std)
    model = CoupledDynamics(aircraft, alpha_rad, variant, longitudinal)

    still = isinstance(aileron, Zero) and isinstance(rudder, Zero)

    def rhs(time: float, x: FloatArray) -> FloatArray:
        if still:  # no inputs: not two signal calls per evaluation (a quarter of its cost)
            return model.rhs(time, x)
        return model.rhs(time, x, (float(aileron(time)), float(rudder(time))))

    states = integrate(rhs, model.initial_state(beta0_rad), t,
                       [*aileron.breakpoints(), *rudder.breakpoints()], rtol=rtol, atol=atol,
                       progress=progress)
    truth = _coupled_frame(model, t, states, aileron(t), rudder(t))
    noise_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])  # as simulate's
    measured = with_measurement_noise(truth, noise_std, noise_rng)
    metadata = {
        "generator": f"hp115id {__version__}", "aircraft": aircraft.name,
        "aircraft_file": aircraft_path, "aircraft_sha256": sha256_of(aircraft_path)
        if aircraft_path else None, "variant": variant, "alpha_deg": math.degrees(alpha_rad),
        "duration_s": duration_s, "dt_s": dt_s, "x0": {"beta": beta0_rad},
        "inputs": {"aileron": aileron.describe(), "rudder": rudder.describe()},
        "turbulence": None, "alpha_schedule": None, "noise_std": noise_std, "seed": seed,
        "units": {c: u for c, u in RECORD_UNITS.items() if c in truth.columns},
        "coupled": model.describe(), "true_parameters": model.trim.to_dict(),
    }
    return SimulationResult(frame=measured, truth=truth, metadata=metadata)


def _coupled_frame(model: CoupledDynamics, t: FloatArray, states: FloatArray, da: FloatArray,
                   dr: FloatArray) -> pd.DataFrame:
    phi, theta, psi = euler_angles(states[6:10])
    ay = np.array([model.side_acceleration(states[:, k], (da[k], dr[k]))
                   for k in range(len(t))])
    return pd.DataFrame({"time": t, "beta": states[0], "p": states[1], "r": states[2],
                         "phi": phi, "psi": psi, "ay": ay, "da": da, "dr": dr,
                         "alpha": states[4], "V": states[3],
                         "v_gust": np.zeros_like(t), "q": states[5], "theta": theta})
