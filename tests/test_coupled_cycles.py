"""The coupled equations' own limit cycle (hp115id.coupled_cycles): exact orbits of the coupled
model file against the same model flown to steady state and against the records it made."""

from __future__ import annotations

import numpy as np
import pytest

from hp115id.coupled_cycles import COLUMNS, CoupledCycles, coupled_cycles
from hp115id.errors import ParameterError
from tests.conftest import ROOT

RAW = ROOT / "data" / "raw" / "hp115"
MODEL_FILE = ROOT / "pipelines" / "hp115_coupled_model.toml"


@pytest.fixture(scope="module")
def cycles(hp115) -> CoupledCycles:
    records = [RAW / f"coupled_{name}.csv" for name in ("flight_a21", "simulator_a13")]
    return coupled_cycles(hp115, records, MODEL_FILE)


def test_orbit_is_the_steady_state_of_the_flown_model(cycles: CoupledCycles) -> None:
    t = cycles.to_frame()
    assert list(t.columns) == list(COLUMNS)
    # 1500 s of flight settles to within 1e-5 (multipliers 0.94-0.98 a period)
    assert np.allclose(t["orbit_beta_rad"], t["simulated_beta_rad"], rtol=1e-5)
    assert t["stable"].all() and (t["neutral_multipliers"] == 1).all()  # the heading


def test_orbit_is_the_amplitude_the_records_grow_to(cycles: CoupledCycles) -> None:
    t = cycles.to_frame()
    # the records end still growing; their growth-law extrapolation's sd is 2-3e-4 of it
    assert np.allclose(t["orbit_beta_rad"], t["refined_beta_rad"], rtol=0.01)
    assert (t["orbit_beta_rad"] > t["record_end_beta_rad"] * 0.99).all()
    # the paper's equations, without the coupling, more than double it (Fig. 13's gap)
    assert (t["paper_beta_rad"] > 2 * t["orbit_beta_rad"]).all()
    periods = t.set_index("record")["orbit_period_s"]
    assert periods["coupled_flight_a21"] == pytest.approx(1 / 0.432, rel=0.01)


def test_coupled_cycles_round_trip_and_plot(cycles: CoupledCycles, tmp_path) -> None:
    cycles.to_json(tmp_path / "c.json")
    back = CoupledCycles.read(tmp_path / "c.json")
    assert back.to_frame().equals(cycles.to_frame())
    assert cycles.plot() is not None and "cycles" in cycles.to_dict()


def test_coupled_cycles_bad_input(hp115, tmp_path) -> None:
    with pytest.raises(ParameterError, match="at least one record"):
        coupled_cycles(hp115, [], MODEL_FILE)
    lonely = tmp_path / "r.csv"
    lonely.write_text("time[s],beta[rad]\n0,0\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="sidecar"):
        coupled_cycles(hp115, [lonely], MODEL_FILE)
