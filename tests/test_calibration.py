"""Calibration to stated facts: known coefficients recovered from facts a known model gives,
an inconsistent fact named in the conflict report, the paper's facts file, the command."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hp115id
from hp115id.aircraft import Aircraft
from hp115id.calibration import (
    Fact,
    FactsFile,
    FreeCoefficient,
    calibrate,
    coefficient,
    fact_value,
    with_coefficients,
)
from hp115id.errors import ParameterError
from hp115id.results import same_state
from tests.conftest import ROOT
from tests.test_cli import run

FACTS = ROOT / "data" / "raw" / "hp115" / "facts.toml"
FREE = ["n1[0]", "n3[0]", "l1[1]"]


def _facts_of(aircraft: Aircraft) -> list[Fact]:
    """Facts with the values the model gives and tight tolerances."""
    shapes = [("neutral flight", "neutral_damping_alpha_deg", None, "flight", 0.05),
              ("neutral simulator", "neutral_damping_alpha_deg", None, "simulator", 0.05),
              ("bank 21", "bank_amplitude_deg", 21.0, "flight", 0.2),
              ("bank 25", "bank_amplitude_deg", 25.0, "flight", 0.2),
              ("frequency 21", "cycle_frequency_hz", 21.0, "flight", 0.002)]
    facts = [Fact(name=n, quantity=q, alpha_deg=a, variant=v, value=0.0, tolerance=t)
             for n, q, a, v, t in shapes]
    return [f.model_copy(update={"value": fact_value(aircraft, f)}) for f in facts]


def test_calibration_recovers_known_coefficients_from_the_facts_they_give() -> None:
    truth_model = hp115id.load_aircraft()
    truth = {n: coefficient(truth_model, n) for n in FREE}
    facts = _facts_of(truth_model)
    # n3(21 deg) = n3[0] + n3[1] a + n3[2] a^2 is a small difference of large terms (0.53 from
    # 2.6 - 3.2 + 1.1): 5 % on n3[0] is 25 % on the cubic there (20 % would remove it).
    start = with_coefficients(truth_model, {"n1[0]": 1.05 * truth["n1[0]"],
                                            "n3[0]": 0.95 * truth["n3[0]"],
                                            "l1[1]": 1.05 * truth["l1[1]"]})
    bounds = {f.name: f for f in FactsFile.read(FACTS).free}   # the facts file's bounds
    cal = calibrate(start, facts, [bounds[n] for n in FREE])
    for name in FREE:
        assert cal.parameters[name]["value"] == pytest.approx(truth[name], rel=0.01), name
        assert abs(cal.parameters[name]["start"] - truth[name]) > 0.04 * abs(truth[name])
    assert cal.facts["met"].all() and not cal.conflicts
    # the exact orbits agree with the averaging the fit used (first-harmonic amplitudes)
    cycles = cal.facts.dropna(subset=["model_exact"])
    np.testing.assert_allclose(cycles["model_exact"], cycles["model"], rtol=0.01)
    assert set(cal.correlation.index) == set(FREE)
    assert np.allclose(np.diag(cal.correlation), 1.0)


def test_the_conflict_report_names_the_inconsistent_fact() -> None:
    """Two facts about the same quantity that cannot both hold: neutral damping at 19 deg
    and at 17 deg (flight), with only n1[0] free to move it; the others consistent."""
    model = hp115id.load_aircraft()
    facts = [*_facts_of(model)[:1],
             Fact(name="neutral flight again, at 17 deg", quantity="neutral_damping_alpha_deg",
                  value=17.0, tolerance=0.3)]
    cal = calibrate(model, facts, [FreeCoefficient(name="n1[0]", low=0.02, high=0.3)],
                    exact=False)
    unmet = set(cal.facts.loc[~cal.facts["met"], "fact"])
    assert unmet  # the best compromise meets neither exactly
    for fact in unmet:
        other = ({f.name for f in facts} - {fact}).pop()
        assert cal.conflicts[fact] == [other]


def test_the_papers_facts_are_all_met_by_the_calibrated_model() -> None:
    facts = FactsFile.read(FACTS)
    assert len(facts.fact) >= 9 and all(f.quote and f.where for f in facts.fact)
    cal = hp115id.calibrate(FACTS)
    table = cal.facts.set_index("fact")
    assert table["met"].all(), table[["stated", "model", "residual"]]
    # the bundled model is the calibrated one (rounded to 4 digits): it meets every fact
    # before the fit, and the fit moves no coefficient by more than a tenth of its sd
    before = (table["model_before"] - table["stated"]) / table["tolerance"]
    assert (before.abs() <= 1).all(), before
    for name, p in cal.parameters.items():
        assert abs(p["value"] - p["start"]) < 0.1 * p["sd"], name
    assert "Calibration(9 of 9 facts met" in repr(cal)


def test_cli_writes_a_model_that_reads_back(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out, table = tmp_path / "calibrated.toml", tmp_path / "facts_table.md"
    code, printed, err = run(["calibrate", str(FACTS), "--out", str(out), "--table",
                              str(table), "--no-exact", "--json"], capsys)
    assert code == 0, err
    result = json.loads(printed)
    model = Aircraft.from_toml(out)
    for name, p in result["parameters"].items():
        assert coefficient(model, name) == p["value"]
    assert tomllib.loads(out.read_text())["name"] == "HP 115"
    assert "| fact | paper |" in table.read_text()
    assert same_state(Aircraft.from_toml(out), model)


@pytest.mark.parametrize(("text", "needle"), [
    ('[[fact]]\nname = "x"\nquantity = "bank_amplitude_deg"\nvalue = 30\ntolerance = 3\n'
     '[[free]]\nname = "n3[0]"\n', "needs alpha_deg"),
    ('[[fact]]\nname = "x"\nquantity = "colour"\nvalue = 1\ntolerance = 1\n'
     '[[free]]\nname = "n3[0]"\n', "quantity"),
    ('[[fact]]\nname = "x"\nquantity = "neutral_damping_alpha_deg"\nvalue = 19\n'
     'tolerance = 0\n[[free]]\nname = "n3[0]"\n', "tolerance"),
])
def test_bad_facts_files_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             text: str, needle: str) -> None:
    path = tmp_path / "facts.toml"
    path.write_text(text)
    code, _, err = run(["calibrate", str(path), "--out", str(tmp_path / "m.toml")], capsys)
    assert code == 2 and needle in err and "Traceback" not in err, err


def test_unknown_coefficient_names_are_refused() -> None:
    model = hp115id.load_aircraft()
    with pytest.raises(ParameterError, match="DERIVATIVE"):
        coefficient(model, "n2[0]")
    with pytest.raises(ParameterError, match="no beta"):
        coefficient(model, "l3[0]")
    with pytest.raises(ParameterError, match=r"variants\.NAME\.FIELD"):
        with_coefficients(model, {"variants.tunnel.side_force_scale": 1.0})
    assert coefficient(with_coefficients(model, {"n3[4]": 2.0}), "n3[4]") == 2.0


def _steady_beta(cycle: Any, t: np.ndarray) -> np.ndarray:
    """The exact orbit's sideslip over ``t``, by its Fourier series (a steady oscillation)."""
    beta = cycle.orbit.samples[0]
    c = np.fft.rfft(beta) / len(beta)
    k = np.arange(len(c))
    phase = np.exp(1j * np.outer(t + 0.37, k * 2 * np.pi / cycle.period_s))
    return np.asarray((phase @ (c * np.where(k == 0, 1, 2))).real)


