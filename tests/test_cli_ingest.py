"""`hp115id ingest`: files written, one-line errors with exit code 2 and nothing written,
and never a traceback on random malformed CSV."""

from __future__ import annotations

import json
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hp115id.cli import main
from tests.conftest import ROOT
from tests.test_cli import run


def test_ingest_writes_csv_and_sidecar(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    src = ROOT / "data" / "raw" / "hp115" / "dr_flight_a15.csv"
    out = tmp_path / "proc" / "a15.csv"
    code, _, _ = run(["ingest", str(src), "--out", str(out), "--check", "--kinematics",
                      "paper", "--quiet"], capsys)
    assert code == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["provenance"]["reader"] == "csv" and meta["provenance"]["sha256"]
    assert meta["provenance"]["compatibility"]["consistent"] is True
    assert out.read_text().startswith("time[s],beta[rad],p[rad/s]")


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        (None, [], "file not found"),
        ("", [], "file is empty"),
        ("time[s],beta\n0,1\n", [], "has no unit"),
        ("time[s],beta[deg]\n0,1\n1,x\n", [], "non-numeric value 'x'"),
        ("time[s],beta[deg]\n" + "".join(f"{i},0\n" for i in range(20)),
         ["--require", "p"], "required channel(s) ['p'] missing"),
        ("1 2\n3 4\n", ["--format", "asc"], "no header; name columns with --map"),
        ("time[s],beta[deg]\n0,1\n", ["--format", "tiff"], "unknown format 'tiff'"),
        ("time[s],beta[deg]\n0,1\n", ["--map", "beta"], "expected KEY=VALUE"),
        ("\x00\x01\x02garbage", [], "binary data"),
        ("time[s],beta[parsec]\n0,1\n1,2\n", [], "unknown unit 'parsec'"),
        ("time[s],beta[deg]\n0,1\n1,2\n1,3\n", [], "time duplicated"),
        ("time[s],beta[deg]\n0,1\n1,nan\n", [], "NaN, empty or infinite"),
        ("time[s],beta[deg]\n" + "".join(f"{i / 10},0\n" for i in range(10)) + "9,0\n", [],
         "exceeds the allowed"),
        ("time[s],beta[deg]\n0,1\n1,2\n", [], "record too short"),
        ('{"axesColl": [{"name": "XY", "type": "XYAxes", "calibrationPoints": ['
         '{"px": 0, "py": 0, "dx": "0"}, {"px": 10, "py": 0, "dx": "1"}, '
         '{"px": 20, "py": 0, "dy": "0"}, {"px": 30, "py": 0, "dy": "1"}]}], '
         '"datasetColl": []}', ["--format", "wpd-json"], "collinear"),
    ],
)
def test_ingest_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                       content: str | None, args: list[str], message: str) -> None:
    src = tmp_path / "in.csv"
    if content is not None:
        src.write_text(content)
    out = tmp_path / "out" / "rec.csv"
    code, _, err = run(["ingest", str(src), "--out", str(out), *args], capsys)
    assert code == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_failed_ingest_keeps_existing_outputs(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec.csv"
    out.write_text("old\n")
    out.with_suffix(".json").write_text("{}\n")
    bad = tmp_path / "bad.csv"
    bad.write_text("time[s],beta[deg]\n0,1\n0,2\n")
    code, _, _ = run(["ingest", str(bad), "--out", str(out)], capsys)
    assert code == 2 and out.read_text() == "old\n"
    assert out.with_suffix(".json").read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "rec.csv", "rec.json"]


cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-5, 5).map(str),
    st.text(alphabet=string.printable, max_size=6),
    st.just(""),
)
header = st.sampled_from(["time[s]", "beta[deg]", "p[dps]", "ay[g]", "beta", "x[zz]",
                          "time", "V[fps]", "", "r[rad/s]"])


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(headers=st.lists(header, min_size=1, max_size=5),
       rows=st.lists(st.lists(cell, min_size=0, max_size=6), max_size=12),
       garbage=st.binary(max_size=20))
@example(headers=["time[s]"], rows=[["", "\r0"]], garbage=b"")  # a lone CR in a cell
def test_random_malformed_csv_never_tracebacks(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               headers: list[str], rows: list[list[str]],
                                               garbage: bytes) -> None:
    src = tmp_path / "fuzz.csv"
    body = ",".join(headers) + "\n" + "".join(",".join(r) + "\n" for r in rows)
    src.write_bytes(body.encode("utf-8", "replace") + garbage)
    out = tmp_path / "fuzz_out.csv"
    out.unlink(missing_ok=True)
    with pytest.raises(SystemExit) as info:
        main(["ingest", str(src), "--out", str(out), "--quiet"])
    _, err = capsys.readouterr()
    assert info.value.code in (0, 2)
    assert "Traceback" not in err
    if info.value.code == 2:
        assert err.startswith("hp115id: error:") and not out.exists()
