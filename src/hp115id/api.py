"""The public API: what ``import hp115id`` offers.

Every function takes plain Python values and result objects and returns a result object with
``to_frame()``, ``plot()``, ``to_json(path)`` and ``ClassName.read(path)``. Angles are
keyword arguments with their unit in the name (``alpha_deg``); results hold SI units and
radians (``sigma_s_rad``, ``omega_s`` in rad/s). Errors a user can cause raise
:class:`hp115id.errors.HP115Error` subclasses whose message names the file or parameter.

Examples
--------
>>> import hp115id
>>> aircraft = hp115id.load_aircraft()
>>> cycles = hp115id.limit_cycles(aircraft, alpha_deg=21.0, variant="flight")
>>> round(float(np.degrees(cycles.stable.sigma_s_rad)), 1)
10.8
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.aircraft import Aircraft, FlightCondition
from hp115id.api_estimation import estimate as estimate  # re-exported: hp115id.estimate
from hp115id.api_estimation import validate as validate
from hp115id.errors import ParameterError
from hp115id.limitcycle.envelope import Extrapolation
from hp115id.limitcycle.lateral import LimitCycles
from hp115id.limitcycle.over_alpha import AlphaSweep
from hp115id.nonlinear.table_fits import StaticFits
from hp115id.records.timehistory import StaticTable, TimeHistory

LIMIT_CYCLE_METHODS = ("approx", "exact")


def bundled_aircraft_path() -> Path:
    """The HP 115 model file shipped inside the package."""
    from hp115id.aircraft import bundled_aircraft_path as bundled

    return bundled()


def load_aircraft(path: str | Path | None = None) -> Aircraft:
    """An aircraft model: the bundled HP 115 (``path=None``) or a model file of your own.

    Parameters
    ----------
    path : str or Path, optional
        A model TOML file (see the pipeline-file reference for its keys).

    Returns
    -------
    Aircraft
        ``aircraft.at(alpha_deg=..., variant=...)`` gives a :class:`FlightCondition`, with
        ``.modes()`` and ``.quartic()``.
    """
    return Aircraft.from_toml(bundled_aircraft_path() if path is None else path)


def _method(method: str) -> str:
    if method not in LIMIT_CYCLE_METHODS:
        raise ParameterError(f"method must be one of {', '.join(LIMIT_CYCLE_METHODS)}, "
                             f"got {method!r}")
    return method


def limit_cycles(aircraft: Aircraft | FlightCondition, alpha_deg: float | None = None,
                 variant: str = "flight", method: str = "approx") -> LimitCycles:
    """The Dutch-roll limit cycles at one trimmed angle of attack.

    Parameters
    ----------
    aircraft : Aircraft or FlightCondition
        The model (:func:`load_aircraft`), or one condition of it, possibly changed
        (``aircraft.at(alpha_deg=21).replace(n=[n1, n3])``: then ``alpha_deg`` and
        ``variant`` are the condition's).
    alpha_deg : float
        Trimmed angle of attack (deg), with an Aircraft.
    variant : str
        Model variant, ``"flight"`` or ``"simulator"`` (the paper's half side force).
    method : {"approx", "exact"}
        Averaging on the fourth-order equation (Eqs. 9-12) or exact periodic orbits of
        Eqs. (1a)-(1e) by shooting, started from the averaging prediction.

    Returns
    -------
    LimitCycles
        ``.cycles`` (each with ``sigma_s_rad``, ``omega_s``, ``stable``, ``amplitudes``,
        ``phases_deg``), ``.stable`` (the stable cycle or None), ``.exists``.
    """
    from hp115id.limitcycle.lateral import predict_approx, predict_exact

    predict = predict_exact if _method(method) == "exact" else predict_approx
    if isinstance(aircraft, FlightCondition):
        return predict(aircraft.dynamics())
    if alpha_deg is None:
        raise ParameterError("limit_cycles: give alpha_deg (or a FlightCondition)")
    return predict(aircraft.at(alpha_deg=alpha_deg, variant=variant).dynamics())


def sweep_alpha(aircraft: Aircraft, alpha_deg: Sequence[float] | np.ndarray,
                variant: str = "flight", method: str = "approx",
                progress: bool = False) -> AlphaSweep:
    """Limit cycles against trimmed alpha (the paper's Figs. 10 and 13).

    Parameters
    ----------
    aircraft : Aircraft
        The model.
    alpha_deg : array_like
        Trimmed angles of attack (deg).
    variant : str
        Model variant.
    method : {"approx", "exact"}
        Averaging or exact orbits.
    progress : bool
        Show a progress bar.

    Returns
    -------
    AlphaSweep
        One row per (alpha, cycle).
    """
    from hp115id.limitcycle.over_alpha import alpha_sweep

    alphas = np.radians(np.asarray(alpha_deg, dtype=float).ravel())
    if alphas.size == 0:
        raise ParameterError("alpha_deg: give at least one angle")
    for a in (alphas.min(), alphas.max()):
        aircraft.check_alpha(float(a))
    return alpha_sweep(aircraft, variant, alphas, _method(method), progress=progress)


def read_record(path: str | Path, format: str = "auto",
                map: Mapping[str, str] | None = None,
                units: Mapping[str, str] | None = None, dt_s: float | None = None,
                preset: str | None = None) -> TimeHistory:
    """Read a flight or simulator record into SI units on a uniform time base.

    Parameters
    ----------
    path : str or Path
        The raw file: unit-header CSV, WebPlotDigitizer JSON/CSV, FVSysID ``.asc``, MATLAB
        ``.mat``.
    format : str
        ``auto`` (by extension and content), ``csv``, ``wpd-json``, ``wpd-csv``, ``asc``,
        ``mat``.
    map : dict, optional
        Raw column (header, 1-based number or dataset name) -> standard channel.
    units : dict, optional
        Raw column or channel -> unit, where the file does not say.
    dt_s : float, optional
        Resample onto this step (s).
    preset : str, optional
        A known layout: ``"sidpac"`` reads SIDPAC's ``fdata`` by its standard channel
        numbering (no ``map`` needed). MATLAB v7.3 (HDF5) files are read too.

    Returns
    -------
    TimeHistory
    """
    from hp115id.records.ingest import IngestOptions, ingest_time_history

    options = IngestOptions(format=format, mapping=dict(map or {}), units=dict(units or {}),
                            dt_s=dt_s, preset=preset)
    return ingest_time_history(path, options)


def read_table(path: str | Path) -> StaticTable:
    """Read a static wind-tunnel table (``alpha[deg], beta[deg], CY, Cl, Cn``).

    Returns
    -------
    StaticTable
        ``alpha`` and ``beta`` in rad, body-axis coefficients.
    """
    from hp115id.records.ingest import IngestOptions, ingest_static_table

    return ingest_static_table(path, IngestOptions(format="static"))


def fit_static(table: StaticTable | str | Path, coefficient: str = "Cn",
               degree: int | str = "auto", constraints: Sequence[str] = ("n3>=1e-4",),
               joint_alpha_degree: int | None = None, bootstrap: int = 200,
               seed: int = 0) -> StaticFits:
    """Constrained odd-polynomial fits of a tunnel coefficient against sideslip (cvxpy).

    Parameters
    ----------
    table : StaticTable or path
        The tunnel table (:func:`read_table`).
    coefficient : {"Cn", "CY", "Cl"}
        Which coefficient.
    degree : {1, 3, 5, "auto"}
        Polynomial degree, or the lowest BIC.
    constraints : sequence of str
        Named constraints, e.g. ``"n3>=1e-4"``, ``"slope>=0[0:0.35]"``. The default keeps the
        cubic yawing moment positive (the paper's n_3 > 0); give ``()`` for none.
    joint_alpha_degree : int, optional
        Fit all alphas at once, each coefficient a polynomial in alpha of this degree.
    bootstrap : int
        Bootstrap resamples for the standard errors.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    StaticFits
    """
    from hp115id.nonlinear.table_fits import fit_joint, fit_per_alpha

    data = read_table(table) if not isinstance(table, StaticTable) else table
    if coefficient not in ("Cn", "CY", "Cl"):
        raise ParameterError(f"coefficient must be Cn, CY or Cl, got {coefficient!r}")
    cons = tuple(c for c in constraints if coefficient == "Cn" or not c.startswith("n"))
    if joint_alpha_degree is not None:
        if degree == "auto":
            raise ParameterError("joint_alpha_degree needs degree 1, 3 or 5")
        alphas = len(data.alphas_rad())
        if not 0 <= joint_alpha_degree < alphas:
            raise ParameterError(f"--joint-alpha-degree {joint_alpha_degree}: the table has "
                                 f"{alphas} alphas, so the degree in alpha must be 0 to "
                                 f"{alphas - 1}")
        fits = [fit_joint(data, coefficient, int(degree), joint_alpha_degree, cons, bootstrap,
                          seed)]
    else:
        fits = fit_per_alpha(data, coefficient, degree, cons, bootstrap, seed)
    return StaticFits(fits, data.provenance, {
        "coefficient": coefficient, "degree": str(degree), "constraints": list(cons),
        "joint_alpha_degree": joint_alpha_degree})


def extrapolate(record: TimeHistory | str | Path, channel: str = "beta",
                lowpass_hz: float | None = None) -> Extrapolation:
    """The terminal amplitude of a growing oscillation: sqrt(3) x the envelope at its
    inflection (the paper's rule), and a refined growth-law fit, with bootstrap sd.

    Parameters
    ----------
    record : TimeHistory or path
        A growing record (a path: a CSV with unit headers; simulated records add the true
        terminal amplitude from their sidecar).
    channel : str
        The channel whose envelope is extrapolated.
    lowpass_hz : float, optional
        Zero-phase low-pass before peak picking (default 3x the dominant frequency).

    Returns
    -------
    Extrapolation
        ``sigma_i``, ``t_i``, ``sigma_s_sqrt3``, ``sigma_s_refined`` and their sd.
    """
    import dataclasses

    from hp115id.limitcycle.envelope import extrapolate as extrapolate_samples
    from hp115id.limitcycle.record import dominant_frequency_hz, extrapolate_record

    if not isinstance(record, TimeHistory):
        return extrapolate_record(Path(record), channel, lowpass_hz)
    if channel not in record.frame:
        raise ParameterError(f"channel {channel!r} is not in the record (channels: "
                             f"{', '.join(record.channels)})")
    t = record.frame["time"].to_numpy(float)
    x = record.frame[channel].to_numpy(float)
    cutoff = lowpass_hz if lowpass_hz is not None else 3.0 * dominant_frequency_hz(t, x)
    result = extrapolate_samples(t, x, lowpass_hz=cutoff)
    return dataclasses.replace(result, meta={"record": str(record.provenance.get("source")),
                                             "channel": channel, "lowpass_hz": cutoff})


def design_input(controls: Sequence[str] = ("aileron", "rudder"),
                 band_hz: tuple[float, float] = (0.1, 1.5), duration_s: float = 20.0,
                 dt_s: float = 0.02, amplitude_deg: float | Sequence[float] = 2.0
                 ) -> Any:
    """Orthogonal phase-optimized multisine inputs, one per control (SIDPAC's ``mkmsswp``).

    Parameters
    ----------
    controls : sequence of str
        ``aileron``, ``rudder``, ``elevator``; each gets its own harmonics of 1/duration.
    band_hz : (float, float)
        Frequency band (Hz).
    duration_s, dt_s : float
        Record length and sample interval (s).
    amplitude_deg : float or sequence of float
        Largest deflection of each control (deg).

    Returns
    -------
    MultisineDesign
        ``.signals_rad``, ``.relative_peak_factors()``, ``.orthogonality()``, ``.write(csv)``.
    """
    from hp115id.input_design import design_multisine

    return design_multisine(controls, band_hz, duration_s, dt_s, amplitude_deg)


def propagate_uncertainty(aircraft: str | Path | Any | None = None, estimate: Any = None, *,
                          sources: Sequence[Mapping[str, Any]] | None = None,
                          alpha_deg: Sequence[float] | None = None,
                          variant: str = "flight", method: str = "approx", draws: int = 2000,
                          seed: int = 0, jobs: int | None = None, store: str | Path | None = None,
                          progress: bool = False, guess: Any = None,
                          parameters: Sequence[str] | None = None, level: float = 0.95,
                          theta: Any = None, inputs: Mapping[str, float] | None = None,
                          constants: Mapping[str, float] | None = None, record: Any = None,
                          scheduler: str | None = None) -> Any:
    """Carry the estimated derivatives' uncertainty to the limit cycle.

    Two forms. On the HP 115 (``aircraft`` a model file or None): Monte Carlo over the joint
    relative covariance of the ``sources`` (through averaging or exact orbits), beside the
    delta method; the divergence angle with its interval and the probability that a stable
    cycle exists. On any model (``aircraft`` an :class:`hp115id.Model`, ``estimate`` its
    :class:`EstimationResult`): the estimate's covariance through exact periodic orbits
    (:func:`hp115id.analysis.uncertainty.propagate_orbit_uncertainty`: delta method and
    Monte Carlo, the probability of a stable cycle).

    Parameters
    ----------
    aircraft : path, Model or None
        The nominal HP 115 model file (default: the bundled one), or a model of your own.
    estimate : EstimationResult or path
        With a Model: the estimates and their covariance.
    sources : sequence of dict
        HP 115: each ``{"estimate": FILE, "parameters": [...]}`` (an estimate result) or
        ``{"fit": FILE, "parameters": [...], "alpha_deg": A}`` (a fits file), as
        ``[[uncertainty.sources]]``.
    alpha_deg : sequence of float
        HP 115: where the cycle is predicted (deg).
    variant : str
        HP 115: model variant.
    method : {"approx", "exact"}
        HP 115: averaging or exact orbits.
    draws : int
        Monte Carlo draws (HP 115: at least 2; a Model: 0 for the delta method alone).
    seed : int
        Root seed.
    jobs : int, optional
        Worker processes (joblib).
    store : path, optional
        HP 115: a JSON-lines file the draws stream to (an interrupted run resumes from it).
    progress : bool
        Show a progress bar.
    guess, parameters, level, theta, inputs, constants, record, scheduler
        A Model: the nominal orbit's guess, the parameters drawn, the intervals' probability,
        the other parameters' values, the inputs held, constants or the record they read, a
        dask scheduler.

    Returns
    -------
    UncertaintyResult or OrbitUncertainty
    """
    from hp115id.model import Model

    if isinstance(aircraft, Model):
        from hp115id.analysis.uncertainty import propagate_orbit_uncertainty

        if estimate is None:
            raise ParameterError("propagate_uncertainty(model, estimate): give the estimate "
                                 "(an EstimationResult or its file)")
        return propagate_orbit_uncertainty(aircraft, estimate, guess, parameters, draws, seed,
                                           level, theta, inputs, constants, record,
                                           jobs=jobs, scheduler=scheduler, progress=progress)
    if sources is None or alpha_deg is None:
        raise ParameterError("propagate_uncertainty on the HP 115: give sources= and "
                             "alpha_deg= (or a Model and its estimate)")
    from hp115id.parallel import backend_for
    from hp115id.uncertainty import UncertaintyStudy, distribution_from

    dist = distribution_from(list(sources))
    study = UncertaintyStudy(Path(aircraft or bundled_aircraft_path()), variant, dist,
                             [float(a) for a in alpha_deg], _method(method), seed)
    backend = backend_for(jobs, None)
    study.run(draws, backend, store=Path(store) if store else None, progress=progress)
    return study.result()


__all__ = ["bundled_aircraft_path", "design_input", "estimate", "extrapolate", "fit_static",
           "limit_cycles",
           "load_aircraft", "propagate_uncertainty", "read_record", "read_table",
           "sweep_alpha"]


def calibrate(facts: str | Path | Any, aircraft: Aircraft | str | Path | None = None,
              exact: bool = True) -> Any:
    """Fit a model's free sideslip coefficients to stated facts (the paper's: neutral damping
    at 19 deg in flight, 0.4 Hz, +-30 deg of bank at 21 deg, ...).

    Parameters
    ----------
    facts : path or FactsFile
        A facts TOML (``[[fact]]`` with quantity, alpha_deg, variant, value, tolerance, quote,
        where; ``[[free]]`` with name, low, high: see :mod:`hp115id.calibration`), or one read.
    aircraft : Aircraft or path, optional
        The starting model (default: the bundled HP 115).
    exact : bool
        Check the calibrated model's cycle facts on exact periodic orbits too.

    Returns
    -------
    Calibration
        ``.aircraft`` (the calibrated model; ``.to_toml_text()`` writes it), ``.parameters``
        (start, value, sd per coefficient), ``.correlation``, ``.facts`` (per fact the stated
        value, the model's before and after, the residual in tolerances) and ``.conflicts``.
    """
    from hp115id.calibration import FactsFile
    from hp115id.calibration import calibrate as fit

    model = aircraft if isinstance(aircraft, Aircraft) else load_aircraft(aircraft)
    facts_file = facts if isinstance(facts, FactsFile) else FactsFile.read(facts)
    return fit(model, facts_file, exact=exact)


def coupling_study(aircraft: Aircraft | str | Path | None = None, alpha_deg: float = 21.0,
                   variant: str = "flight", duration_s: float = 500.0) -> Any:
    """What the averaging theory leaves out (paper Fig. 13): the model flown with finite
    attitude, speed, alpha and q (:mod:`hp115id.coupled`), their effects added one at a time,
    each steady sideslip amplitude against the exact orbit of the paper's equations.

    Parameters
    ----------
    aircraft : Aircraft or path, optional
        The model (default: the bundled HP 115).
    alpha_deg : float
        Trimmed angle of attack, above the divergence.
    variant : str
        Model variant.
    duration_s : float
        Length of each run (s).

    Returns
    -------
    CouplingStudy
        ``.to_frame()`` (a row per case, the theory first), ``.plot()``, ``.to_json()``.
    """
    from hp115id.coupling_effects import coupling_study as study

    model = aircraft if isinstance(aircraft, Aircraft) else load_aircraft(aircraft)
    return study(model, math.radians(alpha_deg), variant, duration_s)