def test_n3_from_observed_amplitudes_has_honest_standard_errors() -> None:
    """Steady oscillations of the model at 20, 22 and 25 deg (flight), 40 s of sideslip with
    0.1 deg of white noise, 50 seeds: the first-harmonic amplitude by harmonic regression with
    its standard error, then the level of n3 fitted on exact orbits from 1.5 times the truth.
    The 2-se interval covers the truth in 90-99 % of the seeds (measured on the calibrated
    model: 46 of 50; over 200 seeds 94.0 %, sd of z 1.05) and the scatter matches the
    standard errors."""
    from hp115id.limitcycle.record import steady_amplitude

    model = hp115id.load_aircraft()
    t = np.arange(0, 40.0 + 1e-9, 0.05)
    clean = {a: _steady_beta(hp115id.limit_cycles(model, a, "flight", "exact").stable, t)
             for a in (20.0, 22.0, 25.0)}
    z = []
    for seed in range(50):
        rng = np.random.default_rng(seed)
        facts = []
        for alpha, beta in clean.items():
            est = steady_amplitude(t, beta + 0.0017 * rng.standard_normal(len(t)))
            facts.append(Fact(name=f"beta at {alpha}", quantity="sideslip_amplitude_deg",
                              alpha_deg=alpha, value=np.degrees(est.amplitude),
                              tolerance=np.degrees(est.amplitude_sd)))
        cal = calibrate(model, facts, [FreeCoefficient(name="scale:n3", low=0.2, high=5.0)],
                        exact=False, find_conflicts=False, method="exact",
                        start={"scale:n3": 1.5})
        p = cal.parameters["scale:n3"]
        z.append((p["value"] - 1.0) / p["sd"])
    coverage = float(np.mean(np.abs(z) < 2))
    assert 0.90 <= coverage <= 0.99, coverage
    assert 0.7 < float(np.std(z)) < 1.4


