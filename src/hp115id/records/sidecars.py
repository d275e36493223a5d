"""What the studies read from a simulated record's JSON sidecar: its trimmed alpha, its model
variant and, where asked, its sensors' noise, each checked (a number is a number, never a
boolean or text) and named by file and key when it is not."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hp115id.errors import ParameterError


def simulated_record_meta(path: str | Path, noise: bool = False) -> dict[str, Any]:
    """The sidecar beside ``path``, with ``alpha_deg`` (a float), ``variant`` and, with
    ``noise``, ``noise_std`` (channel -> sd) checked.

    Raises
    ------
    hp115id.errors.ParameterError
        No sidecar, not JSON, or a key missing or of the wrong kind (the message names it).
    """
    from hp115id.config_files import number

    sidecar = Path(path).with_suffix(".json")
    wanted = ("alpha_deg", "variant", *(("noise_std",) if noise else ()))
    try:
        meta = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"{sidecar}: the record's sidecar is needed "
                             f"({', '.join(wanted)}): {exc}") from None
    if not isinstance(meta, dict):
        raise ParameterError(f"{sidecar}: a JSON object expected, not {type(meta).__name__}")
    for key in wanted:
        if key not in meta:
            raise ParameterError(f"{sidecar}: no {key!r}: not a simulated record")
    meta["alpha_deg"] = number(meta["alpha_deg"], f"{sidecar}: alpha_deg")
    if noise:
        if not isinstance(meta["noise_std"], dict):
            raise ParameterError(f"{sidecar}: noise_std: a table of sd by channel expected")
        meta["noise_std"] = {k: number(v, f"{sidecar}: noise_std.{k}")
                             for k, v in meta["noise_std"].items()}
    return meta
