"""Aircraft description: inertias, geometry, lift curve and derivative polynomials in alpha.

An aircraft lives in a TOML file (``data/raw/hp115/aircraft.toml`` is the HP 115). It is read
into :class:`Aircraft` (validated with pydantic) and evaluated at one trimmed angle of attack and
one *variant* into a :class:`FlightCondition`, which holds plain numbers in SI units and the
paper's normalisation and is what the dynamics, the simulator and the CLI consume.

Conventions (the seed paper's, see ``README.md``)
-------------------------------------------------
- ``C_l, C_n`` = moment / (rho V^2 S s); ``y = C_Y / 2``; rates non-dimensional as ``p s / V``.
  With ``b = 2 s`` these ``C_l, C_n`` equal the standard coefficients and ``p s/V = p b/2V``.
- Sideslip polynomials are odd in beta (rad): ``n(beta) = n1 beta + n3 beta^3 + ...``; each
  coefficient is itself a polynomial in alpha (rad), ascending powers.
- Level trimmed flight: ``V(alpha) = sqrt(2 m g / (rho S C_L(alpha)))``, pitch attitude
  ``theta = alpha``; ``g1 = g cos(theta)``, ``g2 = -g sin(theta)`` are the numbers that multiply
  ``phi`` and ``psi`` in Eq. (1a) as printed (``... - g1 phi + g2 psi`` on its left side).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, field_validator, model_validator

from hp115id.config_files import StrictModel
from hp115id.errors import ModelError, ParameterError

AlphaPolynomial = list[float]
"""Ascending coefficients of a polynomial in alpha (rad): ``[c0, c1, c2]`` = c0 + c1 a + c2 a^2."""

ROTARY_NAMES = ("yp", "yr", "lp", "lr", "np", "nr")
CONTROL_NAMES = ("y_da", "y_dr", "l_da", "l_dr", "n_da", "n_dr")
SIDESLIP_KEYS = ("y", "l", "n")
#: other names of the linear sideslip derivatives
DERIVATIVE_ALIASES = {"yv": "y1", "lv": "l1", "nv": "n1", "y_v": "y1", "l_v": "l1", "n_v": "n1"}


def sideslip_name(key: str, k: int) -> str:
    """The name of entry ``k`` of the odd polynomial ``key`` (``y``, ``l``, ``n``): the
    coefficient of beta^(2k+1), so ``sideslip_name("n", 1) == "n3"``."""
    return f"{key}{2 * k + 1}"


def sideslip_entry(name: str) -> tuple[str, int] | None:
    """``"n3"`` -> ``("n", 1)`` (polynomial and entry); ``None`` for any other name. The one
    place the parameter names of the sideslip polynomials meet their array entries."""
    name = DERIVATIVE_ALIASES.get(name, name)
    key, power = name[:1], name[1:]
    if key in SIDESLIP_KEYS and power.isdigit() and int(power) % 2 == 1:
        return key, (int(power) - 1) // 2
    return None


def scaled_copies(factors: Mapping[str, Any]) -> int:
    """How many copies :meth:`Aircraft.at_many_scaled` makes with ``factors`` (name -> one
    factor per copy; none: one); factors of different lengths are an error naming them."""
    lengths = {name: len(np.atleast_1d(f)) for name, f in factors.items()}
    if len(set(lengths.values())) > 1:
        raise ParameterError(f"scaling factors need one value per copy each; got {lengths}")
    return next(iter(lengths.values()), 1)


def eval_alpha_polynomial(coefficients: AlphaPolynomial, alpha_rad: float) -> float:
    """Evaluate ascending coefficients at ``alpha_rad``."""
    value = 0.0
    for c in reversed(coefficients):
        value = value * alpha_rad + c
    return value


class _Strict(StrictModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Inertia(_Strict):
    """Mass properties about geometric body axes (the paper's Table 1)."""

    mass_kg: float = Field(gt=0)
    Ix_kgm2: float = Field(gt=0)
    Iz_kgm2: float = Field(gt=0)
    Ixz_kgm2: float

    @model_validator(mode="after")
    def _positive_definite(self) -> Inertia:
        if abs(self.Ixz_kgm2) >= math.sqrt(self.Ix_kgm2) * math.sqrt(self.Iz_kgm2):
            raise ValueError(f"the inertia matrix is not positive definite: |Ixz| = "
                             f"{abs(self.Ixz_kgm2):g} >= sqrt(Ix Iz) = "
                             f"{math.sqrt(self.Ix_kgm2) * math.sqrt(self.Iz_kgm2):g} kg m^2")
        return self


class Geometry(_Strict):
    """Reference area and semispan."""

    S_m2: float = Field(gt=0)
    s_m: float = Field(gt=0, description="semispan")


class Atmosphere(_Strict):
    """Air density and gravity."""

    rho_kgm3: float = Field(gt=0)
    g_mps2: float = Field(default=9.80665, gt=0)


class LiftCurve(_Strict):
    """C_L(alpha): Polhamus leading-edge-suction analogy, ``Kp sin a cos^2 a + Kv sin^2 a cos a``,
    or a polynomial in alpha (``model = "polynomial"``, ``coefficients``)."""

    model: Literal["polhamus", "polynomial"] = "polhamus"
    Kp: float = 0.0
    Kv: float = 0.0
    coefficients: AlphaPolynomial = Field(default_factory=list)

    def CL(self, alpha_rad: float) -> float:
        """Lift coefficient (standard, lift / (1/2 rho V^2 S))."""
        if self.model == "polynomial":
            return eval_alpha_polynomial(self.coefficients, alpha_rad)
        sa, ca = math.sin(alpha_rad), math.cos(alpha_rad)
        return self.Kp * sa * ca * ca + self.Kv * sa * sa * ca


class AlphaRange(_Strict):
    """Range of trimmed alpha (deg) over which the polynomials are valid."""

    min_deg: float
    max_deg: float


class SideslipPolynomials(_Strict):
    """Odd polynomials in beta: entry k is the coefficient of beta^(2k+1), a polynomial in alpha.

    ``y`` is half the side-force coefficient (paper normalisation); ``l`` and ``n`` the rolling
    and yawing moments.
    """

    y: list[AlphaPolynomial]
    l: list[AlphaPolynomial]  # noqa: E741 - the paper's name
    n: list[AlphaPolynomial]

    @field_validator("y", "l", "n")
    @classmethod
    def _not_empty(cls, value: list[AlphaPolynomial]) -> list[AlphaPolynomial]:
        if not value or not all(value):
            raise ValueError("needs at least the linear term, each a non-empty list")
        return value


class Variant(_Strict):
    """A named modification of the model (the paper's simulator used 1/2 y(beta); its tunnel
    model also had larger lift and rolling moment due to sideslip): factors on the side force,
    rolling moment and yawing moment due to sideslip at every alpha."""

    description: str = ""
    side_force_scale: float = 1.0
    rolling_moment_scale: float = 1.0
    lift_scale: float = 1.0   # on C_L(alpha): a larger lift trims at a lower speed
    yawing_moment_scale: float = 1.0


class Aircraft(_Strict):
    """A validated aircraft description, as read from TOML."""

    name: str
    inertia: Inertia
    geometry: Geometry
    atmosphere: Atmosphere
    lift: LiftCurve
    alpha_range: AlphaRange
    rotary: dict[str, AlphaPolynomial]
    sideslip: SideslipPolynomials
    controls: dict[str, AlphaPolynomial] = Field(default_factory=dict)
    variants: dict[str, Variant] = Field(default_factory=lambda: {"flight": Variant()})
    notes: dict[str, str] = Field(default_factory=dict)

    @field_validator("rotary")
    @classmethod
    def _rotary_names(cls, value: dict[str, AlphaPolynomial]) -> dict[str, AlphaPolynomial]:
        missing = [k for k in ROTARY_NAMES if k not in value]
        unknown = [k for k in value if k not in ROTARY_NAMES]
        if missing or unknown:
            raise ValueError(f"missing {missing}, unknown {unknown}; expected {list(ROTARY_NAMES)}")
        return value

    @field_validator("controls")
    @classmethod
    def _control_names(cls, value: dict[str, AlphaPolynomial]) -> dict[str, AlphaPolynomial]:
        unknown = [k for k in value if k not in CONTROL_NAMES]
        if unknown:
            raise ValueError(f"unknown {unknown}; expected some of {list(CONTROL_NAMES)}")
        return value

    @classmethod
    def from_toml(cls, path: str | Path) -> Aircraft:
        """Read and validate an aircraft TOML file.

        Raises
        ------
        InputFileError
            The file is missing, not TOML, or a key is missing or of the wrong type (the
            message names the file and the key path).
        """
        from hp115id.config_files import read_toml, validate

        return validate(cls, read_toml(path, "aircraft"), path)

    def to_toml_text(self, header: str = "") -> str:
        """The model as TOML that :meth:`from_toml` reads back to an equal model (``header``:
        comment lines at the top, e.g. where the numbers come from)."""
        from hp115id.config_files import toml_text

        data = self.model_dump(mode="json", exclude_none=True)
        ordered = {"name": data.pop("name")} | data
        return toml_text(ordered, header)

    def scaled(self, factors: dict[str, float]) -> Aircraft:
        """The same aircraft with derivatives multiplied by factors at every alpha.

        Names: sideslip coefficients ``y1, y3, l1, l3, n1, n3, n5, ...`` (``yv, lv, nv`` are
        accepted for ``y1, l1, n1``) and the rotary derivatives ``yp, yr, lp, lr, np, nr``.
        Used by the uncertainty propagation and the parameter sweeps (a relative change
        carried over the whole alpha range).
        """
        rotary = {k: list(v) for k, v in self.rotary.items()}
        side = {k: [list(c) for c in getattr(self.sideslip, k)] for k in SIDESLIP_KEYS}
        for raw, factor in factors.items():
            key, k = self._scaled_entry(raw)
            if k is None:
                rotary[key] = [factor * c for c in rotary[key]]
            else:
                side[key][k] = [factor * c for c in side[key][k]]
        return self.model_copy(update={"rotary": rotary,
                                       "sideslip": SideslipPolynomials(**side)})

    def at_many_scaled(self, alphas_rad: np.ndarray, factors: Mapping[str, np.ndarray],
                       variant: str = "flight") -> FlightCondition:
        """:meth:`at_many` of many :meth:`scaled` copies at once (a Monte Carlo chunk).

        Parameters
        ----------
        alphas_rad : ndarray
            Shape (D, A): the alphas of copy ``d`` in row ``d``.
        factors : mapping
            Derivative name (as :meth:`scaled` takes) -> its factor for every copy, (D,).
        variant : str
            Model variant.

        Returns
        -------
        FlightCondition
            The batch condition over the ``D * A`` entries, copy by copy (``y, l, n`` of
            shape (K, D * A)); the factors multiply the evaluated derivatives, which equals
            :meth:`scaled`'s multiplied coefficients to rounding.
        """
        alphas = np.atleast_2d(np.asarray(alphas_rad, dtype=float))
        if factors and (copies := scaled_copies(factors)) != alphas.shape[0]:
            raise ParameterError(f"{copies} factors per derivative for "
                                 f"{alphas.shape[0]} rows of alphas: one row per copy")
        condition = self.at_many(alphas.ravel(), variant)
        changes: dict[str, np.ndarray] = {k: np.array(getattr(condition, k), dtype=float)
                                          for k in (*SIDESLIP_KEYS, *ROTARY_NAMES)}
        for raw, factor in factors.items():
            key, k = self._scaled_entry(raw)
            per_entry = np.repeat(np.asarray(factor, dtype=float), alphas.shape[1])
            if k is None:
                changes[key] = changes[key] * per_entry
            else:
                changes[key][k] = changes[key][k] * per_entry
        return condition.replace(**changes)

    def _scaled_entry(self, raw: str) -> tuple[str, int | None]:
        """Where :meth:`scaled` applies the factor of ``raw``: ``(rotary name, None)`` or
        ``(sideslip key, entry)``; a name the model does not have is an error naming it."""
        if raw in self.rotary:
            return raw, None
        entry = sideslip_entry(raw)
        if entry is None:
            raise ParameterError(f"unknown derivative {raw!r} (sideslip y1, l1, n1, n3, ...; "
                                 f"rotary {', '.join(ROTARY_NAMES)})")
        key, k = entry
        terms = len(getattr(self.sideslip, key))
        if k >= terms:
            raise ParameterError(f"{raw}: the model's {key}(beta) has no beta^{2 * k + 1} "
                                 f"term (it has {2 * terms - 1} as highest)")
        return key, k

    def check_alpha(self, alpha_rad: float) -> None:
        """Raise :class:`ModelError` if ``alpha_rad`` is outside the model's range."""
        alpha_deg = math.degrees(alpha_rad)
        lo, hi = self.alpha_range.min_deg, self.alpha_range.max_deg
        if not (math.isfinite(alpha_deg) and lo <= alpha_deg <= hi):
            raise ModelError(
                f"alpha = {alpha_deg:g} deg is outside the model's range [{lo:g}, {hi:g}] deg"
            )

    def variant(self, name: str) -> Variant:
        """Return the named variant or raise :class:`ParameterError` listing the known ones."""
        try:
            return self.variants[name]
        except KeyError:
            known = ", ".join(sorted(self.variants))
            raise ParameterError(f"unknown variant {name!r}; this model has: {known}") from None

    def trim_speed(self, alpha_rad: float, variant: str = "flight") -> float:
        """Level-flight speed (m/s) at ``alpha_rad``: lift (the variant's ``lift_scale``
        times the lift curve) equals weight."""
        CL = self.variant(variant).lift_scale * self.lift.CL(alpha_rad)
        if CL <= 0:
            raise ModelError(f"C_L({math.degrees(alpha_rad):g} deg) = {CL:g} <= 0: no level trim")
        weight = self.inertia.mass_kg * self.atmosphere.g_mps2
        return math.sqrt(2 * weight / (self.atmosphere.rho_kgm3 * self.geometry.S_m2 * CL))

    def at(self, alpha_rad: float | None = None, variant: str = "flight", *,
           alpha_deg: float | None = None) -> FlightCondition:
        """Evaluate every polynomial at one trimmed alpha for one variant.

        Parameters
        ----------
        alpha_rad : float, optional
            Trimmed angle of attack (rad).
        variant : str
            Model variant (``"flight"``, ``"simulator"``, or one the model file defines).
        alpha_deg : float, optional
            The same angle in degrees (keyword only); give exactly one of the two.

        Returns
        -------
        FlightCondition
            The model's numbers at that condition; ``.modes()`` and ``.quartic()`` on it.
        """
        alpha_rad = _one_alpha(alpha_rad, alpha_deg)
        self.check_alpha(alpha_rad)
        var = self.variant(variant)
        theta = alpha_rad
        g = self.atmosphere.g_mps2

        def odd(coeffs: list[AlphaPolynomial], scale: float = 1.0) -> np.ndarray:
            return np.array([scale * eval_alpha_polynomial(c, alpha_rad) for c in coeffs])

        rot = {k: eval_alpha_polynomial(self.rotary[k], alpha_rad) for k in ROTARY_NAMES}
        ctl = {k: eval_alpha_polynomial(self.controls.get(k, [0.0]), alpha_rad)
               for k in CONTROL_NAMES}
        return _finite(FlightCondition(
            alpha_rad=alpha_rad,
            variant=variant,
            V=self.trim_speed(alpha_rad, variant),
            rho=self.atmosphere.rho_kgm3,
            m=self.inertia.mass_kg,
            Ix=self.inertia.Ix_kgm2,
            Iz=self.inertia.Iz_kgm2,
            Ixz=self.inertia.Ixz_kgm2,
            S=self.geometry.S_m2,
            s=self.geometry.s_m,
            g1=g * math.cos(theta),
            g2=-g * math.sin(theta),
            y=odd(self.sideslip.y, var.side_force_scale),
            l=odd(self.sideslip.l, var.rolling_moment_scale),
            n=odd(self.sideslip.n, var.yawing_moment_scale),
            yp=rot["yp"], yr=rot["yr"], lp=rot["lp"], lr=rot["lr"], np=rot["np"], nr=rot["nr"],
            controls=ctl,
        ))


    def at_many(self, alphas_rad: np.ndarray, variant: str = "flight") -> FlightCondition:
        """A *batch* condition: every scalar field an array over ``alphas_rad`` and ``y, l, n``
        of shape (K, M). For vectorised coefficients (``LateralDynamics.quartic``) over many
        alphas; controls are left out."""
        alphas = np.asarray(alphas_rad, dtype=float)
        for a in (alphas.min(), alphas.max()):
            self.check_alpha(float(a))
        var = self.variant(variant)
        g = self.atmosphere.g_mps2
        CL = var.lift_scale * np.array([self.lift.CL(float(a)) for a in alphas])
        if np.any(CL <= 0):
            raise ModelError("C_L <= 0 in the alpha range: no level trim")
        weight = self.inertia.mass_kg * g
        V = np.sqrt(2 * weight / (self.atmosphere.rho_kgm3 * self.geometry.S_m2 * CL))

        def poly(c: AlphaPolynomial) -> np.ndarray:
            return np.polynomial.polynomial.polyval(alphas, c)

        def odd(rows: list[AlphaPolynomial], scale: float = 1.0) -> np.ndarray:
            return np.array([scale * poly(c) for c in rows])

        ones = np.ones_like(alphas)
        batch: dict[str, Any] = {
            "alpha_rad": alphas, "variant": variant, "V": V, "rho": self.atmosphere.rho_kgm3,
            "m": self.inertia.mass_kg, "Ix": self.inertia.Ix_kgm2, "Iz": self.inertia.Iz_kgm2,
            "Ixz": self.inertia.Ixz_kgm2, "S": self.geometry.S_m2, "s": self.geometry.s_m,
            "g1": g * np.cos(alphas), "g2": -g * np.sin(alphas),
            "y": odd(self.sideslip.y, var.side_force_scale),
            "l": odd(self.sideslip.l, var.rolling_moment_scale),
            "n": odd(self.sideslip.n, var.yawing_moment_scale),
        }
        batch.update({k: poly(self.rotary[k]) * ones for k in ROTARY_NAMES})
        return FlightCondition(**batch)


@dataclass(frozen=True)
class DimensionalFactors:
    """The paper's coefficients to the dimensional equations, written once (arrays for a
    batch condition).

    Attributes
    ----------
    side : float
        ``rho S V / m`` (1/s per unit y): Eq. (1a) is ``beta' = side * y(beta) + ...``.
    roll, yaw : float
        ``rho S V^2 s / Ix`` and ``... / Iz`` (1/s^2 per unit C_l, C_n).
    rate : float
        ``s / V`` (s): a rate's non-dimensional form is ``p * rate``.
    ex, ez : float
        ``-Ixz / Ix`` and ``-Ixz / Iz``: the inertia coupling of roll and yaw.
    """

    side: Any
    roll: Any
    yaw: Any
    rate: Any
    ex: float
    ez: float

    @property
    def det(self) -> float:
        """``1 - ex ez``, the determinant of the decoupling."""
        return 1.0 - self.ex * self.ez


def _finite(fc: FlightCondition) -> FlightCondition:
    """``fc`` when its numbers and its dimensional factors are finite; else a ModelError that
    names the first that is not."""
    f = fc.factors()
    # One sum of the raw numbers first (continuation and Monte Carlo build thousands of
    # conditions); the derivatives by name are looked at only when that sum is not finite.
    total = (fc.V + f.side + f.roll + f.yaw + fc.yp + fc.yr + fc.lp + fc.lr + fc.np + fc.nr
             + float(fc.y.sum()) + float(fc.l.sum()) + float(fc.n.sum())
             + sum(fc.controls.values()))
    if math.isfinite(total):
        return fc
    values = {"V": fc.V, "side factor rho S V / m": f.side, "roll factor": f.roll,
              "yaw factor": f.yaw, **fc.derivatives()}
    for name, value in values.items():
        if not np.all(np.isfinite(value)):
            raise ModelError(f"at alpha = {fc.alpha_deg:g} deg the model's {name} is {value} "
                             "(not finite): check the mass, inertias, area and density")
    return fc


def _one_alpha(alpha_rad: float | None, alpha_deg: float | None) -> float:
    if (alpha_rad is None) == (alpha_deg is None):
        raise ParameterError("give exactly one of alpha_rad and alpha_deg")
    return float(alpha_rad) if alpha_rad is not None else math.radians(float(alpha_deg or 0))


@dataclass(frozen=True)
class FlightCondition:
    """The model's numbers at one trimmed alpha, SI units, paper normalisation.

    Attributes
    ----------
    alpha_rad : float
        Trimmed angle of attack (rad); also the pitch attitude (level flight).
    V, rho, m, Ix, Iz, Ixz, S, s : float
        Speed (m/s), density (kg/m^3), mass (kg), inertias (kg m^2), area (m^2), semispan (m).
    g1, g2 : float
        The coefficients of phi and psi in Eq. (1a) as printed (m/s^2).
    y, l, n : ndarray
        Odd-power coefficients ``[c1, c3, ...]`` of y(beta) = C_Y/2, C_l(beta), C_n(beta).
    yp, yr, lp, lr, np, nr : float
        Rotary derivatives per non-dimensional rate ``p s / V``, ``r s / V``.
    controls : dict
        Control derivatives ``y_da, y_dr, l_da, l_dr, n_da, n_dr`` per rad of deflection.
    """

    alpha_rad: float
    variant: str
    V: float
    rho: float
    m: float
    Ix: float
    Iz: float
    Ixz: float
    S: float
    s: float
    g1: float
    g2: float
    y: np.ndarray
    l: np.ndarray  # noqa: E741 - the paper's name
    n: np.ndarray
    yp: float
    yr: float
    lp: float
    lr: float
    np: float
    nr: float
    controls: dict[str, float] = field(default_factory=dict)

    def replace(self, **changes: Any) -> FlightCondition:
        """Return a copy with some values changed (e.g. ``n=np.array([n1, n3])``)."""
        values = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for key in changes:
            if key not in values:
                raise ParameterError(f"FlightCondition has no parameter {key!r}")
        values.update(changes)
        for key in ("y", "l", "n"):
            values[key] = np.atleast_1d(np.asarray(values[key], dtype=float))
        return FlightCondition(**values)

    @property
    def alpha_deg(self) -> float:
        """Trimmed angle of attack (deg)."""
        return math.degrees(self.alpha_rad)

    def factors(self) -> DimensionalFactors:
        """The factors that turn the paper's coefficients into Eqs. (1a)-(1c)."""
        return DimensionalFactors(
            side=self.rho * self.S * self.V / self.m,
            roll=self.rho * self.S * self.V**2 * self.s / self.Ix,
            yaw=self.rho * self.S * self.V**2 * self.s / self.Iz,
            rate=self.s / self.V, ex=-self.Ixz / self.Ix, ez=-self.Ixz / self.Iz)

    def derivatives(self) -> dict[str, float]:
        """Every derivative by its name: ``y1, y3, ..., l1, ..., n1, n3, ...`` (the sideslip
        polynomials), ``yp, yr, lp, lr, np, nr`` and the control derivatives."""
        out = {sideslip_name(key, k): float(value) for key in SIDESLIP_KEYS
               for k, value in enumerate(getattr(self, key))}
        out.update({name: float(getattr(self, name)) for name in ROTARY_NAMES})
        out.update({name: float(v) for name, v in self.controls.items()})
        return out

    def with_derivatives(self, values: dict[str, float]) -> FlightCondition:
        """A copy with derivatives replaced by name (``{"n1": 0.02, "n3": 0.8}``); a sideslip
        term beyond the polynomial's degree extends it."""
        changes: dict[str, Any] = {}
        controls = dict(self.controls)
        for name, value in values.items():
            entry = sideslip_entry(name)
            if entry is not None:
                key, k = entry
                coeffs = list(changes.get(key, getattr(self, key)))
                coeffs += [0.0] * (k + 1 - len(coeffs))
                coeffs[k] = float(value)
                changes[key] = coeffs
            elif name in ROTARY_NAMES:
                changes[name] = float(value)
            elif name in CONTROL_NAMES:
                controls[name] = float(value)
            else:
                raise ParameterError(f"unknown derivative {name!r} (sideslip y1, l1, n1, n3, "
                                     f"...; rotary {', '.join(ROTARY_NAMES)}; controls "
                                     f"{', '.join(CONTROL_NAMES)})")
        return self.replace(**changes, controls=controls)

    def dynamics(self) -> Any:
        """The lateral equations (1a)-(1e) at this condition
        (:class:`hp115id.dynamics.LateralDynamics`)."""
        from hp115id.dynamics import LateralDynamics

        return LateralDynamics.from_condition(self)

    def quartic(self) -> Any:
        """Rows ``[a, b, c, d]`` of the fourth-order equation in sideslip (Eq. 2), one row per
        odd power of beta."""
        return np.asarray(self.dynamics().quartic())

    def modes(self) -> Any:
        """The lateral modes (:class:`hp115id.lateral_modes.ModeSet`: Dutch roll, roll, spiral)."""
        from hp115id.lateral_modes import lateral_modes

        return lateral_modes(self.dynamics())

    def __repr__(self) -> str:
        return (f"FlightCondition(alpha_deg={self.alpha_deg:.4g}, variant={self.variant!r}, "
                f"V={self.V:.4g} m/s, n={np.round(self.n, 5).tolist()})")

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (lists for the polynomial coefficients)."""
        out: dict[str, Any] = {}
        for key in self.__dataclass_fields__:
            value = getattr(self, key)
            out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


def bundled_aircraft_path() -> Path:
    """The HP 115 model file shipped inside the package."""
    from importlib import resources

    return Path(str(resources.files("hp115id") / "models" / "hp115.toml"))


def load_aircraft(path: str | Path | None = None) -> Aircraft:
    """The bundled HP 115 (``path=None``) or a model file of your own
    (:func:`hp115id.load_aircraft`)."""
    return Aircraft.from_toml(bundled_aircraft_path() if path is None else path)
