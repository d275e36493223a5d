"""hp115id: flight-test and wind-tunnel records to aerodynamic derivatives and the Dutch-roll
limit cycles they cause (after the RAE study of the Handley Page HP 115).

The public API is listed in ``__all__``; see :mod:`hp115id.api` for the functions and the
user guide for a tour::

    import hp115id

    aircraft = hp115id.load_aircraft()               # the bundled HP 115 model
    cycles = hp115id.limit_cycles(aircraft, alpha_deg=21, variant="flight", method="exact")
    cycles.stable.sigma_s_rad, cycles.to_frame(), cycles.plot()

Names are imported on first use, so ``import hp115id`` is cheap (the command line relies on it).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from hp115id._version import __version__

#: public name -> the module that defines it
_EXPORTS = {
    "load_aircraft": "hp115id.api", "limit_cycles": "hp115id.api",
    "sweep_alpha": "hp115id.api", "read_record": "hp115id.api", "read_table": "hp115id.api",
    "estimate": "hp115id.api_estimation", "fit_static": "hp115id.api", "extrapolate": "hp115id.api",
    "propagate_uncertainty": "hp115id.api", "bundled_aircraft_path": "hp115id.api",
    "design_input": "hp115id.api", "MultisineDesign": "hp115id.input_design",
    "calibrate": "hp115id.api", "Calibration": "hp115id.calibration",
    "FactsFile": "hp115id.calibration",
    "coupling_study": "hp115id.api", "CouplingStudy": "hp115id.coupling_effects",
    "simulate_coupled": "hp115id.coupled",
    "validate": "hp115id.api_estimation", "Validation": "hp115id.estimation.validation",
    "Model": "hp115id.model.model",
    "trim": "hp115id.analysis.equilibrium", "modes": "hp115id.analysis.equilibrium",
    "Equilibrium": "hp115id.analysis.equilibrium", "Modes": "hp115id.analysis.equilibrium",
    "periodic_orbit": "hp115id.analysis.orbit", "PeriodicOrbit": "hp115id.analysis.orbit",
    "continue_orbits": "hp115id.analysis.orbit_continuation",
    "continue_equilibria": "hp115id.analysis.equilibrium_continuation",
    "OrbitBranch": "hp115id.analysis.branches",
    "EquilibriumBranch": "hp115id.analysis.branches",
    "OrbitUncertainty": "hp115id.analysis.uncertainty",
    "model_support": "hp115id.model_choice", "ModelSupport": "hp115id.model_choice",
    "Aircraft": "hp115id.aircraft", "FlightCondition": "hp115id.aircraft",
    "LimitCycles": "hp115id.limitcycle.lateral", "LateralCycle": "hp115id.limitcycle.lateral",
    "AlphaSweep": "hp115id.limitcycle.over_alpha", "Branch": "hp115id.limitcycle.continuation",
    "ModeSweep": "hp115id.modes_over_alpha", "ModeSet": "hp115id.lateral_modes",
    "TimeHistory": "hp115id.records.timehistory", "StaticTable": "hp115id.records.timehistory",
    "EstimationResult": "hp115id.estimation.result", "StaticFits": "hp115id.nonlinear.table_fits",
    "Extrapolation": "hp115id.limitcycle.envelope",
    "UncertaintyResult": "hp115id.uncertainty",
    "HP115Error": "hp115id.errors", "InputFileError": "hp115id.errors",
    "ParameterError": "hp115id.errors", "ModelError": "hp115id.errors",
}

__all__ = [
    "Aircraft",
    "AlphaSweep",
    "Branch",
    "Calibration",
    "CouplingStudy",
    "Equilibrium",
    "EquilibriumBranch",
    "EstimationResult",
    "Extrapolation",
    "FactsFile",
    "FlightCondition",
    "HP115Error",
    "InputFileError",
    "LateralCycle",
    "LimitCycles",
    "ModeSet",
    "ModeSweep",
    "Model",
    "ModelError",
    "ModelSupport",
    "Modes",
    "MultisineDesign",
    "OrbitBranch",
    "OrbitUncertainty",
    "ParameterError",
    "PeriodicOrbit",
    "StaticFits",
    "StaticTable",
    "TimeHistory",
    "UncertaintyResult",
    "Validation",
    "__version__",
    "bundled_aircraft_path",
    "calibrate",
    "continue_equilibria",
    "continue_orbits",
    "coupling_study",
    "design_input",
    "estimate",
    "extrapolate",
    "fit_static",
    "limit_cycles",
    "load_aircraft",
    "model_support",
    "modes",
    "periodic_orbit",
    "propagate_uncertainty",
    "read_record",
    "read_table",
    "simulate_coupled",
    "sweep_alpha",
    "trim",
    "validate",
]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from hp115id.aircraft import Aircraft, FlightCondition
    from hp115id.analysis.branches import EquilibriumBranch, OrbitBranch
    from hp115id.analysis.equilibrium import Equilibrium, Modes, modes, trim
    from hp115id.analysis.equilibrium_continuation import continue_equilibria
    from hp115id.analysis.orbit import PeriodicOrbit, periodic_orbit
    from hp115id.analysis.orbit_continuation import continue_orbits
    from hp115id.analysis.uncertainty import OrbitUncertainty
    from hp115id.api import (
        bundled_aircraft_path,
        calibrate,
        coupling_study,
        design_input,
        extrapolate,
        fit_static,
        limit_cycles,
        load_aircraft,
        propagate_uncertainty,
        read_record,
        read_table,
        sweep_alpha,
    )
    from hp115id.api_estimation import estimate, validate
    from hp115id.calibration import Calibration, FactsFile
    from hp115id.coupled import simulate_coupled
    from hp115id.coupling_effects import CouplingStudy
    from hp115id.errors import HP115Error, InputFileError, ModelError, ParameterError
    from hp115id.estimation.result import EstimationResult
    from hp115id.estimation.validation import Validation
    from hp115id.input_design import MultisineDesign
    from hp115id.lateral_modes import ModeSet
    from hp115id.limitcycle.continuation import Branch
    from hp115id.limitcycle.envelope import Extrapolation
    from hp115id.limitcycle.lateral import LateralCycle, LimitCycles
    from hp115id.limitcycle.over_alpha import AlphaSweep
    from hp115id.model.model import Model
    from hp115id.model_choice import ModelSupport, model_support
    from hp115id.modes_over_alpha import ModeSweep
    from hp115id.nonlinear.table_fits import StaticFits
    from hp115id.records.timehistory import StaticTable, TimeHistory
    from hp115id.uncertainty import UncertaintyResult


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hp115id' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
