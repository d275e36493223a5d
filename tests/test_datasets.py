"""The bundled data set: manifest intact, and reproducible from its definition."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hp115id.aircraft import Aircraft
from hp115id.datasets import (
    DEG,
    record_specs,
    static_specs,
    static_table,
    verify_manifest,
    write_manifest,
)
from hp115id.errors import InputFileError
from hp115id.io import sha256_of
from tests.conftest import HP115_TOML, ROOT
from tests.record_compare import assert_record_regenerates, record_differences

RAW = ROOT / "data" / "raw" / "hp115"


def test_bundled_files_match_manifest() -> None:
    assert verify_manifest(RAW) == len(record_specs()) * 2 + len(static_specs()) * 2 + 1


def test_manifest_catches_a_modified_file(tmp_path: Path) -> None:
    copy = tmp_path / "raw"
    copy.mkdir()
    for name in ("aircraft.toml", "tunnel_static.csv"):
        shutil.copy(RAW / name, copy / name)
    write_manifest(copy, [copy / "aircraft.toml", copy / "tunnel_static.csv"])
    assert verify_manifest(copy) == 2
    with open(copy / "tunnel_static.csv", "a") as handle:
        handle.write("0,0,0,0,0\n")
    with pytest.raises(InputFileError, match=r"tunnel_static\.csv: sha256 differs"):
        verify_manifest(copy)


def test_one_record_regenerates(hp115: Aircraft, tmp_path: Path,
                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The 3-2-1-1 maneuver, regenerated from its spec, is the committed record (to a few
    units of its tenth digit: other processors round numpy's transcendentals differently)."""
    from hp115id.simulate import simulate

    monkeypatch.chdir(ROOT)  # `make data` records the model path relative to the repository
    spec = next(s for s in record_specs() if s.name == "maneuver_flight_a12_3211")
    result = simulate(hp115, spec.alpha_deg * DEG, spec.variant,
                      spec.duration_s, spec.dt_s, aileron=spec.aileron, rudder=spec.rudder,
                      noise_std=spec.noise, seed=spec.seed,
                      aircraft_path=Path("data/raw/hp115/aircraft.toml"))
    result.metadata["record"] = spec.name
    result.write(tmp_path / f"{spec.name}.csv")
    assert_record_regenerates(tmp_path / f"{spec.name}.csv", RAW / f"{spec.name}.csv")


def test_static_table_truth_and_scatter(hp115: Aircraft) -> None:
    spec = static_specs()[0]
    frame, meta = static_table(hp115, spec)
    assert list(frame.columns) == ["alpha[deg]", "beta[deg]", "CY", "Cl", "Cn"]
    committed = pd.read_csv(RAW / "tunnel_static.csv")
    pd.testing.assert_frame_equal(frame, committed, rtol=1e-9, check_dtype=False)
    truth = json.loads((RAW / "tunnel_static.json").read_text())
    assert truth["true_polynomials_paper_normalisation"] == meta[
        "true_polynomials_paper_normalisation"]
    # Scatter about the true curve has the stated sigma.
    fc = hp115.at(0.3, "flight")
    assert fc.n[1] > 0
    resid = []
    for alpha, rows in frame.groupby("alpha[deg]"):
        n = meta["true_polynomials_paper_normalisation"][f"{alpha:g}"]["n"]
        b = rows["beta[deg]"].to_numpy() * DEG
        resid.extend(rows["Cn"].to_numpy() - (n[0] * b + n[1] * b**3))
    assert pd.Series(resid).std() == pytest.approx(spec.scatter[2], rel=0.2)


def test_aircraft_file_is_in_manifest() -> None:
    text = (RAW / "MANIFEST.sha256").read_text()
    assert f"{sha256_of(HP115_TOML)}  aircraft.toml" in text


def test_a_coupled_record_regenerates(hp115: Aircraft, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A record of the coupled equations, regenerated from its spec, is the committed record
    to the same tolerance (so a change to hp115id.coupled that moves a record shows here, not
    only in make data)."""
    from hp115id.coupled import simulate_coupled

    monkeypatch.chdir(ROOT)
    spec = next(s for s in record_specs() if s.name == "coupled_simulator_a14")
    assert spec.equations == "coupled"
    result = simulate_coupled(hp115, spec.alpha_deg * DEG, spec.variant, spec.duration_s,
                              spec.dt_s, beta0_rad=spec.beta0_deg * DEG, noise_std=spec.noise,
                              seed=spec.seed, aircraft_path="data/raw/hp115/aircraft.toml")
    result.metadata["record"] = spec.name
    result.write(tmp_path / f"{spec.name}.csv")
    assert_record_regenerates(tmp_path / f"{spec.name}.csv", RAW / f"{spec.name}.csv")


def test_regeneration_tolerates_the_last_digit_and_nothing_more(tmp_path: Path) -> None:
    """What another processor changes (a unit of the tenth digit; near zero, a small
    fraction of the column's largest value) passes; a real change, or a changed metadata
    entry, fails with the column or key named."""
    committed = RAW / "maneuver_flight_a12_3211.csv"
    frame = pd.read_csv(committed)
    meta = json.loads(committed.with_suffix(".json").read_text())
    column = frame.columns[1]

    def written(values: pd.DataFrame, metadata: dict[str, object], name: str) -> Path:
        path = tmp_path / f"{name}.csv"
        values.to_csv(path, index=False, float_format="%.10g", lineterminator="\n")
        path.with_suffix(".json").write_text(json.dumps(metadata))
        return path

    last_digit = frame.copy()
    last_digit[column] = [float(f"{v:.10g}") + 10.0 ** (np.floor(np.log10(abs(v))) - 9)
                          if v else v for v in frame[column]]
    assert_record_regenerates(written(last_digit, meta, "last_digit"), committed)
    near_zero = frame.copy()   # a value near zero, moved by a fraction of the column's size
    small = int(np.argmin(np.abs(frame[column].to_numpy()) + (frame[column] == 0) * 1e9))
    near_zero.loc[small, column] += 5e-11 * np.max(np.abs(frame[column]))
    assert_record_regenerates(written(near_zero, meta, "near_zero"), committed)
    moved = frame.copy()
    moved.loc[100, column] *= 1 + 1e-7
    assert record_differences(written(moved, meta, "moved"), committed)[0].startswith(column)
    changed = dict(meta, seed=meta["seed"] + 1)
    with pytest.raises(AssertionError, match="/seed"):
        assert_record_regenerates(written(frame, changed, "changed"), committed)
