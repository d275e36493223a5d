"""Continuation of limit cycles in alpha from the Hopf point."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from hp115id.aircraft import Aircraft
from hp115id.dynamics import LateralDynamics
from hp115id.limitcycle.continuation import continue_branch
from hp115id.limitcycle.lateral import predict_exact
from tests.conftest import DEG, HP115_TOML


def test_flight_branch_from_hopf(hp115: Aircraft) -> None:
    branch = continue_branch(hp115, "flight", alpha_max_deg=26.0, points=60)
    f = branch.frame
    assert branch.hopf_alpha_deg == pytest.approx(19.0, abs=0.1)
    assert f.stable.all() and not branch.folds_deg
    # Supercritical Hopf: sigma^2 grows linearly with alpha - alpha_H near the Hopf point.
    near = f[f.alpha_deg < branch.hopf_alpha_deg + 0.8]
    slope = near.sigma_s_rad**2 / (near.alpha_deg - branch.hopf_alpha_deg)
    assert slope.max() / slope.min() < 1.25
    # Points on the branch are the exact orbits found independently.
    row = f.iloc[len(f) // 2]
    dyn = LateralDynamics.from_condition(hp115.at(row.alpha_deg * DEG, "flight"))
    (cycle,) = predict_exact(dyn).cycles
    assert row.sigma_s_rad == pytest.approx(cycle.sigma_s_rad, rel=1e-6)
    assert row.omega_s == pytest.approx(cycle.omega_s, rel=1e-8)


def subcritical_model() -> Aircraft:
    """n3 = -20 n1 (destabilising) and n5 = 600 n1 (stabilising): a subcritical Hopf."""
    raw = tomllib.loads(HP115_TOML.read_text())
    n1 = raw["sideslip"]["n"][0]
    raw["sideslip"]["n"] = [n1, [-20 * c for c in n1], [600 * c for c in n1]]
    return Aircraft.model_validate(raw)


def test_subcritical_branch_has_a_fold_with_stability_change() -> None:
    branch = continue_branch(subcritical_model(), "flight", alpha_max_deg=21.0, points=60)
    f = branch.frame
    assert len(branch.folds_deg) == 1
    fold = branch.folds_deg[0]
    assert fold < branch.hopf_alpha_deg - 0.3
    assert not f.stable.iloc[0]  # the small cycle below the Hopf point is unstable
    assert f.stable.iloc[-1]  # the large one beyond the fold is stable
    i_min = int(np.argmin(f.alpha_deg.to_numpy()))
    assert not f.stable.iloc[max(0, i_min - 3)] and f.stable.iloc[min(len(f) - 1, i_min + 3)]
    # Two exact cycles (unstable inside, stable outside) between the fold and the Hopf point.
    alpha = 0.5 * (fold + branch.hopf_alpha_deg)
    dyn = LateralDynamics.from_condition(subcritical_model().at(alpha * DEG, "flight"))
    cycles = sorted(predict_exact(dyn).cycles, key=lambda c: c.sigma_s_rad)
    assert [c.stable for c in cycles] == [False, True]
