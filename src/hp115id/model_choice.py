"""Which model do the records support? Fig. 13's question asked the other way round.

Fig. 13 flies the paper's equations and the coupled ones (:mod:`hp115id.coupled`) and compares
their limit cycles. Here the records made with the coupled equations (the bundled
``coupled_*``) are identified twice: with the coupled equations written as a model file
(``pipelines/hp115_coupled_model.toml``, a nonlinear :class:`hp115id.Model`) and with the
paper's Eqs. (1a)-(1e) (:func:`hp115id.estimation.hp115_model.hp115_spec`). Each estimates
n1, n3, l1 and the initial sideslip by output error (RK4 with the exact sensitivities for the
model file, the integrating-factor RK4 for the paper's). On a 300-s oscillation output
error's cost is so sharp in the frequency (l1 sets it through the inertia coupling) that it
must start within about a per cent: the paper's model starts from the augmented-state EKF's
estimates on it (the filter, sequential, needs no such luck), and the model file from the
paper's model's output-error estimates (a continuation from the simpler model, whose fit
matches the records' frequency: on every bundled record it reaches the optimum the model
file's own EKF led to, within 1e-4 standard errors, without the EKF's compilation). Both
start from the same round numbers (the model file's ``start``), never from the truth.

The answer: the records support the model that made them. The coupled model finds n1, n3 and
l1 within two of its standard errors on every record; the paper's model, to make the same
motion, needs n3 four to eight times the truth.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id.aircraft import Aircraft
from hp115id.records.sidecars import simulated_record_meta
from hp115id.results import Result

#: The parameters both models estimate (their values at the record's trimmed alpha).
PARAMETERS = ("n1", "n3", "l1")
#: Outputs both models fit.
OUTPUTS = ("beta", "p", "r", "phi", "ay")
MODELS = ("coupled", "paper")


@dataclass(frozen=True, repr=False)
class ModelSupport(Result):
    """The coupled records identified with both models (:func:`model_support`).

    Attributes
    ----------
    estimates : pandas.DataFrame
        One row per record, model and parameter: ``record``, ``alpha_deg``, ``variant``,
        ``model`` (``coupled`` or ``paper``), ``parameter``, ``value``, ``se``, ``truth``,
        ``z`` (estimate minus truth in standard errors), ``ratio`` (estimate over truth).
    fits : pandas.DataFrame
        One row per record and model: ``record``, ``model``, ``iterations``, ``converged``,
        ``rms_<output>`` (residual rms), ``log_likelihood`` (Gaussian, with the estimated
        noise variances), ``samples``.
    t_end_s : float
        The records' window (from 0).
    """

    estimates: pd.DataFrame
    fits: pd.DataFrame
    t_end_s: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON object: both tables as lists of rows."""
        return {"t_end_s": self.t_end_s,
                "estimates": self.estimates.to_dict(orient="records"),
                "fits": self.fits.to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """One row per record and parameter: the truth, each model's estimate with its
        standard error, and the likelihood ratio of the two fits."""
        wide = self.estimates.pivot_table(index=["record", "alpha_deg", "variant", "parameter",
                                                 "truth"], columns="model",
                                          values=["value", "se", "z"], sort=False)
        wide.columns = [f"{column[1]}_{column[0]}" for column in wide.columns]
        wide = wide.reset_index()
        ll = self.fits.pivot(index="record", columns="model", values="log_likelihood")
        wide["log_likelihood_ratio"] = wide["record"].map(ll["coupled"] - ll["paper"])
        order = ["record", "alpha_deg", "variant", "parameter", "truth", "coupled_value",
                 "coupled_se", "coupled_z", "paper_value", "paper_se", "paper_z",
                 "log_likelihood_ratio"]
        return wide[order]

    def plot(self, ax: Any = None) -> Any:
        """Each parameter's error (per cent of the truth), by record, for both models (2 se
        bars)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, axes = plt.subplots(1, len(PARAMETERS), figsize=(9, 3.4), sharey=True)
        else:
            axes = np.atleast_1d(ax)
        records = list(dict.fromkeys(self.estimates["record"]))
        y = np.arange(len(records))
        for a, name in zip(axes, PARAMETERS, strict=False):
            for k, (model, colour) in enumerate((("coupled", "C0"), ("paper", "C3"))):
                rows = self.estimates[(self.estimates["parameter"] == name)
                                      & (self.estimates["model"] == model)].set_index("record")
                rows = rows.loc[records]
                a.errorbar(100 * (rows["ratio"] - 1), y + (0.15 if k else -0.15),
                           xerr=200 * rows["se"] / rows["truth"].abs(), fmt="o", ms=4,
                           color=colour, label=f"{model} model" if name == "n1" else None)
            a.axvline(0.0, color="k", lw=0.8)
            a.set_xlabel(f"{name}: estimate - truth [% of truth]")
            a.grid(True, alpha=0.3)
        axes[0].set_yticks(y, [r.replace("coupled_", "") for r in records], fontsize=8)
        axes[0].invert_yaxis()
        axes[0].legend(fontsize=7, loc="lower left")
        axes[0].figure.suptitle("Records of the coupled equations identified with the coupled "
                                "model file and with the paper's model (cf. Fig. 13)",
                                fontsize=9)
        axes[0].figure.tight_layout()
        return axes[0].figure

    def __repr__(self) -> str:
        worst = self.estimates.groupby("model")["z"].apply(lambda z: float(np.max(np.abs(z))))
        return (f"ModelSupport({self.fits['record'].nunique()} records: largest |z| coupled "
                f"{worst.get('coupled', float('nan')):.2f}, paper "
                f"{worst.get('paper', float('nan')):.1f})")


def _fit_paper(spec: Any, frame: pd.DataFrame, start: Mapping[str, float],
               measurement_sd: Mapping[str, float]) -> Any:
    """The paper's model: the EKF on the three parameters, then output error from its
    estimates."""
    from hp115id.estimation.ekf import ExtendedKalmanEstimator
    from hp115id.estimation.output_error import StateSpaceOutputError

    prior = {"n1": 0.02, "n3": 1.0, "l1": 0.1}
    ekf = ExtendedKalmanEstimator(spec, list(PARAMETERS), dict(start), prior,
                                  dict(measurement_sd)).fit(frame)
    return StateSpaceOutputError(spec, [*PARAMETERS, "beta0"], (), {**start, **ekf.params_},
                                 hold="zoh").fit(frame)


def _fit_coupled(model: Any, frame: pd.DataFrame, start: Mapping[str, float],
                 paper: Any) -> Any:
    """The model file: output error from the paper's model's estimates of the three
    parameters (the module docstring says why)."""
    from hp115id.estimation.output_error import StateSpaceOutputError

    begun = {**start, **{name: paper.params_[name] for name in PARAMETERS}}
    return StateSpaceOutputError(model, [*PARAMETERS, "beta0"], (), begun,
                                 hold="linear").fit(frame)


def model_support(aircraft: Aircraft, records: Sequence[str | Path], model_file: str | Path,
                  model_name: str = "hp115_coupled", t_end_s: float = 300.0,
                  progress: bool = False) -> ModelSupport:
    """Identify each record with the model file's model and with the paper's.

    Parameters
    ----------
    aircraft : Aircraft
        The model the records were made with (their truth, and the paper's model).
    records : sequence of path
        Records of the coupled equations (CSV with their JSON sidecars, which give the trimmed
        alpha, the variant and the noise levels).
    model_file : path
        The TOML file with the coupled equations (``[models.NAME]``).
    model_name : str
        Its section.
    t_end_s : float
        The window of every record, from 0 (s).
    progress : bool
        A tqdm bar over the records.
    """
    from tqdm import tqdm

    from hp115id.estimation.hp115_model import hp115_spec
    from hp115id.model import Model
    from hp115id.records.ingest import ingest_time_history

    coupled = Model.from_file(model_file, model_name)
    start = {k: v for k, v in coupled.start.items() if k in PARAMETERS}
    estimates, fits = [], []
    for path in tqdm([Path(r) for r in records], desc="coupled records", disable=not progress,
                     leave=False):
        meta = simulated_record_meta(path, noise=True)
        fc = aircraft.at(math.radians(float(meta["alpha_deg"])), str(meta["variant"]))
        frame = ingest_time_history(path).frame
        frame = frame[frame["time"] <= t_end_s].reset_index(drop=True)
        truth = {"n1": float(fc.n[0]), "n3": float(fc.n[1]), "l1": float(fc.l[0])}
        sd = {o: float(meta["noise_std"][o]) for o in OUTPUTS}
        side = {"side_scale": aircraft.variant(str(meta["variant"])).side_force_scale}
        paper = _fit_paper(hp115_spec(fc), frame, start, sd)
        for label, fitted in (("coupled", _fit_coupled(coupled, frame, {**start, **side}, paper)),
                              ("paper", paper)):
            assert fitted.fit_ is not None
            for name in PARAMETERS:
                value, se = fitted.params_[name], fitted.stderr_[name]
                estimates.append({"record": path.stem, "alpha_deg": float(meta["alpha_deg"]),
                                  "variant": meta["variant"], "model": label,
                                  "parameter": name, "value": value, "se": se,
                                  "truth": truth[name], "z": (value - truth[name]) / se,
                                  "ratio": value / truth[name]})
            residuals = fitted.fit_.residuals[0]
            variance = np.mean(residuals**2, axis=1)
            samples = residuals.shape[1]
            fits.append({"record": path.stem, "model": label,
                         "iterations": fitted.fit_.iterations,
                         "converged": fitted.fit_.converged, "samples": samples,
                         "log_likelihood": float(-0.5 * samples * np.sum(
                             np.log(2 * math.pi * variance) + 1.0)),
                         **{f"rms_{o}": float(math.sqrt(v))
                            for o, v in zip(fitted.outputs_, variance, strict=True)}})
    return ModelSupport(pd.DataFrame(estimates), pd.DataFrame(fits), float(t_end_s))
