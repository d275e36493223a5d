"""Input design: orthogonal phase-optimized multisines (part of the SIDPAC/FVSysID issue)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import hp115id
from hp115id.input_design import relative_peak_factor
from hp115id.results import same_state
from tests.test_cli import run


def test_relative_peak_factor_of_a_sinusoid_is_one() -> None:
    t = np.linspace(0, 10, 10_000, endpoint=False)
    assert relative_peak_factor(np.sin(2 * np.pi * t)) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(("controls", "band"), [(("aileron", "rudder"), (0.1, 1.5)),
                                                (("aileron", "rudder", "elevator"),
                                                 (0.1, 2.0))])
def test_multisines_are_orthogonal_in_band_and_of_low_peak_factor(
        controls: tuple[str, ...], band: tuple[float, float], tmp_path: Path) -> None:
    design = hp115id.design_input(controls, band_hz=band, duration_s=20.0, amplitude_deg=3.0)
    assert all(v <= 1.15 for v in design.relative_peak_factors().values()), \
        design.relative_peak_factors()
    assert design.orthogonality() < 1e-6
    seen: set[float] = set()
    for c, u in zip(controls, design.signals_rad, strict=True):
        freqs = design.frequencies_hz(c)
        assert band[0] - 1e-9 <= min(freqs) and max(freqs) <= band[1] + 1e-9
        assert not seen & set(freqs)  # each control its own harmonics
        seen |= set(freqs)
        assert np.max(np.abs(u)) == pytest.approx(np.radians(3.0))
        spectrum = np.abs(np.fft.rfft(u))
        bins = np.fft.rfftfreq(len(u), 0.02)
        outside = spectrum[(bins < band[0] - 0.01) | (bins > band[1] + 0.01)]
        assert outside.max() < 1e-9 * spectrum.max()  # nothing outside the band
    design.to_json(tmp_path / "d.json")
    assert same_state(hp115id.MultisineDesign.read(tmp_path / "d.json"), design)
    assert isinstance(design.plot(), Figure)


def test_design_input_writes_a_table_simulate_flies(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    table = tmp_path / "inputs.csv"
    code, out, err = run(["design-input", "--channels", "aileron,rudder", "--band", "0.1:1.5",
                          "--duration", "20", "--amplitude", "2", "--out", str(table),
                          "--json"], capsys)
    assert code == 0, err
    design = json.loads(out)
    assert max(design["relative_peak_factor"].values()) <= 1.15
    assert design["orthogonality"] < 1e-6
    assert list(pd.read_csv(table).columns) == ["time[s]", "da[deg]", "dr[deg]"]
    record = tmp_path / "rec.csv"
    code, _, err = run(["simulate", "--alpha-deg", "15", "--duration", "20", "--dt", "0.02",
                        "--input", "table", "--input-table", str(table), "--out", str(record),
                        "--quiet"], capsys)
    assert code == 0, err
    flown = pd.read_csv(record)
    wanted = pd.read_csv(table)
    n = len(wanted)  # the record also has t = 20 s, where the table is held
    for channel in ("da", "dr"):
        np.testing.assert_allclose(np.degrees(flown[f"{channel}[rad]"][:n]),
                                   wanted[f"{channel}[deg]"], atol=1e-6)


@pytest.mark.parametrize(("args", "needle"), [
    (["--channels", "aileron,aileron"], "--channels"),
    (["--band", "1.5:0.1"], "--band"),
    (["--band", "0.1:0.15", "--duration", "10"], "too few"),
    (["--band", "0.1:40"], "Nyquist"),
    (["--amplitude", "-1"], "--amplitude"),
])
def test_bad_designs_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         args: list[str], needle: str) -> None:
    code, _, err = run(["design-input", "--out", str(tmp_path / "x.csv"), *args], capsys)
    assert code == 2 and needle in err and "Traceback" not in err, err
