"""Run every benchmark (``make bench``): each prints its timings and ratios against a baseline
measured in the same process, so the numbers compare like with like on this machine."""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    """Import ``benchmarks.bench_*`` modules in name order and call their ``run()``."""
    import benchmarks

    names = sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__)
                   if m.name.startswith("bench_"))
    only = set(sys.argv[1:])
    for name in names:
        if only and name not in only:
            continue
        module = importlib.import_module(f"benchmarks.{name}")
        print(f"== {name}: {module.__doc__.strip().splitlines()[0]}")
        start = time.perf_counter()
        module.run()
        print(f"   ({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
