"""Standard channel names, the aliases that map to them, and the dimension each must have."""

from __future__ import annotations

#: Standard name -> dimension (see ``units.SI_NAME``).
CHANNELS: dict[str, str] = {
    "time": "time", "beta": "angle", "alpha": "angle", "phi": "angle", "theta": "angle",
    "psi": "angle", "p": "rate", "q": "rate", "r": "rate", "pdot": "angular_acceleration",
    "qdot": "angular_acceleration", "rdot": "angular_acceleration", "ax": "acceleration",
    "ay": "acceleration", "az": "acceleration", "da": "angle", "dr": "angle", "de": "angle",
    "V": "speed", "v": "speed", "v_gust": "speed", "qbar": "pressure", "rho": "density",
    "alt": "length", "thrust": "force", "mach": "dimensionless",
    "CY": "dimensionless", "Cl": "dimensionless", "Cn": "dimensionless",
    "phat": "dimensionless", "rhat": "dimensionless",
}

#: Common names in other tools' files -> standard name.
ALIASES: dict[str, str] = {
    "t": "time", "tsec": "time", "ail": "da", "aileron": "da", "rdr": "dr", "rudder": "dr",
    "el": "de", "elevator": "de", "the": "theta", "vt": "V", "vtas": "V", "tas": "V",
    "bet": "beta", "alp": "alpha",
}


def standard_name(name: str) -> str:
    """The standard channel name for ``name`` (unchanged when it is not an alias)."""
    if name in CHANNELS:
        return name
    return ALIASES.get(name.lower(), ALIASES.get(name, name))
