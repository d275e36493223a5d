"""Output error, EKF and filter error on real and published flight data (SIDPAC Twin Otter,
FVSysID ATTAS and turbulence case). Skipped, with the reason, when the reference data are
absent (they are never copied into the repository)."""

from __future__ import annotations

from typing import Any

import pytest

from hp115id.estimation.run import run_estimate
from hp115id.pipeline_config import PipelineConfig
from tests.conftest import ROOT, reference_data_dir

REF = reference_data_dir()


def needs(folder: str) -> pytest.MarkDecorator:
    return pytest.mark.skipif(not (REF / folder).is_dir(),
                              reason=f"reference data {folder} not found under {REF} "
                                     "(set HP115ID_REFERENCE_DATA)")


@pytest.fixture(autouse=True)
def _reference_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HP115ID_REFERENCE_DATA", str(REF))


@needs("sidpac-twin-otter-lateral")
def test_twin_otter_output_error_from_equation_error_predicts_maneuver_14() -> None:
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    oe = run_estimate(cfg, "oe")
    ee = run_estimate(cfg, "ee")
    assert oe.converged and oe.extra["noise_rule"] == "sidpac"
    assert oe.extra["noise_updates"] >= 2
    for output, stats in oe.fit.items():
        assert stats["r2"] > 0.98, output
    # Output error improves on equation error's starting point: every derivative moves by
    # less than 10 of equation error's corrected standard errors (no runaway) ...
    for name, p in oe.estimates.items():
        if name in ee.estimates and not name.endswith("_0"):
            assert abs(p["value"] - ee.estimates[name]["value"]) < \
                10 * ee.estimates[name]["se_corrected"], name
    # ... and predicts maneuver 14 with only the biases re-estimated, nearly as well as it
    # fits maneuver 17.
    prediction = oe.extra["predictions"]["totter_f1_014"]
    for output, stats in prediction.items():
        assert stats["rms"] < 1.5 * oe.fit[output]["rms"], output
        assert stats["r2"] > 0.95, output
    # SIDPAC's stopping rule against full convergence: estimates move, by a few se at most.
    moved = oe.extra["noise_rule_comparison"]["difference_in_se"]
    assert 0.5 < max(abs(v) for v in moved.values()) < 5
    # Coloured residuals: the corrected bounds are larger, as for equation error (2.5-3.7x).
    ratios = [p["se_corrected"] / p["se"] for n, p in oe.estimates.items()
              if n in ee.estimates]
    assert min(ratios) > 1.5


@needs("sidpac-twin-otter-lateral")
def test_twin_otter_ekf_agrees_with_output_error() -> None:
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    oe = run_estimate(cfg, "oe")
    ekf = run_estimate(cfg, "ekf")
    for name in ("CY_beta", "Cl_beta", "Cl_p", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr"):
        a, b = oe.estimates[name], ekf.estimates[name]
        assert abs(a["value"] - b["value"]) < 3 * max(a["se_corrected"], b["se"]), name


@needs("fvsysid-attas-lateral")
def test_attas_output_error_converges_and_fits() -> None:
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "attas.toml")
    oe = run_estimate(cfg, "oe")
    assert oe.converged and len(oe.estimates) == 22
    for output, stats in oe.fit.items():
        assert stats["r2"] > 0.95, output
    # Signs a flight-dynamics engineer expects: roll damping, aileron power, weathercock.
    assert oe.estimates["Lp"]["value"] < 0 and oe.estimates["Lda"]["value"] < 0
    assert oe.estimates["Nbeta"]["value"] > 0 and oe.estimates["Nr"]["value"] < 0


@needs("fvsysid-simulated-lateral-turbulence")
def test_turbulence_case_output_error_against_filter_error_and_ekf() -> None:
    """The book's showcase: output error is pulled away by the turbulence; filter error and
    the EKF (with filter error's process noise) agree with each other."""
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "fvsysid_turbulence.toml")
    oe = run_estimate(cfg, "oe")
    fem = run_estimate(cfg, "fem")
    ekf = run_estimate(cfg, "ekf")
    assert fem.converged
    primary = ("Lp", "Lda", "Np", "Nr", "Ndr", "Yv")
    for name in primary:
        f, e = fem.estimates[name], ekf.estimates[name]
        assert abs(f["value"] - e["value"]) < 3 * max(f["se"], e["se"]), name
    far = [n for n in primary if abs(oe.estimates[n]["value"] - fem.estimates[n]["value"])
           > 3 * max(oe.estimates[n]["se"], fem.estimates[n]["se"])]
    assert len(far) >= 3, far


