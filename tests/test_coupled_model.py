"""The HP 115's coupled equations written as a model file (pipelines/hp115_coupled_model.toml)
fly hp115id.coupled's motion, and the records made with that motion support it over the
paper's equations (hp115id.model_choice)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.coupled import simulate_coupled
from hp115id.model import Model
from hp115id.model_choice import ModelSupport, model_support
from tests.conftest import ROOT

MODEL_FILE = ROOT / "pipelines" / "hp115_coupled_model.toml"
RAW = ROOT / "data" / "raw" / "hp115"


@pytest.mark.parametrize(("alpha_deg", "variant"), [(21.0, "flight"), (13.0, "simulator")])
def test_the_model_file_flies_the_coupled_equations(hp115: Aircraft, alpha_deg: float,
                                                    variant: str) -> None:
    """60 s from a 2-deg sideslip with an aileron doublet (steps at samples: the inputs held,
    hold = "zoh"): the model file against simulate_coupled (DOP853 at 1e-8): the difference
    falls by about 4**4 from 1 to 4 substeps, and with 16 it is below 1e-7 rad."""
    from hp115id.inputs import doublet

    truth = simulate_coupled(hp115, math.radians(alpha_deg), variant, 60.0, 0.1,
                             beta0_rad=math.radians(2.0),
                             aileron=doublet(math.radians(2.0), 5.0, 1.0)).truth
    fc = hp115.at(math.radians(alpha_deg), variant)
    model = Model.from_file(MODEL_FILE, "hp115_coupled")
    theta = {"n1": fc.n[0], "n3": fc.n[1], "l1": fc.l[0],
             "side_scale": hp115.variant(variant).side_force_scale}
    errors = []
    for substeps in (1, 4, 16):
        flown = model.with_integration(hold="zoh", substeps=substeps).simulate(
            theta, truth).frame
        errors.append(max(float(np.max(np.abs(flown[c] - truth[c]))) for c in
                          ("beta", "p", "r", "phi")))
    print(f"{variant} {alpha_deg:g} deg: largest difference {errors}")
    assert errors[0] / errors[1] > 100
    assert errors[2] < 1e-7


def test_the_coupled_records_support_the_coupled_model(hp115: Aircraft, tmp_path) -> None:
    """Two of the bundled records, 200 s: the coupled model finds n1, n3, l1 within 3 se of
    the truth; the paper's model misses n3 by more than a factor 2; the likelihood favours
    the coupled model; the result reads back equal."""
    records = [RAW / "coupled_flight_a21.csv", RAW / "coupled_simulator_a13.csv"]
    result = model_support(hp115, records, MODEL_FILE, t_end_s=200.0)
    est = result.estimates
    coupled = est[est["model"] == "coupled"]
    paper = est[est["model"] == "paper"]
    print(result.to_frame().round(4).to_string())
    assert coupled["z"].abs().max() < 3.0
    n3 = paper[paper["parameter"] == "n3"]
    assert (n3["ratio"] > 2.0).all()
    frame = result.to_frame()
    assert (frame["log_likelihood_ratio"] > 10).all()
    result.to_json(tmp_path / "support.json")
    back = ModelSupport.read(tmp_path / "support.json")
    assert back.estimates.equals(result.estimates) and back.fits.equals(result.fits)
