"""Writing and reading a result file: a stand-in with the arrays of an EKF estimate of a
3000-sample, 22-state record (about the size of the pipeline's largest result file), written
with :func:`hp115id.io.indented_json` (lists of numbers on one line) against
``json.dumps(indent=2)``, what ``to_json`` used before (every number a line), in the same
process."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.timing import best_of
from hp115id.io import indented_json
from hp115id.results import FORMAT_KEY, Result, encode, json_default


class _Big(Result):
    """A stand-in with the arrays of a large estimate (states, variances, innovations)."""

    def __init__(self, samples: int) -> None:
        rng = np.random.default_rng(0)
        self.t = np.arange(samples) * 0.02
        self.states = rng.normal(size=(samples, 22))
        self.variances = rng.normal(size=(samples, 22)) ** 2
        self.innovations = rng.normal(size=(samples, 6))

    def to_dict(self) -> dict[str, object]:
        return {"samples": len(self.t)}


def run() -> None:
    big = _Big(3000)
    payload = {"samples": 3000, FORMAT_KEY: {"type": "bench", "version": 1,
                                             "state": encode(big.__dict__)}}
    old_s, old = best_of(lambda: json.dumps(payload, indent=2, default=json_default))
    new_s, new = best_of(lambda: indented_json(payload, default=json_default))
    assert json.loads(new) == json.loads(old)
    with tempfile.TemporaryDirectory() as folder:
        for name, text in (("old", old), ("new", new)):
            (Path(folder) / name).write_text(text)
        read_old, _ = best_of(lambda: json.loads((Path(folder) / "old").read_text()))
        read_new, _ = best_of(lambda: json.loads((Path(folder) / "new").read_text()))
    print(f"   {len(old) / 1e6:.1f} MB as json.dumps(indent=2) writes it: write {old_s:.3f} s, "
          f"read {read_old:.3f} s")
    print(f"   {len(new) / 1e6:.1f} MB with lists on one line:          write {new_s:.3f} s, "
          f"read {read_new:.3f} s  (write {old_s / new_s:.1f}x, read {read_old / read_new:.1f}x "
          "quicker)")
