"""Calibration of a model to stated facts: the free coefficients of the sideslip polynomials
(and variant factors) fitted by weighted least squares so that the averaging method reproduces
facts such as "neutral damping at 19 deg", "0.4 Hz", "+-30 deg of bank at 21 deg", each within
its tolerance; then checked on exact orbits, with the parameters' uncertainty and correlation
and which facts conflict with which.

A facts file (TOML)::

    source = "RAE, ... (the seed paper)"
    [[free]]
    name = "n3[0]"            # coefficient of alpha^0 in the polynomial of n3
    low = 0.0
    high = 20.0
    [[fact]]
    name = "bank at 21 deg"
    quantity = "bank_amplitude_deg"
    alpha_deg = 21.0
    variant = "flight"
    value = 30.0
    tolerance = 3.0
    quote = "At alpha ~ 21 deg, with controls fixed, the amplitude is about +-30 deg"
    where = "Flight tests, p. 2"

Coefficient names: ``y1[k]``, ``l1[k]``, ``n1[k]``, ``n3[k]``, ... (the coefficient of
``alpha^k``, alpha in rad, of that sideslip derivative's polynomial), ``scale:n3`` (a factor
on that derivative's whole polynomial: its level at every alpha, its shape kept) and
``variants.NAME.FIELD`` for a variant's factor (``side_force_scale``,
``rolling_moment_scale``, ``yawing_moment_scale``, ``lift_scale``).

Quantities (:data:`QUANTITIES`): the alpha of neutral Dutch-roll damping (deg), the linear
Dutch-roll frequency (Hz), of the stable limit cycle by averaging: its frequency (Hz), the
first-harmonic amplitudes of bank, heading and sideslip (deg) and the yaw-to-roll rate ratio;
and the model's own ``n3 / n1`` at an alpha (the paper's "n3 ~ 20 n1").
A fact about a cycle that does not exist at the parameters tried counts as a value of zero.

Residual of a fact: ``(model - value) / tolerance`` (met when within 1). The covariance of the
free parameters is ``(J^T J)^-1`` of those residuals (the tolerances read as one standard
deviation). A fact the others do not let the fit meet is "in conflict" with each fact whose
removal lets it be met (:func:`conflicts`).
"""

from __future__ import annotations

import math
import re
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field

from hp115id.aircraft import Aircraft, sideslip_entry
from hp115id.config_files import StrictModel
from hp115id.errors import ModelError, ParameterError
from hp115id.modes_over_alpha import dutch_roll_real_parts, first_upward_crossing
from hp115id.results import Result, figure_of

Quantity = Literal["neutral_damping_alpha_deg", "dutch_roll_frequency_hz",
                   "cycle_frequency_hz", "bank_amplitude_deg", "yaw_amplitude_deg",
                   "sideslip_amplitude_deg", "yaw_roll_ratio", "n3_over_n1"]
#: what a fact can state (see the module docstring)
QUANTITIES: tuple[str, ...] = typing.get_args(Quantity)
_COEFFICIENT = re.compile(r"^([yln]\d+)\[(\d+)\]$")
VARIANT_FIELDS = ("side_force_scale", "rolling_moment_scale", "yawing_moment_scale", "lift_scale")


class Fact(StrictModel):
    """One stated fact with its tolerance and where the paper states it."""

    name: str
    quantity: Quantity
    alpha_deg: float | None = None
    variant: str = "flight"
    value: float
    tolerance: float = Field(gt=0)
    quote: str = ""
    where: str = ""


class FreeCoefficient(StrictModel):
    """A coefficient the calibration may change, with its bounds."""

    name: str
    low: float = -math.inf
    high: float = math.inf


class FactsFile(StrictModel):
    """A facts file: the facts, the free coefficients, where the facts come from."""

    source: str = ""
    fact: list[Fact] = Field(min_length=1)
    free: list[FreeCoefficient] = Field(min_length=1)

    @classmethod
    def read(cls, path: str | Path) -> FactsFile:
        """Read and validate a facts file (errors name the file and key)."""
        from hp115id.config_files import read_toml, validate

        facts = validate(cls, read_toml(path, "facts"), path)
        for f in facts.fact:
            if f.quantity != "neutral_damping_alpha_deg" and f.alpha_deg is None:
                raise ParameterError(f"{path}: fact {f.name!r}: {f.quantity} needs alpha_deg")
        return facts


