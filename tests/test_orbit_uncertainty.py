"""An identified model's uncertainty carried to its limit cycle (hp115id.propagate_uncertainty on
a Model): wing rock simulated with known parameters, identified by output error, the 95 %
band of the cycle's amplitude against the true steady amplitude over 50 records; Monte Carlo
against the delta method."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import hp115id
from hp115id.analysis.uncertainty import OrbitUncertainty, propagate_orbit_uncertainty
from hp115id.errors import ParameterError
from hp115id.model import examples


@pytest.fixture(scope="module")
def wing_rock() -> examples.Example:
    return examples.wing_rock()


@pytest.fixture(scope="module")
def steady_amplitude(wing_rock: examples.Example) -> float:
    """The true model flown 200 s without noise: half of max - min over its last 50 s (the
    independent truth: no shooting)."""
    t = np.arange(0.0, 200.0, 0.01)
    flown = wing_rock.model.simulate(wing_rock.truth, pd.DataFrame(
        {"time": t, "da": 0 * t, "phi": np.radians(5.0), "p": 0.0})).frame
    tail = flown[flown["time"] > 150]["phi"]
    return float(0.5 * (tail.max() - tail.min()))


@pytest.fixture(scope="module")
def fitted(wing_rock: examples.Example) -> tuple[object, pd.DataFrame]:
    record = examples.wing_rock_record(wing_rock, seed=11)
    fit = hp115id.estimate(wing_rock.model, record, method="oe", free=list(wing_rock.free),
                           start=wing_rock.model.start)
    return fit, record


def test_band_covers_the_true_steady_amplitude_in_90_to_99_percent_of_50_records(
        wing_rock: examples.Example, steady_amplitude: float) -> None:
    hits = 0
    for seed in range(50):
        record = examples.wing_rock_record(wing_rock, seed=seed)
        fit = hp115id.estimate(wing_rock.model, record, method="oe",
                               free=list(wing_rock.free), start=wing_rock.model.start)
        band = hp115id.propagate_uncertainty(wing_rock.model, fit, guess=record, draws=0)
        low, high = band.interval("amp_phi")
        hits += low <= steady_amplitude <= high
    print(f"coverage of the 95 % band: {hits}/50")
    assert 45 <= hits <= 49


def test_monte_carlo_agrees_with_the_delta_method(wing_rock, fitted) -> None:
    fit, record = fitted
    band = hp115id.propagate_uncertainty(wing_rock.model, fit, guess=record, draws=400,
                                         seed=3)
    assert isinstance(band, OrbitUncertainty)
    frame = band.to_frame().set_index("quantity")
    # 400 draws: the sd of a sample sd is about 3.5 % of it
    ratio = frame["mc_sd"] / frame["delta_sd"]
    assert ((ratio > 0.85) & (ratio < 1.15)).all(), ratio
    assert band.probability_stable == 1.0
    assert band.draws["found"].all()
    low, high = band.interval("amp_phi", "montecarlo")
    assert low < band.nominal["amp_phi"] < high


def test_workers_give_the_draws_of_this_process(wing_rock, fitted) -> None:
    fit, record = fitted
    here = propagate_orbit_uncertainty(wing_rock.model, fit, record, draws=6, seed=5)
    there = propagate_orbit_uncertainty(wing_rock.model, fit, record, draws=6, seed=5, jobs=2)
    columns = ["period_s", "amp_phi", "amp_p"]
    assert np.allclose(here.draws[columns].to_numpy(), there.draws[columns].to_numpy(),
                       rtol=1e-9)


def test_probability_of_a_stable_cycle_counts_draws_without_one() -> None:
    # the Hopf form near its Hopf point (cycle radius sqrt(mu)), mu estimated from a noisy
    # record: draws of mu below 0 have no cycle, those above one of radius sqrt(mu) (the
    # draws' cycles followed from the nominal one: a direct shot from it falls onto the
    # equilibrium inside when mu is twice the nominal)
    from scipy.stats import norm

    model = hp115id.Model(states=["x", "y"],
                          equations={"x": "mu*x - y - x*(x**2 + y**2)",
                                     "y": "x + mu*y - y*(x**2 + y**2)"},
                          outputs={"x": "x"}, start={"mu": 0.01}, name="hopf")
    t = np.arange(0.0, 30.0, 0.05)
    rng = np.random.default_rng(1)
    record = pd.DataFrame({"time": t, "x": 0.1 * np.cos(t)
                           + 0.15 * rng.standard_normal(len(t))})
    fit = hp115id.estimate(model, record, method="oe", free=["mu", "x0", "y0"],
                           start={"mu": 0.01, "x0": 0.1, "y0": 0.0})
    band = hp115id.propagate_uncertainty(model, fit, guess={"x": 0.1, "y": 0.0,
                                                            "period_s": 6.28}, draws=300)
    d = band.draws
    clear = d["mu"].abs() > 1e-4
    assert (d.loc[clear, "found"] == (d.loc[clear, "mu"] > 0)).all()
    found = d[d["found"]]
    assert np.allclose(found["amp_x"], np.sqrt(found["mu"]), rtol=1e-5)
    assert found["stable"].all()
    mu, sd = fit.parameters.loc["mu", "value"], fit.parameters.loc["mu", "se"]
    expected = float(norm.sf(0.0, mu, sd))
    assert 0.3 < expected < 0.9  # the test means something: the band straddles the Hopf point
    assert abs(band.probability_stable - expected) < 3 * np.sqrt(expected * (1 - expected)
                                                                 / len(d))


def test_uncertainty_result_round_trips(wing_rock, fitted, tmp_path) -> None:
    fit, record = fitted
    band = hp115id.propagate_uncertainty(wing_rock.model, fit, guess=record, draws=20)
    band.to_json(tmp_path / "u.json")
    back = OrbitUncertainty.read(tmp_path / "u.json")
    assert back.delta_sd == band.delta_sd and back.draws.equals(band.draws)
    assert {"model", "parameters", "probability_stable", "summary"} <= set(band.to_dict())
    assert band.plot() is not None


def test_bad_uncertainty_requests(wing_rock, fitted) -> None:
    fit, record = fitted
    with pytest.raises(ParameterError, match="'zz' is not both"):
        hp115id.propagate_uncertainty(wing_rock.model, fit, guess=record, parameters=["zz"])
    with pytest.raises(ParameterError, match="level"):
        hp115id.propagate_uncertainty(wing_rock.model, fit, guess=record, level=1.5)
    with pytest.raises(ParameterError, match="give the estimate"):
        hp115id.propagate_uncertainty(wing_rock.model)


def test_a_dask_cluster_gives_the_draws_of_this_process(wing_rock, fitted) -> None:
    pytest.importorskip("distributed", reason="the 'distributed' extra is not installed")
    fit, record = fitted
    here = propagate_orbit_uncertainty(wing_rock.model, fit, record, draws=4, seed=8)
    there = propagate_orbit_uncertainty(wing_rock.model, fit, record, draws=4, seed=8,
                                        scheduler="local", jobs=2)
    columns = ["period_s", "amp_phi", "amp_p"]
    assert np.allclose(here.draws[columns].to_numpy(), there.draws[columns].to_numpy(),
                       rtol=1e-9)