def test_steady_amplitude_standard_error_matches_its_scatter() -> None:
    from hp115id.limitcycle.record import steady_amplitude

    cycle = hp115id.limit_cycles(hp115id.load_aircraft(), 22.0, "flight", "exact").stable
    t = np.arange(0, 40.0 + 1e-9, 0.05)
    beta = _steady_beta(cycle, t)
    assert steady_amplitude(t, beta).amplitude == pytest.approx(cycle.sigma_s_rad, rel=1e-7)
    rng = np.random.default_rng(4)
    fits = [steady_amplitude(t, beta + 0.0017 * rng.standard_normal(len(t)))
            for _ in range(200)]
    z = np.array([(f.amplitude - cycle.sigma_s_rad) / f.amplitude_sd for f in fits])
    assert 0.85 < z.std() < 1.15 and abs(z.mean()) < 0.25
    assert fits[0].frequency_hz == pytest.approx(cycle.frequency_hz, abs=5 * fits[0]
                                                 .frequency_sd_hz)


def test_cli_n3_from_the_bundled_growth_records(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    extrapolations = []
    for alpha in (20, 21, 23):
        out = tmp_path / f"e{alpha}.json"
        code, _, err = run(["extrapolate", f"data/raw/hp115/growth_flight_a{alpha}.csv",
                            "--out", str(out)], capsys)
        assert code == 0, err
        extrapolations += ["--observed", str(out)]
    code, printed, err = run(["calibrate", *extrapolations, "--free", "scale:n3=1.5:0.2:5",
                              "--method", "exact", "--no-exact", "--out",
                              str(tmp_path / "m.toml"), "--json"], capsys)
    assert code == 0, err
    p = json.loads(printed)["parameters"]["scale:n3"]
    assert abs(p["value"] - 1.0) < 2 * p["sd"] and p["start"] == 1.5
    code, _, err = run(["calibrate", "--out", str(tmp_path / "x.toml")], capsys)
    assert code == 2 and "--observed" in err
    code, _, err = run(["calibrate", *extrapolations, "--free", "n3[0]=a:0:1", "--out",
                        str(tmp_path / "x.toml")], capsys)
    assert code == 2 and "NAME[=START][:LOW:HIGH]" in err


def test_a_trial_model_without_an_oscillatory_dutch_roll_misses_its_facts() -> None:
    """An unbounded fit may step where the Dutch roll is not oscillatory (the point below,
    met by the fit of the test above): the facts on limit cycles there are missed, not an
    error that ends the fit."""
    from hp115id.calibration import _residuals

    model = hp115id.load_aircraft()
    fact = Fact(name="bank 21", quantity="bank_amplitude_deg", alpha_deg=21.0, value=30.0,
                tolerance=3.0)
    residual = _residuals(model, [fact], ["n1[0]", "l1[1]"])(np.array([-0.0242, 0.199]))
    assert residual.tolist() == [1e3]


@pytest.mark.parametrize("variant", ["flight", "simulator"])
def test_the_neutral_damping_alpha_is_where_the_dutch_roll_real_part_is_zero(
        hp115: Aircraft, variant: str) -> None:
    """Brent's root of the real part against 60 bisections of the same bracket, and the
    real part there is zero to rounding."""
    from hp115id.calibration import neutral_damping_alpha_deg

    def real_part(a: float) -> float:
        return hp115.at(alpha_deg=a, variant=variant).modes().dutch_roll.eigenvalue.real

    found = neutral_damping_alpha_deg(hp115, variant)
    lo, hi = found - 1.0, found + 1.0
    assert real_part(lo) < 0 < real_part(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if real_part(mid) < 0 else (lo, mid)
    assert found == pytest.approx(0.5 * (lo + hi), abs=2e-9)