# ------------------------------------------------------------------ the model's parameters
def coefficient(aircraft: Aircraft, name: str) -> float:
    """The current value of a free coefficient (see the module docstring); a ``scale:NAME``
    factor is 1 on the model it scales."""
    if name.startswith("scale:"):
        _scaled_place(aircraft, name)
        return 1.0
    if name.startswith("variants."):
        variant, attr = _variant_field(aircraft, name)
        return float(getattr(aircraft.variants[variant], attr))
    key, row, power = _coefficient_place(aircraft, name)
    poly = getattr(aircraft.sideslip, key)[row]
    return float(poly[power]) if power < len(poly) else 0.0


def with_coefficients(aircraft: Aircraft, values: dict[str, float]) -> Aircraft:
    """The model with free coefficients set (polynomials padded with zeros as needed)."""
    side = {k: [list(c) for c in getattr(aircraft.sideslip, k)] for k in ("y", "l", "n")}
    variants = {k: v.model_copy() for k, v in aircraft.variants.items()}
    for name, value in values.items():
        if name.startswith("scale:"):
            key, row = _scaled_place(aircraft, name)
            side[key][row] = [float(value) * c for c in side[key][row]]
            continue
        if name.startswith("variants."):
            variant, attr = _variant_field(aircraft, name)
            variants[variant] = variants[variant].model_copy(update={attr: float(value)})
            continue
        key, row, power = _coefficient_place(aircraft, name)
        poly = side[key][row]
        poly.extend([0.0] * (power + 1 - len(poly)))
        poly[power] = float(value)
    sideslip = aircraft.sideslip.model_copy(update=side)
    return aircraft.model_copy(update={"sideslip": sideslip, "variants": variants})


def _coefficient_place(aircraft: Aircraft, name: str) -> tuple[str, int, int]:
    match = _COEFFICIENT.match(name)
    entry = sideslip_entry(match.group(1)) if match else None
    if match is None or entry is None:
        raise ParameterError(f"free coefficient {name!r}: write DERIVATIVE[k] (n3[0], l1[1]: "
                             "the coefficient of alpha^k) or variants.NAME.FIELD")
    key, row = entry
    if row >= len(getattr(aircraft.sideslip, key)):
        raise ParameterError(f"free coefficient {name!r}: the model's {key}(beta) has no "
                             f"beta^{2 * row + 1} term")
    return key, row, int(match.group(2))


def _scaled_place(aircraft: Aircraft, name: str) -> tuple[str, int]:
    entry = sideslip_entry(name.removeprefix("scale:"))
    if entry is None or entry[1] >= len(getattr(aircraft.sideslip, entry[0])):
        raise ParameterError(f"free coefficient {name!r}: write scale:DERIVATIVE with a "
                             "sideslip derivative of the model (scale:n3)")
    return entry


def _variant_field(aircraft: Aircraft, name: str) -> tuple[str, str]:
    parts = name.split(".")
    if len(parts) != 3 or parts[1] not in aircraft.variants or parts[2] not in VARIANT_FIELDS:
        raise ParameterError(f"free coefficient {name!r}: write variants.NAME.FIELD with a "
                             f"variant of the model ({', '.join(aircraft.variants)}) and FIELD "
                             f"one of {', '.join(VARIANT_FIELDS)}")
    return parts[1], parts[2]


# ------------------------------------------------------------------ the facts' values
def neutral_damping_alpha_deg(aircraft: Aircraft, variant: str) -> float:
    """The alpha (deg) where the Dutch roll's real part first crosses zero from below (on a
    grid of 16 over the model's alpha range, its real parts in one batched eigenvalue
    computation, then Brent's method to 1e-9 deg on the modes one alpha at a time, about 8
    evaluations where bisection took 30); NaN when it does not cross."""
    from scipy.optimize import brentq

    lo, hi = aircraft.alpha_range.min_deg, aircraft.alpha_range.max_deg

    def real_part(a: float) -> float:
        return aircraft.at(alpha_deg=a, variant=variant).modes().dutch_roll.eigenvalue.real

    grid = np.linspace(lo, hi, 16)

    def bracket(values: Any) -> tuple[float, float] | None:
        i = first_upward_crossing(grid, np.asarray(values))
        return None if i is None else (float(grid[i]), float(grid[i + 1]))

    found = bracket(dutch_roll_real_parts(aircraft, variant, np.radians(grid)))
    if found is not None and not real_part(found[0]) < 0 <= real_part(found[1]):
        found = bracket([real_part(float(a)) for a in grid])  # the batch rounds otherwise
    if found is None:
        return math.nan
    a0, a1 = found
    return a1 if real_part(a1) == 0 else float(brentq(real_part, a0, a1, xtol=1e-9,
                                                      rtol=1e-14))


