"""Channel layouts of files other tools write, by name (``--preset NAME``).

``sidpac``: SIDPAC's ``fdata`` matrix, whose columns follow SIDPAC's standard channel
numbering (as SIDPAC's own example scripts fill and read it). Mapped: 1-16 (time, airspeed,
sideslip, angle of attack, the body rates, the Euler angles, the three accelerations at the
c.g., elevator, aileron, rudder) and 27-30 (dynamic pressure, Mach number, density,
altitude), in SIDPAC's units (s, ft/s, deg, deg/s, g, psf, slug/ft^3, ft). Other channels
(mass and inertias, engine, raw sensors) are left to ``--map``; a matrix with fewer columns
maps the ones it has.
"""

from __future__ import annotations

from hp115id.errors import ParameterError

#: preset -> 1-based column -> (standard channel, unit)
PRESETS: dict[str, dict[str, tuple[str, str]]] = {
    "sidpac": {
        "1": ("time", "s"), "2": ("V", "ft/s"), "3": ("beta", "deg"), "4": ("alpha", "deg"),
        "5": ("p", "deg/s"), "6": ("q", "deg/s"), "7": ("r", "deg/s"), "8": ("phi", "deg"),
        "9": ("theta", "deg"), "10": ("psi", "deg"), "11": ("ax", "g"), "12": ("ay", "g"),
        "13": ("az", "g"), "14": ("de", "deg"), "15": ("da", "deg"), "16": ("dr", "deg"),
        "27": ("qbar", "psf"), "28": ("mach", "1"), "29": ("rho", "slug/ft3"),
        "30": ("alt", "ft"),
    },
}


def preset_columns(name: str | None) -> tuple[dict[str, str], dict[str, str]]:
    """The column map and units of preset ``name`` (empty for ``None``)."""
    if name is None:
        return {}, {}
    if name not in PRESETS:
        raise ParameterError(f"--preset {name!r}: known presets are {', '.join(PRESETS)}")
    layout = PRESETS[name]
    return {k: c for k, (c, _) in layout.items()}, {k: u for k, (_, u) in layout.items()}
