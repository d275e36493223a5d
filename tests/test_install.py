"""Installed, not only checked out: the wheel runs from an empty folder on its bundled model."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """The wheel built from this checkout, unpacked into a folder that comes first on the
    path, and an empty working folder outside the checkout."""
    wheels = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(wheels), str(ROOT)], check=True)
    wheel = next(wheels.glob("hp115id-*.whl"))
    site = tmp_path_factory.mktemp("site")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        assert "hp115id/models/hp115.toml" in names and "hp115id/py.typed" in names
        archive.extractall(site)
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    env.pop("HP115ID_REFERENCE_DATA", None)
    return site, env


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, timeout=300)


def test_cli_runs_from_an_empty_folder(installed: tuple[Path, dict[str, str]],
                                       tmp_path: Path) -> None:
    site, env = installed
    where = _run([sys.executable, "-c", "import hp115id; print(hp115id.__file__)"], env, tmp_path)
    assert where.stdout.strip().startswith(str(site)), where
    version = _run([sys.executable, "-m", "hp115id", "--version"], env, tmp_path)
    assert version.returncode == 0 and re.fullmatch(r"hp115id \d+\.\d+\.\d+\n", version.stdout)
    model = _run([sys.executable, "-m", "hp115id", "model", "--alpha-deg", "21", "--variant",
                  "flight"], env, tmp_path)
    assert model.returncode == 0, model.stderr
    assert "HP 115 (flight) at alpha = 21 deg" in model.stdout
    assert list(tmp_path.iterdir()) == []  # nothing written where it was not asked to


def test_readme_python_example_runs_installed(installed: tuple[Path, dict[str, str]],
                                              tmp_path: Path) -> None:
    _, env = installed
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    example = re.search(r"```python\n(.*?)```", readme, re.S)
    assert example, "the README has a Python example"
    done = _run([sys.executable, "-c", example.group(1)], env, tmp_path)
    assert done.returncode == 0, done.stderr
    assert "LimitCycles(flight, alpha = 21 deg (exact)" in done.stdout
