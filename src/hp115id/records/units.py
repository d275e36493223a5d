"""Units of measurement: parse a unit string and convert to SI (angles in rad).

Each unit maps to (dimension, scale to SI, offset). ``to_si(x, unit) = x * scale + offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hp115id.errors import InputFileError

DEG = math.pi / 180
FT = 0.3048
G0 = 9.80665
LBF = 4.4482216152605
SLUG = 14.593902937


@dataclass(frozen=True)
class Unit:
    """A unit: its dimension name, scale and offset to SI."""

    dimension: str
    scale: float
    offset: float = 0.0


UNITS: dict[str, Unit] = {
    # time
    "s": Unit("time", 1.0), "sec": Unit("time", 1.0), "ms": Unit("time", 1e-3),
    "min": Unit("time", 60.0),
    # angles
    "rad": Unit("angle", 1.0), "deg": Unit("angle", DEG), "mrad": Unit("angle", 1e-3),
    # angular rates
    "rad/s": Unit("rate", 1.0), "dps": Unit("rate", DEG), "deg/s": Unit("rate", DEG),
    "rps": Unit("rate", 1.0),
    # angular accelerations
    "rad/s2": Unit("angular_acceleration", 1.0), "rad/s^2": Unit("angular_acceleration", 1.0),
    "dps2": Unit("angular_acceleration", DEG), "deg/s2": Unit("angular_acceleration", DEG),
    "deg/s^2": Unit("angular_acceleration", DEG),
    # speeds
    "m/s": Unit("speed", 1.0), "fps": Unit("speed", FT), "ft/s": Unit("speed", FT),
    "kts": Unit("speed", 1852 / 3600), "kt": Unit("speed", 1852 / 3600),
    "km/h": Unit("speed", 1 / 3.6),
    # accelerations
    "m/s2": Unit("acceleration", 1.0), "m/s^2": Unit("acceleration", 1.0),
    "g": Unit("acceleration", G0), "ft/s2": Unit("acceleration", FT),
    # lengths
    "m": Unit("length", 1.0), "ft": Unit("length", FT), "km": Unit("length", 1e3),
    # density, pressure, force, mass, temperature
    "kg/m3": Unit("density", 1.0), "slug/ft3": Unit("density", SLUG / FT**3),
    "pa": Unit("pressure", 1.0), "hpa": Unit("pressure", 100.0), "psf": Unit("pressure",
                                                                           LBF / FT**2),
    "n": Unit("force", 1.0), "lbf": Unit("force", LBF),
    "kg": Unit("mass", 1.0), "slug": Unit("mass", SLUG),
    "k": Unit("temperature", 1.0), "degc": Unit("temperature", 1.0, 273.15),
    # dimensionless
    "1": Unit("dimensionless", 1.0), "-": Unit("dimensionless", 1.0),
    "%": Unit("dimensionless", 0.01), "": Unit("dimensionless", 1.0),
}

#: SI unit written for each dimension in processed files.
SI_NAME = {"time": "s", "angle": "rad", "rate": "rad/s", "angular_acceleration": "rad/s2",
           "speed": "m/s", "acceleration": "m/s2", "length": "m", "density": "kg/m3",
           "pressure": "Pa", "force": "N", "mass": "kg", "temperature": "K",
           "dimensionless": "1"}


def lookup(unit: str, where: str) -> Unit:
    """The :class:`Unit` for ``unit`` (case-insensitive except ``g``), or an error naming
    ``where`` (file and column)."""
    key = unit.strip()
    found = UNITS.get(key) or UNITS.get(key.lower())
    if found is None:
        known = ", ".join(sorted(k for k in UNITS if k))
        raise InputFileError(f"{where}: unknown unit {unit!r} (known: {known})")
    return found


def split_header(header: str) -> tuple[str, str | None]:
    """``"beta[deg]"`` -> ``("beta", "deg")``; ``"CY"`` -> ``("CY", None)``."""
    text = header.strip()
    if text.endswith("]") and "[" in text:
        name, _, unit = text[:-1].partition("[")
        return name.strip(), unit.strip()
    return text, None