@needs("fvsysid-simulated-lateral-turbulence")
def test_turbulence_case_fourier_regression_agrees_with_filter_error() -> None:
    """Fourier-transform regression, an equation-error method, is not pulled by the
    turbulence: on the record's noise-free pdot, rdot and ay it returns the simulation's
    derivatives. Filter error by the exact likelihood (the section's form), with each
    measurement sd at its floor, converges and lies within two of its standard errors of
    them on every derivative (measured: 0.06 at most), where output error misses some by more
    than ten of its own."""
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "fvsysid_turbulence.toml")
    result = run_estimate(cfg, "fem")
    fem = result.estimates
    ftr = run_estimate(cfg, "ftr").estimates
    oe = run_estimate(cfg, "oe").estimates
    assert result.converged and result.extra["likelihood"] == "exact"
    assert result.extra["at_floor"] == ["pdot", "rdot", "ay", "p", "r"]
    assert "at its floor" in " ".join(result.extra["warnings"])
    derivatives = [n for n in fem if n[0] in "LNY" and not n.startswith("bias")]
    assert len(derivatives) == 15
    for name in derivatives:
        f, e = fem[name], ftr[name]
        assert e["se_corrected"] < 1e-4 * abs(e["value"]), name  # an exact regression
        assert abs(e["value"] - f["value"]) < 2 * f["se"], name
    assert max(abs(oe[n]["value"] - ftr[n]["value"]) / oe[n]["se"] for n in derivatives) > 10
    for state in ("p", "r"):  # determined, not run away
        q = fem[f"q_{state}"]
        assert 0 < q["se"] < 0.1 * q["value"] < 0.05, state


@needs("fvsysid-simulated-lateral-turbulence")
def test_turbulence_case_relaxed_filter_error_with_and_without_the_gain_bound() -> None:
    """The relaxed form holds the measurement sd at its second-difference value, near zero on
    this noise-free record. Unbounded, its intensities run away until the filter follows p
    and r (diag(K C) of the filter at 1, said), above the exact form's; held to diag(K C) <= 1
    they stop at the bound, below the exact form's, and the result says which states are
    there. Where a runaway stops is not determined (the likelihood is flat beyond the point
    where the filter follows): 1.6 to above 1.9 on q_r measured on different processors, so
    the test asks for the runaway's definition (the filter follows), not a multiple."""
    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "fvsysid_turbulence.toml")
    section = cfg.estimate.fem
    assert section is not None
    cfg.estimate.fem = section.model_copy(update={"likelihood": "relaxed"})
    bounded = run_estimate(cfg, "fem")
    cfg.estimate.fem = section.model_copy(update={"likelihood": "relaxed",
                                                  "gain_bound": "none"})
    free = run_estimate(cfg, "fem")
    exact = run_estimate(PipelineConfig.from_toml(ROOT / "pipelines" / "fvsysid_turbulence.toml"),
                         "fem").estimates
    assert bounded.converged and free.converged
    assert bounded.extra["gain_bound"]["at_bound"] == ["p", "r"]
    for state in ("p", "r"):
        assert bounded.extra["gain_bound"]["kc_fvsysid"][state] == pytest.approx(1.0, abs=1e-6)
        assert bounded.estimates[f"q_{state}"]["value"] < exact[f"q_{state}"]["value"]
        assert free.estimates[f"q_{state}"]["value"] > exact[f"q_{state}"]["value"]
        assert free.extra["gain_bound"]["kc_filter"][state] > 0.99
    assert "follows the measured p, r" in " ".join(free.extra["warnings"])
    assert "stops at the gain bound" in " ".join(bounded.extra["warnings"])


