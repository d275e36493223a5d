"""Output error on simulated HP 115 records with known parameters."""

from __future__ import annotations

import math

import pytest

from hp115id.aircraft import Aircraft
from hp115id.errors import ParameterError
from hp115id.estimation.paper_output_error import PaperOutputError
from hp115id.records.ingest import ingest_time_history
from tests.conftest import ROOT

RAW = ROOT / "data" / "raw" / "hp115"


def test_linear_derivatives_recovered_within_3_se(hp115: Aircraft) -> None:
    """Rudder-doublet record at 15 deg (flight, 0.1-deg-class noise): seven derivatives from
    start values 5 % off, each within 3 Cramer-Rao bounds of the truth."""
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    fc = hp115.at(math.radians(15), "flight")
    truth = {"y1": fc.y[0], "l1": fc.l[0], "n1": fc.n[0], "lp": fc.lp, "lr": fc.lr,
             "np": fc.np, "nr": fc.nr}
    oe = PaperOutputError(fc, list(truth), start={k: 1.05 * v for k, v in truth.items()},
                     hold="zoh").fit(record)
    assert oe.converged_
    for name, value in truth.items():
        assert abs(oe.params_[name] - value) < 3 * oe.stderr_[name], name
    # The estimated noise covariance is the simulated noise (0.1 deg on beta, 0.2 deg/s on p).
    assert math.sqrt(oe.noise_cov_[0, 0]) == pytest.approx(math.radians(0.1), rel=0.1)
    assert math.sqrt(oe.noise_cov_[1, 1]) == pytest.approx(math.radians(0.2), rel=0.1)


@pytest.mark.slow
def test_cubic_yawing_moment_from_a_growth_record(hp115: Aircraft) -> None:
    """n3 from flight: the growing record at 21 deg (600 s into the limit cycle)."""
    record = ingest_time_history(RAW / "growth_flight_a21.csv").frame
    fc = hp115.at(math.radians(21), "flight")
    oe = PaperOutputError(fc, ["n1", "n3", "beta0"], start={"n1": 0.9 * fc.n[0],
                                                      "n3": 1.3 * fc.n[1]},
                     hold="zoh").fit(record)
    assert oe.converged_
    assert abs(oe.params_["n3"] - fc.n[1]) < 3 * oe.stderr_["n3"]
    assert abs(oe.params_["n1"] - fc.n[0]) < 3 * oe.stderr_["n1"]
    assert oe.params_["n3"] == pytest.approx(fc.n[1], rel=0.01)


def test_errors(hp115: Aircraft) -> None:
    record = ingest_time_history(RAW / "dr_flight_a15.csv").frame
    fc = hp115.at(math.radians(15), "flight")
    with pytest.raises(ParameterError, match=r"unknown parameter.*q9"):
        PaperOutputError(fc, ["q9"]).fit(record)
    with pytest.raises(ParameterError, match="lacks channel"):
        PaperOutputError(fc, ["n1"]).fit(record.drop(columns=["ay"]))


def test_compiled_simulations_give_the_reference_estimates(hp115: Aircraft) -> None:
    """Output error on the 3000-sample nonlinear record: the numba simulations give numpy's
    estimates and standard errors to 1e-6 relative."""
    record = ingest_time_history(RAW / "growth_flight_a21.csv").frame.iloc[:3000]
    fc = hp115.at(math.radians(21), "flight")
    fits = {kernel: PaperOutputError(fc, ["n1", "n3", "beta0"],
                                     start={"n1": 0.9 * fc.n[0], "n3": 1.3 * fc.n[1]},
                                     hold="zoh", kernel=kernel).fit(record)
            for kernel in ("compiled", "reference")}
    for name in ("n1", "n3", "beta0"):
        assert fits["compiled"].params_[name] == pytest.approx(
            fits["reference"].params_[name], rel=1e-6)
        assert fits["compiled"].stderr_[name] == pytest.approx(
            fits["reference"].stderr_[name], rel=1e-6)
