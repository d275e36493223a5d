"""Shared fixtures: the bundled HP 115 model and the repository root."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hp115id.aircraft import Aircraft

ROOT = Path(__file__).resolve().parents[1]
HP115_TOML = ROOT / "data" / "raw" / "hp115" / "aircraft.toml"
DEG = math.pi / 180


def run_python(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` run by this interpreter in a fresh process (nothing imported yet), its output
    captured: for what a process imports or prints from the start."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)


@pytest.fixture(scope="session")
def hp115() -> Aircraft:
    """The bundled HP 115 model."""
    return Aircraft.from_toml(HP115_TOML)


def reference_data_dir() -> Path:
    """``HP115ID_REFERENCE_DATA`` or the default ``../shared/reference-data``."""
    default = ROOT.parent / "shared" / "reference-data"
    return Path(os.environ.get("HP115ID_REFERENCE_DATA", default))


def needs_reference(folder: str) -> pytest.MarkDecorator:
    """Skip, with the reason, when the reference data set ``folder`` is absent."""
    where = reference_data_dir()
    return pytest.mark.skipif(not (where / folder).is_dir(),
                              reason=f"reference data {folder} not found under {where} "
                                     "(set HP115ID_REFERENCE_DATA)")
