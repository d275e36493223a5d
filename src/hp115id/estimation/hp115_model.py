"""The paper's lateral model (Eqs. 1a-1e at one flight condition) as a
:class:`StateSpaceSpec`, so the state-space estimators (EKF, filter error, output error) run
on the HP 115 records with the paper's parameter names (``y1, y3, l1, l3, n1, n3, n5, yp, yr,
lp, lr, np, nr, y_da, y_dr, l_da, l_dr, n_da, n_dr``).

The dimensional factors (``rho S V / m`` and so on, and the inertia decoupling) are the
constants of the spec, from :meth:`FlightCondition.factors` as in
:meth:`LateralDynamics.from_condition`; the start values are the condition's.
"""

from __future__ import annotations

from hp115id.aircraft import FlightCondition, sideslip_name
from hp115id.estimation.state_space import StateSpaceSpec
from hp115id.model.spec import NonlinearModelSpec


def hp115_spec(fc: FlightCondition, linear: bool = False,
               gust_length_m: float | None = None) -> StateSpaceSpec:
    """States ``beta, p, r, phi, psi``; inputs ``da, dr``; outputs ``beta, p, r, phi, ay``
    with biases ``bias_<output>`` (start 0).

    ``linear=True`` keeps only the first (linear) sideslip terms. ``gust_length_m`` adds the
    Dryden side-gust filter (:mod:`hp115id.turbulence`) as two states ``g1, g2`` driven by
    white noise on ``g2`` (its intensity is then a process-noise parameter, ``q_g2``); the
    aerodynamic linear sideslip terms see ``beta - v_g / V`` with
    ``v_g = g1 + sqrt(3) tau g2``, ``tau = L / V`` (the powers of beta stay inertial).
    """
    f = fc.factors()
    constants: dict[str, float | str] = {
        "K": f.side, "V": fc.V, "rate": f.rate, "alpha": fc.alpha_rad,
        "roll": f.roll, "yaw": f.yaw, "ex": f.ex, "ez": f.ez, "det": f.det,
        "Gphi": fc.g1 / fc.V, "Gpsi": -fc.g2 / fc.V,
    }
    start: dict[str, float] = {
        "yp": fc.yp, "yr": fc.yr, "lp": fc.lp, "lr": fc.lr, "np": fc.np, "nr": fc.nr}
    side: dict[str, float | str] = {"p": "yp*rate", "r": "yr*rate", "da": "y_da",
                                    "dr": "y_dr"}
    roll: dict[str, float | str] = {"p": "roll*lp*rate", "r": "roll*lr*rate",
                                    "da": "roll*l_da", "dr": "roll*l_dr"}
    yaw: dict[str, float | str] = {"p": "yaw*np*rate", "r": "yaw*nr*rate",
                                   "da": "yaw*n_da", "dr": "yaw*n_dr"}
    states = ["beta", "p", "r", "phi", "psi"]
    terms: dict[str, dict[str, float | str]] = {"Y": side, "Lraw": roll, "Nraw": yaw}
    equations: dict[str, dict[str, float | str]] = {}
    beta_air = "beta"
    if gust_length_m is not None:
        constants["tau"] = gust_length_m / fc.V
        states += ["g1", "g2"]
        terms["beta_air"] = {"beta": 1.0, "g1": "-1/V", "g2": "-sqrt(3)*tau/V"}
        equations = {"g1": {"g2": 1.0}, "g2": {"g1": "-1/tau**2", "g2": "-2/tau"}}
        beta_air = "beta_air"
    for key, coeffs, term, scale in (("y", fc.y, side, ""), ("l", fc.l, roll, "roll*"),
                                     ("n", fc.n, yaw, "yaw*")):
        for k, value in enumerate(coeffs[:1] if linear else coeffs):
            name = sideslip_name(key, k)
            term[beta_air if k == 0 else f"beta^{2 * k + 1}"] = f"{scale}{name}"
            start[name] = float(value)
    for name in ("y_da", "y_dr", "l_da", "l_dr", "n_da", "n_dr"):
        start[name] = float(fc.controls.get(name, 0.0))
    return StateSpaceSpec(
        states=states, inputs=["da", "dr"], constants=constants, terms=terms,
        equations={"beta": {"Y": "K", "p": "alpha", "r": -1.0, "phi": "Gphi", "psi": "Gpsi"},
                   "p": {"Lraw": "1/det", "Nraw": "-ex/det"},
                   "r": {"Nraw": "1/det", "Lraw": "-ez/det"},
                   "phi": {"p": 1.0}, "psi": {"r": 1.0}, **equations},
        outputs={"beta": {"beta": 1.0, "1": "bias_beta"}, "p": {"p": 1.0, "1": "bias_p"},
                 "r": {"r": 1.0, "1": "bias_r"}, "phi": {"phi": 1.0, "1": "bias_phi"},
                 "ay": {"Y": "K*V", "1": "bias_ay"}},
        start=start, perturbation="none")


