"""Limit cycles of any model (an :class:`hp115id.Model`): equilibria and their modes, exact
periodic orbits with their Floquet multipliers, continuation of both in any constant,
parameter or input with folds and Hopf points, and an identified model's uncertainty carried
to the cycle.

- :mod:`~hp115id.analysis.setting`: a model at fixed parameters, constants and inputs, its
  flow with the variational equations;
- :mod:`~hp115id.analysis.equilibrium`: :func:`trim`, :func:`modes`;
- :mod:`~hp115id.analysis.orbit`: :func:`periodic_orbit` (shooting);
- :mod:`~hp115id.analysis.equilibrium_continuation`: :func:`continue_equilibria`;
- :mod:`~hp115id.analysis.orbit_continuation`: :func:`continue_orbits`;
- :mod:`~hp115id.analysis.branches`: their results, :class:`OrbitBranch` and
  :class:`EquilibriumBranch`;
- :mod:`~hp115id.analysis.uncertainty`: the estimate's covariance carried to the orbit.
"""
