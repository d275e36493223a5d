"""Start-up of the command line: ``hp115id --version`` and ``hp115id model --alpha-deg 21``
from a new process, against the interpreter starting and doing nothing (the baseline, in the
same run; targets of issue 25: the version at most 0.3 s, the model at most 1 s)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path


def _wall(command: list[str], repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return best


def run() -> None:
    script = shutil.which("hp115id") or str(Path(sys.executable).parent / "hp115id")
    base = _wall([sys.executable, "-c", "pass"])
    version = _wall([script, "--version"])
    model = _wall([script, "model", "--alpha-deg", "21"])
    print(f"   python -c pass {base:.3f} s; hp115id --version {version:.3f} s (target <= 0.3 s, "
          f"{version / base:.1f} x the interpreter's start); hp115id model --alpha-deg 21 "
          f"{model:.3f} s (target <= 1 s, {model / base:.0f} x)")