def hp115_equations(fc: FlightCondition, linear: bool = False) -> NonlinearModelSpec:
    """The same model as :func:`hp115_spec` written as its equations (a nonlinear model
    section for :class:`hp115id.Model`): the side force, rolling and yawing moments as odd
    polynomials in sideslip, the inertia decoupling, the gravity terms; the same parameter
    names, constants and start values. Written separately from the coefficient tables, so that
    the two paths check each other (``tests/test_nonlinear_parity.py``)."""
    f = fc.factors()
    constants: dict[str, float | str] = {
        "K": f.side, "V": fc.V, "rate": f.rate, "alpha": fc.alpha_rad, "roll": f.roll,
        "yaw": f.yaw, "ex": f.ex, "ez": f.ez, "det": f.det, "Gphi": fc.g1 / fc.V,
        "Gpsi": -fc.g2 / fc.V}
    start: dict[str, float] = {
        "yp": fc.yp, "yr": fc.yr, "lp": fc.lp, "lr": fc.lr, "np": fc.np, "nr": fc.nr}
    sums: dict[str, list[str]] = {}
    for key, coeffs in (("y", fc.y), ("l", fc.l), ("n", fc.n)):
        terms = []
        for k, value in enumerate(coeffs[:1] if linear else coeffs):
            name = sideslip_name(key, k)
            terms.append(f"{name}*beta" if k == 0 else f"{name}*beta**{2 * k + 1}")
            start[name] = float(value)
        sums[key] = terms
    for name in ("y_da", "y_dr", "l_da", "l_dr", "n_da", "n_dr"):
        start[name] = float(fc.controls.get(name, 0.0))
    define = {
        "Y": " + ".join([*sums["y"], "yp*rate*p", "yr*rate*r", "y_da*da", "y_dr*dr"]),
        "Lraw": "roll*(" + " + ".join([*sums["l"], "lp*rate*p", "lr*rate*r", "l_da*da",
                                       "l_dr*dr"]) + ")",
        "Nraw": "yaw*(" + " + ".join([*sums["n"], "np*rate*p", "nr*rate*r", "n_da*da",
                                      "n_dr*dr"]) + ")"}
    return NonlinearModelSpec.model_validate({
        "states": ["beta", "p", "r", "phi", "psi"], "inputs": ["da", "dr"],
        "constants": constants, "define": define,
        "equations": {"beta": "K*Y + alpha*p - r + Gphi*phi + Gpsi*psi",
                      "p": "(Lraw - ex*Nraw)/det", "r": "(Nraw - ez*Lraw)/det",
                      "phi": "p", "psi": "r"},
        "outputs": {"beta": "beta + bias_beta", "p": "p + bias_p", "r": "r + bias_r",
                    "phi": "phi + bias_phi", "ay": "K*V*Y + bias_ay"},
        "start": start})
