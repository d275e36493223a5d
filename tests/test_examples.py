"""The scripts in examples/ run as a user would run them and write their figures."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

EXAMPLES = {
    "limit_cycle.py": ["limit_cycle_a21.png", "limit_cycle_over_alpha.png"],
    "estimate_derivatives.py": ["doublet_a15.png", "estimates_oe.png"],
    "fit_tunnel_table.py": ["tunnel_Cn.png", "fits_Cn.png"],
    "uncertainty_to_cycle.py": ["uncertainty_band.png"],
    "own_aircraft.py": ["own_aircraft_fit.png"],
    "limit_cycle_of_own_model.py": ["own_limit_cycle.png"],
}


def test_every_example_is_listed() -> None:
    assert sorted(p.name for p in (ROOT / "examples").glob("*.py")) == sorted(EXAMPLES)


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs_and_draws(script: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, str(ROOT / "examples" / script), str(out)],
                          cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"},
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    for figure in EXAMPLES[script]:
        assert (out / figure).stat().st_size > 10_000, figure