def fact_value(aircraft: Aircraft, fact: Fact, method: str = "approx") -> float:
    """The model's value of ``fact``'s quantity (limit cycles by ``method``)."""
    from hp115id.limitcycle.lateral import predict_approx, predict_exact

    if fact.quantity == "neutral_damping_alpha_deg":
        return neutral_damping_alpha_deg(aircraft, fact.variant)
    assert fact.alpha_deg is not None
    if fact.quantity == "n3_over_n1":
        fc = aircraft.at(alpha_deg=fact.alpha_deg, variant=fact.variant)
        return float(fc.n[1] / fc.n[0]) if len(fc.n) > 1 else 0.0
    if fact.quantity == "dutch_roll_frequency_hz":
        return aircraft.at(alpha_deg=fact.alpha_deg, variant=fact.variant).modes() \
            .dutch_roll.frequency_hz
    predict = predict_exact if method == "exact" else predict_approx
    cycle = predict(aircraft.at(alpha_deg=fact.alpha_deg, variant=fact.variant).dynamics()).stable
    if cycle is None:
        return 0.0
    amps = cycle.amplitudes
    return float({"cycle_frequency_hz": cycle.frequency_hz,
                  "bank_amplitude_deg": math.degrees(amps["phi"]),
                  "yaw_amplitude_deg": math.degrees(amps["psi"]),
                  "sideslip_amplitude_deg": math.degrees(amps["beta"]),
                  "yaw_roll_ratio": amps["r"] / amps["p"]}[fact.quantity])


# ------------------------------------------------------------------ the fit
@dataclass(frozen=True, repr=False)
class Calibration(Result):
    """A calibrated model and how it meets each fact.

    Attributes
    ----------
    aircraft : Aircraft
        The calibrated model.
    parameters : dict
        Free coefficient -> ``{"start", "value", "sd", "low", "high"}``.
    correlation : pandas.DataFrame
        Of the free coefficients.
    facts : pandas.DataFrame
        One row per fact: name, quantity, alpha_deg, variant, stated value, tolerance, the
        model's value before and after (averaging) and after on exact orbits, the residual in
        tolerances, whether met, quote and place.
    conflicts : dict
        Fact not met -> the facts whose removal lets it be met.
    """

    aircraft: Aircraft
    parameters: dict[str, dict[str, float]]
    correlation: pd.DataFrame
    facts: pd.DataFrame
    conflicts: dict[str, list[str]] = field(default_factory=dict)
    cost: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: parameters, facts (list of rows), conflicts, cost."""
        return {"parameters": self.parameters,
                "correlation": self.correlation.round(6).to_dict(),
                "facts": self.facts.replace({np.nan: None}).to_dict(orient="records"),
                "conflicts": self.conflicts, "cost": self.cost}

    def to_frame(self) -> pd.DataFrame:
        """The facts table."""
        return self.facts

    def plot(self, ax: Any = None) -> Any:
        """Each fact's residual in tolerances before and after, with the band of +-1."""
        import matplotlib.pyplot as plt

        frame = self.facts
        if ax is None:
            _, ax = plt.subplots(figsize=(7, 0.35 * len(frame) + 1.5))
        y = np.arange(len(frame))
        before = (frame["model_before"] - frame["stated"]) / frame["tolerance"]
        ax.axvspan(-1, 1, color="C2", alpha=0.15, label="within tolerance")
        ax.plot(before, y, "o", mfc="none", color="C7", label="before")
        ax.plot(frame["residual"], y, "o", color="C0", label="calibrated (averaging)")
        ax.set_yticks(y, list(frame["fact"]))
        ax.set_xlabel("(model - stated) / tolerance [-]")
        ax.set_title("Stated facts: residual of the model before and after calibration")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        return figure_of(ax)

    def __repr__(self) -> str:
        met = int(self.facts["met"].sum())
        return (f"Calibration({met} of {len(self.facts)} facts met; "
                + ", ".join(f"{k}={v['value']:.4g}+-{v['sd']:.2g}"
                            for k, v in self.parameters.items()) + ")")


