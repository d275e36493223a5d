"""Ingest throughput on a 1-million-row CSV with unit headers, against pandas' own read_csv of
the same file (the floor; the target is within a factor of 2 of it), and the peak memory of
each (a fresh process's peak resident size above its size after the imports; target: ingest
within 3x of the file's size)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.timing import best_of
from hp115id.records.ingest import ingest_time_history

ROWS = 1_000_000


def run() -> None:
    """Write the file, time both readers, print rows per second and the ratio."""
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "big.csv"
        t = np.arange(ROWS) * 0.01
        frame = pd.DataFrame({
            "time[s]": t, "beta[deg]": rng.normal(size=ROWS), "p[dps]": rng.normal(size=ROWS),
            "r[dps]": rng.normal(size=ROWS), "phi[deg]": rng.normal(size=ROWS),
            "ay[g]": rng.normal(size=ROWS), "ail[deg]": rng.normal(size=ROWS),
            "rdr[deg]": rng.normal(size=ROWS), "V[fps]": 200 + rng.normal(size=ROWS),
        })
        frame.to_csv(path, index=False, float_format="%.8g")
        size_mb = path.stat().st_size / 1e6
        floor_s = ours_s = float("inf")
        for _ in range(3):  # interleaved: a change in the machine's load hits both
            once_s, _ = best_of(lambda: pd.read_csv(path), repeat=1)
            mine_s, th = best_of(lambda: ingest_time_history(path), repeat=1)
            floor_s, ours_s = min(floor_s, once_s), min(ours_s, mine_s)
        print(f"   file: {ROWS} rows x 9 columns, {size_mb:.0f} MB")
        print(f"   pandas read_csv (floor): {floor_s:6.2f} s  {ROWS / floor_s:10.0f} rows/s")
        print(f"   hp115id ingest:          {ours_s:6.2f} s  {ROWS / ours_s:10.0f} rows/s"
              f"  ({len(th.frame)} rows, sha256 and validation included)")
        print(f"   ratio ingest / read_csv: {ours_s / floor_s:6.2f}x  (target <= 2)")
        size = path.stat().st_size
        floor_mb, ours_mb = _peak_mb(path, "pandas"), _peak_mb(path, "hp115id")
        print(f"   peak memory above the imports: read_csv {floor_mb:6.0f} MB, ingest "
              f"{ours_mb:6.0f} MB = {ours_mb * 1e6 / size:4.2f}x the file's size (target <= 3)")


_PEAK = """
import sys
import pandas as pd
from hp115id.records.ingest import ingest_time_history

def kib(field):
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith(field))

with open("/proc/self/clear_refs", "w") as handle:
    handle.write("5")  # reset the peak (VmHWM) to the present size
base = kib("VmRSS:")
if sys.argv[2] == "pandas":
    pd.read_csv(sys.argv[1])
else:
    ingest_time_history(sys.argv[1])
print((kib("VmHWM:") - base) / 1024)
"""


def _peak_mb(path: Path, reader: str) -> float:
    """Peak resident memory (MB) one read adds in a fresh process (Linux: the peak reset
    through /proc/self/clear_refs after the imports, then VmHWM against VmRSS)."""
    out = subprocess.run([sys.executable, "-c", _PEAK, str(path), reader], check=True,
                         capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])