@needs("sidpac-twin-otter-lateral")
def test_compiled_simulations_give_the_reference_twin_otter_estimates() -> None:
    """Output error on Twin Otter maneuver 17: numba's recursion gives numpy's estimates and
    standard errors to 1e-6 relative."""
    from hp115id.estimation.output_error import StateSpaceOutputError
    from hp115id.estimation.run import load_record, run_estimate

    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    frame = load_record(cfg, "totter_f1_017").frame
    start = {k: p["value"] for k, p in run_estimate(cfg, "ee").estimates.items()}
    oe_cfg = cfg.estimate.oe
    assert oe_cfg is not None and oe_cfg.model is not None
    spec = cfg.model_spec(oe_cfg.model, "estimate.oe.model")
    fits = {kernel: StateSpaceOutputError(spec, None, oe_cfg.per_record, start,
                                          noise_rule="sidpac", kernel=kernel).fit(frame)
            for kernel in ("compiled", "reference")}
    for name, value in fits["reference"].params_.items():
        assert fits["compiled"].params_[name] == pytest.approx(value, rel=1e-6), name
        assert fits["compiled"].stderr_[name] == pytest.approx(
            fits["reference"].stderr_[name], rel=1e-6), name


@needs("sidpac-twin-otter-lateral")
def test_twin_otter_filter_error_by_the_exact_likelihood() -> None:
    """The section's form, the exact likelihood (measurement sd estimated too, with its
    floor), on maneuver 17: converges to finite process-noise densities, each determined to
    10 %, and puts the yawing-moment derivatives within two of its se of the relaxed filter
    error's (bounded or not): the process noise that moves them away from output error is
    not an artefact of either form. The evidence for the exact form: on maneuver 14, which
    none was fitted to, it predicts the sideslip, the yaw rate and ay better than the relaxed
    form held to the gain bound (measured 2.56 against 2.67 mrad, 3.32 against 3.55 mrad/s,
    0.0757 against 0.0781 m/s^2), and its intensities are determined where the bounded
    form's sit on the bound. The unbounded form runs until the filter follows p and r; on
    some processors its q_p's information became exactly zero on the way (q_p^2 = 1.3e4)
    and the fit ended in a singular information matrix: such a parameter is now held while
    the others converge (tests/test_gain_bound.py)."""
    import hp115id
    from hp115id.estimation.run import load_record

    cfg = PipelineConfig.from_toml(ROOT / "pipelines" / "twin_otter.toml")
    section = cfg.estimate.fem
    assert section is not None and section.likelihood == "exact"
    earlier: dict[str, Any] = {}
    exact = run_estimate(cfg, "fem", earlier=earlier)
    cfg.estimate.fem = section.model_copy(update={"likelihood": "relaxed"})
    bounded = run_estimate(cfg, "fem", earlier=earlier)
    cfg.estimate.fem = section.model_copy(update={"likelihood": "relaxed",
                                                  "gain_bound": "none"})
    free = run_estimate(cfg, "fem", earlier=earlier)
    assert exact.converged and exact.extra["likelihood"] == "exact"
    e = exact.estimates
    for state in ("beta", "p", "r"):
        q = e[f"q_{state}"]
        assert 0 < q["se"] < 0.1 * q["value"], state
    for relaxed in (bounded, free):
        for name in ("Cn_beta", "Cn_p", "Cn_r"):
            assert abs(e[name]["value"] - relaxed.estimates[name]["value"]) < 2 * e[name]["se"]
    assert bounded.extra["gain_bound"]["at_bound"] == ["p", "r"]
    for state in ("p", "r"):   # unbounded, the filter follows them (said), wherever it stops
        assert free.extra["gain_bound"]["kc_filter"][state] > 0.99
    assert "follows the measured p, r" in " ".join(free.extra["warnings"])
    oe = cfg.estimate.oe
    assert oe is not None
    rms = hp115id.validate({"exact": exact, "bounded": bounded},
                           load_record(cfg, "totter_f1_014"), str(oe.model),
                           per_record=oe.per_record, pipeline=ROOT / "pipelines" /
                           "twin_otter.toml").to_frame().set_index("estimates")
    for column in ("rms beta [rad]", "rms r [rad/s]", "rms ay [m/s²]"):
        assert rms.loc["exact", column] < rms.loc["bounded", column], column
