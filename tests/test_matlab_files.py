"""MATLAB files as they come: SIDPAC's ``fdata`` with its standard channel numbering
(``--preset sidpac``, no column map) and MATLAB v7.3 (HDF5) files, which scipy cannot read;
both ingest to the same record as the CSV route."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from scipy.io import savemat

import hp115id
from tests.conftest import ROOT

CSV = ROOT / "data" / "raw" / "hp115" / "dr_flight_a15.csv"
DEG = np.pi / 180


def fdata_of(frame: pd.DataFrame) -> np.ndarray:
    """The record as SIDPAC's fdata: channel k in column k (1-based), US units and degrees."""
    n = len(frame)
    fdata = np.zeros((n, 16))
    fdata[:, 0] = frame["time[s]"]
    fdata[:, 1] = frame["V[m/s]"] / 0.3048
    fdata[:, 2] = frame["beta[rad]"] / DEG
    fdata[:, 3] = frame["alpha[rad]"] / DEG
    fdata[:, 4] = frame["p[rad/s]"] / DEG
    fdata[:, 6] = frame["r[rad/s]"] / DEG
    fdata[:, 7] = frame["phi[rad]"] / DEG
    fdata[:, 9] = frame["psi[rad]"] / DEG
    fdata[:, 11] = frame["ay[m/s2]"] / 9.80665
    fdata[:, 14] = frame["da[rad]"] / DEG
    fdata[:, 15] = frame["dr[rad]"] / DEG
    return fdata


def write_v73(path: Path, variables: dict[str, np.ndarray]) -> None:
    """A MATLAB v7.3 file as MATLAB writes it: HDF5 behind a 512-byte user block, each matrix
    stored column-major (so transposed as HDF5 sees it), with its MATLAB class."""
    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            f.create_dataset(name, data=np.asarray(value, dtype=float).T)
            f[name].attrs["MATLAB_class"] = np.bytes_("double")
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: test HDF5 schema 1.00 ."
    with open(path, "r+b") as handle:  # the 128-byte MAT header: text, subsystem, version
        handle.write(text.ljust(116, b" ") + bytes(8) + b"\x00\x02" + b"IM")


@pytest.fixture()
def csv_route() -> hp115id.TimeHistory:
    return hp115id.read_record(CSV)


def _same(record: hp115id.TimeHistory, reference: hp115id.TimeHistory) -> None:
    for channel in ("beta", "p", "r", "phi", "ay", "da", "dr", "V", "alpha"):
        np.testing.assert_allclose(record.frame[channel], reference.frame[channel],
                                   rtol=1e-9, atol=1e-12, err_msg=channel)
    np.testing.assert_allclose(record.frame["time"], reference.frame["time"], atol=1e-12)


def test_sidpac_fdata_needs_no_column_map(tmp_path: Path,
                                          csv_route: hp115id.TimeHistory) -> None:
    path = tmp_path / "flight.mat"
    savemat(path, {"fdata": fdata_of(pd.read_csv(CSV))})
    record = hp115id.read_record(path, preset="sidpac")
    _same(record, csv_route)
    with pytest.raises(hp115id.InputFileError, match="--preset sidpac"):
        hp115id.read_record(path)  # without the preset: the message says what to give


def test_matlab_v73_file_reads_like_the_csv(tmp_path: Path,
                                            csv_route: hp115id.TimeHistory) -> None:
    frame = pd.read_csv(CSV)
    path = tmp_path / "flight73.mat"
    write_v73(path, {"fdata": fdata_of(frame)})
    _same(hp115id.read_record(path, preset="sidpac"), csv_route)
    named = tmp_path / "named73.mat"
    write_v73(named, {"t": frame["time[s]"].to_numpy()[:, None],
                      "beta": frame["beta[rad]"].to_numpy()[:, None],
                      "p": frame["p[rad/s]"].to_numpy()[:, None]})
    record = hp115id.read_record(named, units={"beta": "rad", "p": "rad/s"})
    np.testing.assert_allclose(record.frame["beta"], csv_route.frame["beta"], atol=1e-12)


def test_the_cli_takes_the_preset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.test_cli import run

    path = tmp_path / "flight.mat"
    savemat(path, {"fdata": fdata_of(pd.read_csv(CSV))})
    code, _, err = run(["ingest", str(path), "--preset", "sidpac", "--out",
                        str(tmp_path / "rec.csv"), "--quiet"], capsys)
    assert code == 0, err
    code, _, err = run(["ingest", str(path), "--preset", "nasa", "--out",
                        str(tmp_path / "rec2.csv")], capsys)
    assert code == 2 and "--preset" in err and "sidpac" in err
