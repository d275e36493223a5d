"""What the averaging theory leaves out, one effect at a time: the coupled equations
(:mod:`hp115id.coupled`) flown with their effects added in turn, each steady sideslip
amplitude against the exact orbit of the paper's equations (the "why" of Fig. 13)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from hp115id.aircraft import Aircraft
from hp115id.coupled import CoupledDynamics, Longitudinal
from hp115id.errors import ParameterError
from hp115id.results import Result

#: The cases of :func:`coupling_study`: label -> the :class:`Longitudinal` changes.
COUPLING_CASES: dict[str, dict[str, Any]] = {
    "finite attitude, free speed, alpha and q": {"inertial_coupling": False,
                                                 "aerodynamic_coupling": False},
    "+ lateral coefficients at alpha(t), V(t)": {"inertial_coupling": False},
    "+ inertial coupling (all effects)": {},
    "all effects, short period 0.3 Hz": {"short_period_hz": 0.3},
    "all effects, short period 1.0 Hz": {"short_period_hz": 1.0},
}


@dataclass(frozen=True, repr=False)
class CouplingStudy(Result):
    """Steady sideslip amplitudes of the coupled equations with their effects added one at a
    time, against the exact orbit of the paper's equations (:func:`coupling_study`).

    Attributes
    ----------
    alpha_deg : float
        Trimmed angle of attack.
    variant : str
        Model variant.
    theory_sigma_rad : float
        First-harmonic sideslip amplitude of the exact orbit of Eqs. (1a)-(1e).
    cases : pandas.DataFrame
        One row per case: ``case``, ``sigma_rad`` and ``sigma_sd_rad`` (first harmonic of the
        last 60 s), ``drift_pct`` (that amplitude against the 60 s before: how steady it is),
        ``frequency_hz``, ``alpha_half_range_deg`` (alpha's oscillation), ``over_theory``.
    theory_frequency_hz : float
        The exact orbit's frequency.
    """

    alpha_deg: float
    variant: str
    theory_sigma_rad: float
    theory_frequency_hz: float
    cases: pd.DataFrame

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (``hp115id coupling-study --json``)."""
        return {"alpha_deg": self.alpha_deg, "variant": self.variant,
                "theory_sigma_rad": self.theory_sigma_rad,
                "theory_frequency_hz": self.theory_frequency_hz,
                "cases": self.cases.to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """The cases in degrees, the theory first."""
        theory = {"case": "paper's equations (exact orbit)",
                  "sideslip_deg": math.degrees(self.theory_sigma_rad), "sideslip_sd_deg": 0.0,
                  "frequency_hz": self.theory_frequency_hz, "drift_pct": 0.0,
                  "alpha_half_range_deg": 0.0, "over_theory": 1.0}
        cases = self.cases.assign(sideslip_deg=np.degrees(self.cases["sigma_rad"]),
                                  sideslip_sd_deg=np.degrees(self.cases["sigma_sd_rad"]))
        rows = cases[list(theory)].to_dict(orient="records")
        return pd.DataFrame([theory, *rows])

    def plot(self, ax: Any = None) -> Any:
        """Bars of the steady amplitude per case, the theory's as a line."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.6))
        frame = self.to_frame().iloc[1:]
        y = np.arange(len(frame))
        ax.barh(y, frame["sideslip_deg"], xerr=2 * frame["sideslip_sd_deg"], color="C4",
                label="coupled equations, steady amplitude (2 sd)")
        ax.axvline(math.degrees(self.theory_sigma_rad), color="k", ls="--",
                   label="paper's equations, exact orbit")
        ax.set_yticks(y, frame["case"], fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel("sideslip amplitude [deg] (first harmonic)")
        ax.set_title(f"What the theory leaves out, {self.variant} at {self.alpha_deg:g} deg "
                     "(cf. paper Fig. 13)", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
        ax.grid(True, axis="x", alpha=0.3)
        return ax.figure

    def __repr__(self) -> str:
        ratios = ", ".join(f"{r:.2f}" for r in self.cases["over_theory"])
        return (f"CouplingStudy({self.variant} at {self.alpha_deg:g} deg: theory "
                f"{math.degrees(self.theory_sigma_rad):.2f} deg, cases / theory {ratios})")


def coupling_study(aircraft: Aircraft, alpha_rad: float, variant: str = "flight",
                   duration_s: float = 500.0, progress: bool = False) -> CouplingStudy:
    """Fly the coupled equations with their effects added one at a time (and two other short
    periods), each from 0.6 of the theory's amplitude until steady; the steady amplitude of
    each against the exact orbit of the paper's equations. Each case is flown as a compiled
    model (:meth:`hp115id.coupled.CoupledDynamics.fly`, RK4 at 0.0125 s): its steady
    amplitudes agree with DOP853's on the Python right-hand side at rtol 1e-8 to 1e-7, in a
    tenth of the time.

    Parameters
    ----------
    aircraft : Aircraft
        The model.
    alpha_rad : float
        Trimmed angle of attack (above the divergence: a stable cycle must exist).
    variant : str
        Model variant.
    duration_s : float
        Length of each run (s); the amplitude is that of its last 60 s.
    progress : bool
        A tqdm bar over the cases.
    """
    from tqdm import tqdm

    from hp115id.limitcycle.lateral import predict_exact
    from hp115id.limitcycle.record import steady_amplitude

    if duration_s < 180.0:
        raise ParameterError(f"duration_s must be >= 180 s (the last 120 s are measured), "
                             f"got {duration_s!r}")
    cycle = predict_exact(aircraft.at(alpha_rad, variant).dynamics()).stable
    if cycle is None:
        raise ParameterError(f"no stable limit cycle of the paper's equations at "
                             f"{math.degrees(alpha_rad):g} deg ({variant}): nothing to compare")
    rows = []
    for label, changes in tqdm(COUPLING_CASES.items(), desc="coupling cases",
                               disable=not progress, leave=False):
        rec = CoupledDynamics(aircraft, alpha_rad, variant, Longitudinal(**changes)).fly(
            duration_s, 0.1, beta0_rad=0.6 * cycle.sigma_s_rad)
        last = rec[rec.time >= duration_s - 60.0]
        before = rec[(rec.time >= duration_s - 120.0) & (rec.time < duration_s - 60.0)]
        steady = steady_amplitude(last.time.to_numpy(), last.beta.to_numpy())
        earlier = steady_amplitude(before.time.to_numpy(), before.beta.to_numpy())
        rows.append({"case": label, "sigma_rad": steady.amplitude,
                     "drift_pct": 100 * (steady.amplitude / earlier.amplitude - 1),
                     "sigma_sd_rad": steady.amplitude_sd, "frequency_hz": steady.frequency_hz,
                     "alpha_half_range_deg": math.degrees(float(last.alpha.max()
                                                                - last.alpha.min())) / 2,
                     "over_theory": steady.amplitude / cycle.sigma_s_rad})
    return CouplingStudy(math.degrees(alpha_rad), variant, cycle.sigma_s_rad,
                         cycle.frequency_hz, pd.DataFrame(rows))
