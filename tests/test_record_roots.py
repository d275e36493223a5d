"""Fig. 12's record points: each bundled small-amplitude record's Dutch-roll root by output
error and by the time-vector fit, against the linear model that made it."""

from __future__ import annotations

import math

import pytest

import hp115id
from hp115id.estimation.record_roots import output_error_root
from hp115id.estimation.time_vector import free_oscillation_root
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT


@pytest.mark.parametrize(("name", "alpha_deg", "variant"), [
    ("dr_flight_a10", 10.0, "flight"), ("dr_flight_a15", 15.0, "flight"),
    ("dr_flight_a21", 21.0, "flight"), ("dr_simulator_a9", 9.0, "simulator")])
def test_record_roots_by_output_error_and_time_vector_match_the_model(
        name: str, alpha_deg: float, variant: str) -> None:
    """The records are flown with the cubic C_n, so their root is the linear one only at zero
    amplitude: at their 0.9-1.5 deg of sideslip it is shifted by up to 0.05 % in frequency
    and 5e-4 1/s in real part (measured), several of the fits' standard deviations on the
    largest. Both methods stay within 0.1 % and 1e-3 1/s of the linear root; output error on
    the two smallest-amplitude flight records within 3 of its standard deviations."""
    frame = ingest_time_history(ROOT / "data" / "raw" / "hp115" / f"{name}.csv").frame
    fc = hp115id.load_aircraft().at(alpha_deg=alpha_deg, variant=variant)
    truth = fc.modes().dutch_roll.eigenvalue
    truth_hz = truth.imag / (2 * math.pi)
    oe = output_error_root(frame, fc)
    tv = free_oscillation_root(frame, 8.0)
    for root in (oe, tv):
        assert abs(root["frequency_hz"] / truth_hz - 1) < 1e-3
        assert abs(root["real_part"] - truth.real) < 1e-3
        assert root["real_part_sd"] > 0 and root["frequency_hz_sd"] > 0
    if name in ("dr_flight_a15", "dr_flight_a21"):
        assert abs(oe["real_part"] - truth.real) < 3 * oe["real_part_sd"]
        assert abs(oe["frequency_hz"] - truth_hz) < 3 * oe["frequency_hz_sd"]
