"""Regenerated records against committed ones, to a tolerance rather than byte for byte.

numpy's vectorised transcendental functions take other code paths on other processors (AMD
against Intel, AVX-512 against AVX2), so a record regenerated on another machine may differ
from the committed one by an ULP of an intermediate result, which the CSV's ten significant
digits show as one unit in the tenth digit (relative 1e-10 to 1e-9). The tolerance below is a
few such units; a change to the simulator or to a record's specification moves the numbers by
far more than that. The sidecars' metadata are compared exactly apart from their floats, which
may differ by a few ULPs for the same reason.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: Units of the CSV's last (tenth) significant digit a regenerated value may differ by.
LAST_DIGIT_UNITS = 4
#: Difference allowed near zero, as a fraction of the column's largest value: an
#: integration's rounding differences are absolute, on the scale of the motion, so a value
#: crossing zero keeps no ten digits of its own. Between an AMD EPYC of 2026-12-23 and the
#: machine that wrote the records, the 3-2-1-1's heading differed by 1.7e-12 of its largest
#: value at a value of 2e-3 of it (7.6e-10 of the value), the coupled record's yaw rate by up
#: to 2.8e-11 of its largest (7.2e-9 of the value, near zero); the floor was 1e-15, which
#: failed there. Any change to a model or a specification moves values by 1e-8 and more.
ZERO_CROSSING_FLOOR = 1e-10
#: Relative difference allowed between two floats of the metadata.
METADATA_RTOL = 1e-12


def record_differences(new_csv: Path, committed_csv: Path) -> list[str]:
    """Where two record CSVs differ beyond the tolerance, one line per column (empty: none)."""
    new, old = pd.read_csv(new_csv), pd.read_csv(committed_csv)
    if list(new.columns) != list(old.columns) or len(new) != len(old):
        return [f"columns or length differ: {list(new.columns)} x {len(new)} against "
                f"{list(old.columns)} x {len(old)}"]
    lines = []
    for name in old.columns:
        a, b = new[name].to_numpy(float), old[name].to_numpy(float)
        scale = float(np.max(np.abs(b))) if b.size else 0.0
        # A few units of the tenth significant digit of each value, and for values that pass
        # through zero a floor of ZERO_CROSSING_FLOOR of the column's largest value.
        unit = 10.0 ** (np.floor(np.log10(np.maximum(np.abs(b), 1e-300))) - 9)
        allowed = LAST_DIGIT_UNITS * unit + ZERO_CROSSING_FLOOR * scale
        bad = np.abs(a - b) > allowed
        if bad.any():
            k = int(np.argmax(np.abs(a - b) - allowed))
            lines.append(f"{name}: {int(bad.sum())} of {b.size} rows differ beyond "
                         f"{LAST_DIGIT_UNITS} units of the 10th digit (row {k}: {a[k]!r} "
                         f"against {b[k]!r})")
    return lines


def metadata_differences(new: Any, old: Any, where: str = "") -> list[str]:
    """Where two sidecars' metadata differ: exactly, floats to ``METADATA_RTOL``."""
    if isinstance(old, dict) and isinstance(new, dict):
        if set(new) != set(old):
            return [f"{where or '/'}: keys {sorted(set(new) ^ set(old))} differ"]
        return [line for key in old
                for line in metadata_differences(new[key], old[key], f"{where}/{key}")]
    if isinstance(old, list) and isinstance(new, list):
        if len(new) != len(old):
            return [f"{where}: {len(new)} items against {len(old)}"]
        return [line for i, (a, b) in enumerate(zip(new, old, strict=True))
                for line in metadata_differences(a, b, f"{where}[{i}]")]
    if isinstance(old, float) and isinstance(new, float):
        if math.isclose(new, old, rel_tol=METADATA_RTOL, abs_tol=0.0):
            return []
    elif type(new) is type(old) and new == old:
        return []
    return [f"{where}: {new!r} against {old!r}"]


def assert_record_regenerates(new_csv: Path, committed_csv: Path) -> None:
    """The regenerated record equals the committed one to the tolerance, its metadata exactly."""
    lines = record_differences(new_csv, committed_csv)
    new_meta = json.loads(new_csv.with_suffix(".json").read_text())
    old_meta = json.loads(committed_csv.with_suffix(".json").read_text())
    lines += metadata_differences(new_meta, old_meta)
    assert not lines, f"{committed_csv.name} does not regenerate:\n" + "\n".join(lines)
