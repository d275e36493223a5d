"""The public API (``import hp115id``): entry points, result objects, exact JSON round trips."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

import hp115id
from hp115id.results import same_state
from tests.conftest import HP115_TOML, ROOT

RAW = ROOT / "data" / "raw" / "hp115"


def test_all_names_resolve_and_are_documented() -> None:
    for name in hp115id.__all__:
        obj = getattr(hp115id, name)
        if name != "__version__":
            assert (obj.__doc__ or "").strip(), f"{name} has no docstring"
    with pytest.raises(AttributeError):
        _ = hp115id.no_such_name  # type: ignore[attr-defined]


def test_bundled_model_is_the_one_the_records_were_made_with() -> None:
    # The package ships the model; the raw folder keeps the one the bundled records came
    # from. Until a recalibration changes the package's, they are the same file.
    assert hp115id.bundled_aircraft_path().read_bytes() == HP115_TOML.read_bytes()
    aircraft = hp115id.load_aircraft()
    assert aircraft == hp115id.load_aircraft(HP115_TOML)


def test_condition_in_degrees_has_modes_and_quartic() -> None:
    aircraft = hp115id.load_aircraft()
    fc = aircraft.at(alpha_deg=21.0, variant="flight")
    assert fc.alpha_rad == pytest.approx(math.radians(21.0))
    assert same_state(fc, aircraft.at(math.radians(21.0), "flight"))
    dutch = fc.modes().dutch_roll
    assert dutch.eigenvalue.real > 0  # above divergence (19 deg)
    assert np.asarray(fc.quartic()).shape[1] == 4
    with pytest.raises(hp115id.ParameterError, match="exactly one"):
        aircraft.at(0.3, alpha_deg=17.0)


@pytest.mark.parametrize("method", ["approx", "exact"])
def test_limit_cycles_round_trip_and_plot(method: str, tmp_path: Path) -> None:
    aircraft = hp115id.load_aircraft()
    cycles = hp115id.limit_cycles(aircraft, alpha_deg=21.0, variant="flight", method=method)
    assert cycles.exists and cycles.stable is not None
    # the paper: about +-30 deg of bank at about 0.4 Hz (facts.toml's tolerances)
    assert math.degrees(cycles.stable.amplitudes["phi"]) == pytest.approx(30.0, abs=3.0)
    assert cycles.stable.frequency_hz == pytest.approx(0.4, abs=0.05)
    path = tmp_path / "cycles.json"
    cycles.to_json(path)
    back = hp115id.LimitCycles.read(path)
    assert same_state(back, cycles)
    assert back.to_dict() == cycles.to_dict()
    assert isinstance(cycles.plot(), Figure)
    assert "stable" in repr(cycles) and len(repr(cycles)) < 200
    assert list(cycles.to_frame()["sigma_s_rad"]) == [c.sigma_s_rad for c in cycles.cycles]


def test_no_cycle_below_divergence_says_why() -> None:
    cycles = hp115id.limit_cycles(hp115id.load_aircraft(), alpha_deg=15.0)
    assert not cycles.exists and cycles.stable is None and cycles.reason


def test_sweep_alpha_round_trip(tmp_path: Path) -> None:
    sweep = hp115id.sweep_alpha(hp115id.load_aircraft(), alpha_deg=np.linspace(18, 30, 7))
    assert sweep.stable_cycles()["alpha_deg"].min() > 19.0
    sweep.to_json(tmp_path / "s.json")
    back = hp115id.AlphaSweep.read(tmp_path / "s.json")
    assert same_state(back, sweep) and back.frame.equals(sweep.frame)
    assert isinstance(sweep.plot(), Figure)


def test_read_record_and_table_round_trip(tmp_path: Path) -> None:
    record = hp115id.read_record(RAW / "dr_flight_a15.csv")
    record.to_json(tmp_path / "r.json")
    back = hp115id.TimeHistory.read(tmp_path / "r.json")
    assert same_state(back, record) and back.frame.equals(record.frame)
    assert isinstance(record.plot(), Figure)
    table = hp115id.read_table(RAW / "tunnel_static.csv")
    table.to_json(tmp_path / "t.json")
    assert same_state(hp115id.StaticTable.read(tmp_path / "t.json"), table)
    assert isinstance(table.plot(), Figure)


def test_estimate_paper_model_from_a_record_in_memory(tmp_path: Path) -> None:
    record = hp115id.read_record(RAW / "dr_flight_a15.csv")
    result = hp115id.estimate(None, {"doublet": record}, method="ee", alpha_deg=15.0)
    truth = hp115id.load_aircraft().at(alpha_deg=15.0)
    params = result.parameters
    assert list(params.columns) == ["value", "se", "se_corrected"]
    assert abs(params.loc["n1", "value"] - truth.n[0]) < 3 * params.loc["n1", "se_corrected"]
    result.to_json(tmp_path / "e.json")
    back = hp115id.EstimationResult.read(tmp_path / "e.json")
    assert same_state(back, result)
    assert isinstance(result.plot(), Figure)
    with pytest.raises(hp115id.ParameterError, match="method must be one of"):
        hp115id.estimate(None, record, method="least-squares")


def test_fit_static_and_extrapolate_round_trip(tmp_path: Path) -> None:
    fits = hp115id.fit_static(RAW / "tunnel_static.csv", coefficient="Cn", bootstrap=20)
    assert all(f["coefficients"]["n3"] >= 1e-4 for f in fits.fits)
    fits.to_json(tmp_path / "f.json")
    assert same_state(hp115id.StaticFits.read(tmp_path / "f.json"), fits)
    assert isinstance(fits.plot(), Figure)
    ext = hp115id.extrapolate(RAW / "growth_flight_a21.csv", channel="beta")
    assert ext.sigma_s_sqrt3 == pytest.approx(ext.meta["sigma_s_true"], rel=0.15)
    ext.to_json(tmp_path / "x.json")
    assert same_state(hp115id.Extrapolation.read(tmp_path / "x.json"), ext)
    assert isinstance(ext.plot(), Figure)
    with pytest.raises(hp115id.InputFileError, match="holds a Extrapolation"):
        hp115id.StaticFits.read(tmp_path / "x.json")


def test_propagate_uncertainty_round_trip(tmp_path: Path) -> None:
    estimate = hp115id.estimate(None, RAW / "dr_flight_a15.csv", method="ee", alpha_deg=15.0)
    estimate.to_json(tmp_path / "ee.json")
    result = hp115id.propagate_uncertainty(
        sources=[{"estimate": str(tmp_path / "ee.json"), "parameters": ["n1", "lp"]}],
        alpha_deg=[22.0, 25.0], draws=20, seed=3)
    assert result.draws == 20 and len(result.summary) == 2
    result.to_json(tmp_path / "u.json")
    assert same_state(hp115id.UncertaintyResult.read(tmp_path / "u.json"), result)
    assert isinstance(result.plot(), Figure)


def test_a_result_file_naming_a_foreign_class_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.json"
    path.write_text('{"hp115id_result": {"state": {"__dataclass__": "os:system", '
                    '"fields": {}}}}')
    with pytest.raises(hp115id.InputFileError, match="not a class of hp115id"):
        hp115id.LimitCycles.read(path)


def test_keys_with_units_are_aliases_of_the_contract_keys() -> None:
    aircraft = hp115id.load_aircraft()
    cycle = hp115id.limit_cycles(aircraft, alpha_deg=22.0).to_dict()["cycles"][0]
    assert cycle["omega_s_rad_s"] == cycle["omega_s"]
    for old, new in (("p_amp", "p_amp_rad_s"), ("r_amp", "r_amp_rad_s"),
                     ("phi_amp", "phi_amp_rad"), ("psi_amp", "psi_amp_rad")):
        assert cycle[new] == cycle[old]
    frame = hp115id.sweep_alpha(aircraft, alpha_deg=[21.0, 24.0]).to_frame()
    assert (frame["omega_s_rad_s"] == frame["omega_s"]).all()
    assert (frame["phi_amp_rad"] == frame["phi_amp"]).all()


def test_branch_and_mode_sweep_round_trip(tmp_path: Path) -> None:
    from hp115id.limitcycle.continuation import continue_branch
    from hp115id.modes_over_alpha import mode_sweep

    aircraft = hp115id.load_aircraft()
    branch = continue_branch(aircraft, "flight", alpha_max_deg=22.0, points=6)
    branch.to_json(tmp_path / "b.json")
    assert same_state(hp115id.Branch.read(tmp_path / "b.json"), branch)
    assert isinstance(branch.plot(), Figure) and "Hopf" in repr(branch)
    modes = mode_sweep(aircraft, "flight", np.radians(np.linspace(10, 25, 16)))
    modes.to_json(tmp_path / "m.json")
    back = hp115id.ModeSweep.read(tmp_path / "m.json")
    assert same_state(back, modes) and back.divergence_alpha_deg() == pytest.approx(19.0, abs=0.1)
    assert modes.frame["n3"].iloc[0] == aircraft.at(alpha_deg=10.0).derivatives()["n3"]
    assert isinstance(modes.plot(), Figure)


def test_mode_set_round_trip(tmp_path: Path) -> None:
    modes = hp115id.load_aircraft().at(alpha_deg=21.0).modes()
    modes.to_json(tmp_path / "modes.json")
    assert same_state(hp115id.ModeSet.read(tmp_path / "modes.json"), modes)
    assert isinstance(modes.plot(), Figure) and "Dutch roll" in repr(modes)


def test_estimate_from_a_pipeline_file_with_frequency_domain_sections(tmp_path: Path) -> None:
    # The pipeline route dumps the parsed file back to a dict: fdoe's ``linear`` (a
    # Literal[True]) comes back as a boolean and must not be refused as a number.
    pipeline = tmp_path / "p.toml"
    pipeline.write_text(f'name = "p"\n[records.doublet]\nsrc = "{RAW / "dr_flight_a15.csv"}"\n'
                        'alpha_deg = 15.0\n[estimate.ee]\nrecord = "doublet"\nmodel = "paper"\n'
                        '[estimate.fdoe]\nrecord = "doublet"\n[estimate.ftr]\nrecord = "doublet"\n',
                        encoding="utf-8")
    from_file = hp115id.estimate(pipeline=pipeline, method="fdoe", free=["n1", "nr"])
    record = hp115id.read_record(RAW / "dr_flight_a15.csv")
    direct = hp115id.estimate(None, {"doublet": record}, method="fdoe", alpha_deg=15.0,
                              free=["n1", "nr"])
    assert list(from_file.parameters.index) == ["n1", "nr"]
    assert np.allclose(from_file.parameters["value"], direct.parameters["value"], rtol=1e-9)


def test_a_pipeline_files_relative_paths_are_its_own(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # pipelines/hp115.toml names "../data/raw/..." relative to itself, not to the caller's
    # working directory; paths the caller gives stay relative to the working directory
    monkeypatch.chdir(tmp_path)
    result = hp115id.estimate(pipeline=ROOT / "pipelines" / "hp115.toml", method="ee")
    assert "n1" in result.estimates
    (tmp_path / "rec.csv").write_bytes((RAW / "dr_flight_a15.csv").read_bytes())
    mine = hp115id.estimate(pipeline=ROOT / "pipelines" / "hp115.toml", method="ee",
                            records={"doublet": "rec.csv"}, alpha_deg=15.0)
    assert mine.estimates["n1"]["value"] == pytest.approx(result.estimates["n1"]["value"])


def test_round_trips_keep_the_order_of_everything(tmp_path: Path) -> None:
    # a result file once sorted every mapping by name (json.dumps(sort_keys=True)): an
    # estimate came back with its parameters in alphabetical order, not the model's, and
    # same_state, sorting too, did not see it
    from hp115id.model import examples
    from hp115id.results import decode, encode

    rock = examples.wing_rock()
    record = examples.wing_rock_record(rock, seed=1)
    fit = hp115id.estimate(rock.model, record, method="oe", free=list(rock.free),
                           start=rock.model.start)
    assert list(fit.parameters.index)[-2:] == ["phi0", "p0"]   # the model's order
    fit.to_json(tmp_path / "e.json")
    back = hp115id.EstimationResult.read(tmp_path / "e.json")
    assert back.parameters.equals(fit.parameters)
    assert back.covariance.equals(fit.covariance)
    assert list(back.estimates) == list(fit.estimates)
    assert same_state(back, fit)
    assert not same_state({"b": 1, "a": 2}, {"a": 2, "b": 1})
    assert list(decode(encode({"z": 1, "a": 2}))) == ["z", "a"]


@pytest.mark.parametrize("name", ["cycles", "sweep", "table", "fits", "extrapolation",
                                  "orbit", "branch", "equilibrium", "modes"])
def test_every_result_frame_survives_a_round_trip(name: str, tmp_path: Path) -> None:
    import math

    from tests.test_orbits import hopf_model

    model = hopf_model(0.25)
    aircraft = hp115id.load_aircraft()
    made = {
        "cycles": lambda: hp115id.limit_cycles(aircraft, alpha_deg=21.0, method="exact"),
        "sweep": lambda: hp115id.sweep_alpha(aircraft, alpha_deg=[18.0, 21.0, 24.0]),
        "table": lambda: hp115id.read_table(RAW / "tunnel_static.csv"),
        "fits": lambda: hp115id.fit_static(hp115id.read_table(RAW / "tunnel_static.csv")),
        "extrapolation": lambda: hp115id.extrapolate(RAW / "growth_flight_a21.csv"),
        "orbit": lambda: hp115id.periodic_orbit(model, None, {"x": 0.4, "y": 0.0,
                                                              "period_s": 2 * math.pi}),
        "branch": lambda: hp115id.continue_orbits(model, None, "mu", (-0.2, 0.3), 15),
        "equilibrium": lambda: hp115id.trim(model, None),
        "modes": lambda: hp115id.modes(model, None, at={"x": 0.0, "y": 0.0}),
    }[name]()
    made.to_json(tmp_path / "r.json")
    back = type(made).read(tmp_path / "r.json")
    assert back.to_frame().equals(made.to_frame())
    assert same_state(back, made)


def test_result_files_keep_lists_of_numbers_on_one_line(tmp_path: Path) -> None:
    # json.dumps(indent=2) wrote every number of every array on a line of its own, with
    # json's pure-Python encoder (its C encoder does not indent): 36 MB over a make all and
    # 4 s of its CPU. A list of numbers is now one line; everything else is indented.
    import json

    from hp115id.io import indented_json
    from hp115id.model import examples

    obj = {"a": [1.5, -2, float("nan"), float("inf"), True, None], "b": [[1, 2], [3, 4]],
           "c": ["x", "y"], "d": {"e": [], "f": np.arange(3.0)}, "g": np.float64(0.1),
           "h": "0123456789abcdef0123456789abcdef0"}
    text = indented_json(obj, default=lambda v: v.tolist() if hasattr(v, "tolist") else v)
    assert json.loads(text) == json.loads(json.dumps(obj, default=lambda v: v.tolist()))
    assert '  "a": [1.5, -2, NaN, Infinity, true, null],' in text.splitlines()
    assert '    [1, 2],' in text.splitlines() and '    "x",' in text.splitlines()
    assert '    "f": [0.0, 1.0, 2.0]' in text.splitlines()
    assert json.loads(indented_json(obj["c"], sort_keys=True)) == ["x", "y"]
    assert indented_json({"z": 1, "a": [2]}, sort_keys=True) == '{\n  "a": [2],\n  "z": 1\n}'

    rock = examples.wing_rock()
    fit = hp115id.estimate(rock.model, examples.wing_rock_record(rock, seed=1), method="oe",
                           free=list(rock.free), start=rock.model.start)
    fit.to_json(tmp_path / "e.json")
    text = (tmp_path / "e.json").read_text()
    assert text == fit.to_json()
    assert len(text.splitlines()) < 2000 and len(text) > 50_000  # the arrays, one line each
    assert same_state(hp115id.EstimationResult.read(tmp_path / "e.json"), fit)