def calibrate(aircraft: Aircraft, facts: FactsFile | Sequence[Fact],
              free: Sequence[FreeCoefficient] | None = None, exact: bool = True,
              find_conflicts: bool = True, method: str = "approx",
              start: dict[str, float] | None = None) -> Calibration:
    """Fit the free coefficients to the facts through the averaging method.

    Parameters
    ----------
    aircraft : Aircraft
        The starting model.
    facts : FactsFile or sequence of Fact
        The facts (and, from a file, the free coefficients).
    free : sequence of FreeCoefficient, optional
        Overrides the file's free coefficients.
    exact : bool
        Also evaluate the calibrated model's cycle facts on exact orbits.
    find_conflicts : bool
        When facts are not met, refit without each fact in turn to find which conflict.
    method : {"approx", "exact"}
        The limit cycles the fit itself uses: averaging (the paper's) or exact orbits (for
        observed amplitudes, which are the exact orbit's first harmonic).
    start : dict, optional
        Start values of free coefficients (default: the model's).
    """
    fact_list = list(facts.fact if isinstance(facts, FactsFile) else facts)
    free_list = list(free if free is not None else facts.free if isinstance(facts, FactsFile)
                     else [])
    if not free_list:
        raise ParameterError("calibrate: name at least one free coefficient")
    names = [f.name for f in free_list]
    given = start or {}
    start_values = np.array([given.get(n, coefficient(aircraft, n)) for n in names])
    fit = _least_squares(aircraft, fact_list, free_list, start_values, method)
    calibrated = with_coefficients(aircraft, dict(zip(names, fit.x, strict=True)))
    residual = fit.fun
    cov = _covariance(fit.jac)
    sd = np.sqrt(np.diag(cov))
    parameters = {n: {"start": float(s), "value": float(v), "sd": float(d), "low": f.low,
                      "high": f.high}
                  for n, s, v, d, f in zip(names, start_values, fit.x, sd, free_list,
                                           strict=True)}
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    begun = with_coefficients(aircraft, dict(zip(names, start_values, strict=True)))
    table = _facts_table(begun, calibrated, fact_list, residual, exact)
    found: dict[str, list[str]] = {}
    if find_conflicts and not table["met"].all():
        found = conflicts(aircraft, fact_list, free_list, fit.x, method)
    return Calibration(calibrated, parameters, pd.DataFrame(corr, index=names, columns=names),
                       table, found, float(np.sum(residual**2)))


def _residuals(aircraft: Aircraft, facts: Sequence[Fact], names: Sequence[str],
               method: str = "approx") -> Callable[[np.ndarray], np.ndarray]:
    def fun(x: np.ndarray) -> np.ndarray:
        model = with_coefficients(aircraft, dict(zip(names, x, strict=True)))
        out = []
        for f in facts:
            try:
                value = fact_value(model, f, method)
            except (ModelError, ParameterError):   # no trim, or no oscillation to average
                value = math.nan
            out.append((value - f.value) / f.tolerance if math.isfinite(value) else 1e3)
        return np.array(out)
    return fun


def _least_squares(aircraft: Aircraft, facts: Sequence[Fact], free: Sequence[FreeCoefficient],
                   start: np.ndarray, method: str = "approx") -> Any:
    from scipy.optimize import least_squares

    names = [f.name for f in free]
    lo = np.array([f.low for f in free])
    hi = np.array([f.high for f in free])
    x0 = np.clip(start, lo, hi)
    bounded = np.isfinite(lo) & np.isfinite(hi)
    inside = np.where(bounded, 0.5 * (np.where(bounded, lo, 0.0) + np.where(bounded, hi, 0.0)),
                      x0)
    x0 = np.where((x0 <= lo) | (x0 >= hi), inside, x0)
    steps = np.maximum(np.abs(x0), 1e-3) * 1e-4
    return least_squares(_residuals(aircraft, facts, names, method), x0, bounds=(lo, hi),
                         x_scale=np.maximum(np.abs(x0), 1e-3), diff_step=steps / np.maximum(
                             np.abs(x0), 1e-3), xtol=1e-10, ftol=1e-10, max_nfev=400)


def _covariance(J: np.ndarray) -> np.ndarray:
    """``(J^T J)^-1`` (pseudo-inverse when a direction is not determined by the facts)."""
    return np.asarray(np.linalg.pinv(J.T @ J))


def _facts_table(before: Aircraft, after: Aircraft, facts: Sequence[Fact],
                 residual: np.ndarray, exact: bool) -> pd.DataFrame:
    rows = []
    for f, r in zip(facts, residual, strict=True):
        value = fact_value(after, f)
        exact_value = math.nan
        if exact and f.quantity not in ("neutral_damping_alpha_deg",
                                        "dutch_roll_frequency_hz", "n3_over_n1"):
            exact_value = fact_value(after, f, "exact")
        rows.append({"fact": f.name, "quantity": f.quantity, "alpha_deg": f.alpha_deg,
                     "variant": f.variant, "stated": f.value, "tolerance": f.tolerance,
                     "model_before": fact_value(before, f), "model": value,
                     "model_exact": exact_value, "residual": float(r),
                     "met": bool(abs(r) <= 1.0), "quote": f.quote, "where": f.where})
    return pd.DataFrame(rows)


def conflicts(aircraft: Aircraft, facts: Sequence[Fact], free: Sequence[FreeCoefficient],
              best: np.ndarray, method: str = "approx") -> dict[str, list[str]]:
    """For each fact the full fit does not meet, the facts whose removal lets the fit
    (restarted from ``best``) meet it."""
    names = [f.name for f in free]
    full = _residuals(aircraft, facts, names, method)(best)
    unmet = [i for i, r in enumerate(full) if abs(r) > 1.0]
    found: dict[str, list[str]] = {facts[i].name: [] for i in unmet}
    for j, dropped in enumerate(facts):
        others = [f for k, f in enumerate(facts) if k != j]
        refit = _least_squares(aircraft, others, free, best, method)
        after = _residuals(aircraft, facts, names, method)(refit.x)
        for i in unmet:
            if i != j and abs(after[i]) <= 1.0:
                found[facts[i].name].append(dropped.name)
    return found


# ------------------------------------------------------------------ observed amplitudes
def observed_facts(extrapolations: Sequence[dict[str, Any]], variant: str | None = None
                   ) -> list[Fact]:
    """Facts from ``hp115id extrapolate`` results (their JSON): each record's refined
    terminal sideslip amplitude (the first harmonic of the limit cycle it grows into) with its
    standard deviation as the tolerance, at the record's alpha and variant."""
    facts = []
    for e in extrapolations:
        if e.get("alpha_deg") is None or e.get("channel", "beta") != "beta":
            raise ParameterError(f"{e.get('record', 'an extrapolation')}: needs a sideslip "
                                 "record whose sidecar gives alpha_deg")
        sd = float(e["sigma_s_refined_sd"])
        record = Path(str(e.get("record", ""))).stem
        facts.append(Fact(
            name=f"observed sideslip amplitude at {e['alpha_deg']:g} deg ({record})",
            quantity="sideslip_amplitude_deg", alpha_deg=float(e["alpha_deg"]),
            variant=variant or e.get("variant") or "flight",
            value=math.degrees(float(e["sigma_s_refined"])), tolerance=math.degrees(sd),
            quote="terminal amplitude extrapolated from the growing record (refined growth law)",
            where=str(e.get("record", ""))))
    return facts


def parse_free(item: str) -> tuple[FreeCoefficient, float | None]:
    """``NAME[=START][:LOW:HIGH]`` (``n3[0]=1.2:0:10``, ``scale:n3=1.5:0.2:5``) -> the
    coefficient and its start."""
    parts = item.split(":")
    head, bounds = item, ""
    if len(parts) >= 3:
        head, bounds = ":".join(parts[:-2]), ":".join(parts[-2:])
    name, _, start = head.partition("=")
    try:
        lo, hi = (float(b) for b in bounds.split(":")) if bounds else (-math.inf, math.inf)
        first = float(start) if start else None
    except ValueError:
        raise ParameterError(f"--free {item!r}: write NAME[=START][:LOW:HIGH], e.g. "
                             "n3[0]=1.2:0:10") from None
    if not lo < hi:
        raise ParameterError(f"--free {item!r}: low {lo:g} must be below high {hi:g}")
    return FreeCoefficient(name=name.strip(), low=lo, high=hi), first
