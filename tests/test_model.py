"""The model layer: the expression language and its parser, exact derivatives against sympy and
complex-step differences, the compiled kernels against their numpy references, RK4's order,
sensitivities against differences, models given as functions, and the errors a user can cause.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import sympy

from hp115id.errors import ParameterError
from hp115id.model import Model
from hp115id.model.evaluate import evaluate, walk
from hp115id.model.expressions import MAX_DEPTH, MAX_LENGTH, Node, parse

# ---------------------------------------------------------------------- the language


def value(text: str, **names: float) -> float:
    node = parse(text, "test")
    return float(evaluate(node, names, "test", text))


@pytest.mark.parametrize(("text", "expected"), [
    ("-2**2", -4.0), ("2**-1", 0.5), ("2**3**2", 512.0), ("1 - 2 - 3", -4.0),
    ("8/2/2", 2.0), ("2*3 + 4*5", 26.0), ("-(1 + 2)*3", -9.0), ("+3", 3.0),
    ("3 > 2", 1.0), ("3 <= 2", 0.0), ("2 == 2.0", 1.0), ("1 != 1", 0.0),
    ("where(1 < 2, 10, 20)", 10.0), ("where(0, 10, 20)", 20.0), ("min(3, -1)", -1.0),
    ("max(3, -1)", 3.0), ("abs(-2.5)", 2.5), ("sign(-0.1)", -1.0), ("atan2(1, -1)",
                                                                    3 * math.pi / 4),
    ("radians(180)", math.pi), ("1e-3*2", 0.002), (".5 + 1.", 1.5), ("tanh(0)", 0.0),
])
def test_precedence_and_functions_are_pythons(text: str, expected: float) -> None:
    """Python's precedence (unary minus below **, ** to the right, comparisons lowest)."""
    assert value(text) == pytest.approx(expected, rel=1e-15, abs=1e-15)


@pytest.mark.parametrize(("text", "message"), [
    ("a +", r"expected a number, a name or '\(', found the end at column 4"),
    ("a ^ 2", r"'\^' is not allowed \(write \*\* for a power\) at column 3"),
    ("a = 2", r"'=' is not allowed \(write == to compare\) at column 3"),
    ("sine(a)", r"unknown function 'sine' \(did you mean 'sin'\?\) at column 1"),
    ("sin(a, b)", r"sin\(\) takes 1 argument, not 2"),
    ("atan2(a)", r"atan2\(\) takes 2 arguments, not 1"),
    ("1 < a < 2", "comparisons cannot be chained"),
    ("2a", r"'2a' is not a number or a name \(a name cannot start with a digit"),
    ("(a + b", r"expected '\)', found the end"),
    ("a)", r"unexpected '\)'"),
    ("x[0]", r"'\[' is not allowed \(no indexing: name each value\) at column 2"),
    ("first(V)", r"first\(V\) is allowed only in constants and initial states"),
    ("'os'", "\"'\" is not allowed at column 1"),
    ("", "the expression is empty"),
])
def test_syntax_errors_name_the_column(text: str, message: str) -> None:
    with pytest.raises(ParameterError, match="model m, equations.x: " + message):
        parse(text, "model m, equations.x")


def test_limits_are_checked_before_anything_is_built() -> None:
    """Longer or deeper than the limits: a one-line error, never a RecursionError or
    MemoryError; a long flat chain within them parses and evaluates without recursion."""
    with pytest.raises(ParameterError, match=f"at most {MAX_LENGTH} are accepted"):
        parse("x+" * MAX_LENGTH + "x", "w")
    for deep in ("(" * 1000 + "x" + ")" * 1000, "-" * 5000 + "x", "x**" * 1000 + "x",
                 "sin(" * 500 + "x" + ")" * 500):
        with pytest.raises(ParameterError, match=f"nested more than {MAX_DEPTH} levels"):
            parse(deep, "w")
    chain = "+".join(["x"] * 5000)  # a tree 5000 deep, walked iteratively
    assert value(chain, x=1.0) == 5000.0
    model = Model(states=["x"], equations={"x": chain.replace("+", "-")}, outputs={"y": "x"})
    assert model.evaluate([2.0])[0][0] == pytest.approx(2.0 - 4999 * 2.0)


def test_booleans_and_other_types_are_refused() -> None:
    with pytest.raises(ParameterError, match="true is a boolean"):
        parse(True, "model m, start.k")
    with pytest.raises(ParameterError, match="not a finite number"):
        parse(float("nan"), "w")
    with pytest.raises(ParameterError, match="not list"):
        parse([1.0], "w")


# ---------------------------------------------------------------------- derivatives
def to_sympy(node: Node, symbols: dict[str, sympy.Symbol]) -> sympy.Expr:
    """Our parsed expression as sympy objects (built directly: never sympify)."""
    functions = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "asin": sympy.asin,
                 "acos": sympy.acos, "atan": sympy.atan, "sqrt": sympy.sqrt,
                 "exp": sympy.exp, "log": sympy.log, "tanh": sympy.tanh, "abs": sympy.Abs,
                 "sign": sympy.sign, "atan2": sympy.atan2, "min": sympy.Min,
                 "max": sympy.Max}

    def leaf(n: Node) -> sympy.Expr:
        if n.kind == "number":
            return sympy.Float(float(n.value))
        return symbols[str(n.value)]

    def combine(n: Node, args: list[sympy.Expr]) -> sympy.Expr:
        if n.kind == "negative":
            return -args[0]
        if n.kind == "call":
            return functions[str(n.value)](*args)
        a, b = args
        return {"+": a + b, "-": a - b, "*": a * b, "/": a / b, "**": a**b}[str(n.value)]

    return walk(node, leaf, combine)


SMOOTH = ("sin(a)*cos(b) + tan(a/3)", "asin(a/2) + acos(b/3) - atan(a*b)", "atan2(a, b)",
          "sqrt(a**2 + b) * exp(-a) / log(2 + b)", "tanh(a - b)**3", "a**b", "(a + 1)**2.5",
          "abs(a - 0.2)*b + sign(b)*a", "min(a, b)**2 + max(a*b, 0.1)", "1/(a*b) - a/b")


@pytest.mark.parametrize("text", SMOOTH)
def test_jacobians_are_sympys_and_complex_steps(text: str) -> None:
    """Every rule of the chain: our exact Jacobian (linearize) against sympy's derivative of
    the same expression and, where the functions are analytic, a complex step."""
    a, b = 0.7, 1.3
    model = Model(states=["a", "b"], equations={"a": text, "b": "a*b"}, outputs={"y": text})
    lin = model.linearize([a, b])
    symbols = {"a": sympy.Symbol("a", real=True), "b": sympy.Symbol("b", real=True)}
    expr = to_sympy(parse(text, "t"), symbols)
    for j, name in enumerate("ab"):
        exact = float(sympy.diff(expr, symbols[name]).subs({symbols["a"]: a,
                                                            symbols["b"]: b}))
        assert lin.A[0, j] == pytest.approx(exact, rel=1e-12, abs=1e-14)
        assert lin.C[0, j] == pytest.approx(exact, rel=1e-12, abs=1e-14)
    if not any(f in text for f in ("abs", "sign", "min", "max", "atan2")):
        node = parse(text, "t")
        for j, name in enumerate("ab"):
            h = 1e-30
            values = {"a": complex(a), "b": complex(b)}
            values[name] += 1j * h
            step = np.imag(evaluate(node, values, "t", text)) / h
            assert lin.A[0, j] == pytest.approx(step, rel=1e-12, abs=1e-14)


def test_parameter_and_input_jacobians_are_exact() -> None:
    model = Model(states=["x"], inputs=["u"], equations={"x": "k*sin(x)*u**2 + c"},
                  outputs={"y": "exp(k*x) + u"})
    k, c, x, u = 0.3, -1.0, 0.4, 2.0
    lin = model.linearize([x], [u], {"k": k, "c": c})
    assert lin.B[0, 0] == pytest.approx(2 * k * math.sin(x) * u)
    assert lin.D[0, 0] == pytest.approx(1.0)
    p = model.backend.point(np.array([x]), np.array([u]), 0.0, model.theta({"k": k, "c": c}),
                            np.array([math.pi, 9.80665]), jacobians=True)
    assert p.fp is not None and p.hp is not None
    assert p.fp[0].tolist() == pytest.approx([math.sin(x) * u**2, 1.0])
    assert p.hp[0].tolist() == pytest.approx([x * math.exp(k * x), 0.0])


# ---------------------------------------------------------------------- simulation
WING_ROCK = dict(
    states=["phi", "p"], inputs=["da"],
    equations={"phi": "p",
               "p": "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p + a5*phi**3 + b*da"},
    outputs={"phi": "phi", "p": "p", "pdot": "a1*phi + a2*p + a3*abs(phi)*p + a4*abs(p)*p "
             "+ a5*phi**3 + b*da"},
    initial={"phi": "first(phi)", "p": 0.0},
    start={"a1": -26.7, "a2": 0.765, "a3": -2.92, "a4": -0.5, "a5": 1.0, "b": 10.0})


def wing_rock_record(duration: float = 6.0, dt: float = 0.02) -> pd.DataFrame:
    t = np.arange(0.0, duration, dt)
    da = 0.05 * np.sin(2.0 * t) * (t < 3)
    return pd.DataFrame({"time": t, "da": da, "phi": np.full(t.size, 0.2), "p": 0.0 * t,
                         "pdot": 0.0 * t})


def test_compiled_simulation_and_sensitivities_are_the_reference() -> None:
    model = Model(**WING_ROCK, substeps=2)
    bound = model.bind(wing_rock_record())
    theta = model.theta()
    q = len(theta) + 2
    cols = (np.arange(len(theta), dtype=np.int64), np.array([len(theta), len(theta) + 1]), q)
    fast = model.run(theta, bound, model.initial_state(bound), cols)
    slow = model.run(theta, bound, model.initial_state(bound), cols, kernel="reference")
    np.testing.assert_allclose(fast.Y, slow.Y, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(fast.dY, slow.dY, rtol=1e-10, atol=1e-12)


def test_sensitivities_are_the_derivatives_of_the_simulation() -> None:
    """The exact discrete sensitivities against central differences of whole simulations."""
    model = Model(**WING_ROCK)
    bound = model.bind(wing_rock_record())
    theta, x0 = model.theta(), model.initial_state(bound)
    k = len(theta)
    sim = model.run(theta, bound, x0, (np.arange(k, dtype=np.int64),
                                       np.array([k, k + 1], dtype=np.int64), k + 2))
    for j in range(k + 2):
        h = 1e-6 * max(abs(theta[j]) if j < k else 1.0, 1.0)
        up_t, dn_t, up_x, dn_x = theta.copy(), theta.copy(), x0.copy(), x0.copy()
        if j < k:
            up_t[j] += h
            dn_t[j] -= h
        else:
            up_x[j - k] += h
            dn_x[j - k] -= h
        diff = (model.run(up_t, bound, up_x).Y - model.run(dn_t, bound, dn_x).Y) / (2 * h)
        scale = np.max(np.abs(diff)) + 1e-12
        assert np.max(np.abs(sim.dY[:, :, j] - diff)) < 1e-6 * scale


def test_rk4_converges_at_fourth_order_with_substeps() -> None:
    """On a linear model (exact solution by the matrix exponential, inputs linear between
    samples) the error falls by 2**4 with each doubling of the substeps."""
    from scipy.linalg import expm

    A = np.array([[-0.8, 4.0], [-4.0, -0.5]])
    B = np.array([[0.0], [3.0]])
    model = Model(states=["a", "b"], inputs=["u"],
                  equations={"a": "-0.8*a + 4*b", "b": "-4*a - 0.5*b + 3*u"},
                  outputs={"a": "a", "b": "b"})
    t = np.arange(0.0, 5.0, 0.1)
    u = np.sin(1.3 * t) + 0.3 * (t > 1)
    frame = pd.DataFrame({"time": t, "u": u, "a": 0.0 * t, "b": 0.0 * t})
    # exact: x(k+1) = E x + G1 u_k + G2 (u_k+1 - u_k)
    big = np.zeros((4, 4))
    big[:2, :2], big[:2, 2:3], big[2, 3] = A * 0.1, B * 0.1, 1.0
    E = expm(big)
    x, exact = np.zeros(2), [np.zeros(2)]
    for k in range(len(t) - 1):
        x = E[:2, :2] @ x + E[:2, 2] * u[k] + E[:2, 3] * (u[k + 1] - u[k])
        exact.append(x)
    errors = [np.max(np.abs(model.with_integration(substeps=s).simulate(None, frame)
                            .frame[["a", "b"]].to_numpy() - np.array(exact)))
              for s in (1, 2, 4)]
    assert errors[0] / errors[1] == pytest.approx(16, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(16, rel=0.15)


def test_held_inputs_step_at_the_samples() -> None:
    """zoh: the input holds its sample value over the interval (x' = u integrates exactly)."""
    model = Model(states=["x"], inputs=["u"], equations={"x": "u"}, outputs={"x": "x"},
                  hold="zoh")
    t = np.arange(0.0, 1.0, 0.1)
    u = np.arange(len(t), dtype=float)
    out = model.simulate(None, pd.DataFrame({"time": t, "u": u, "x": 0.0 * t}))
    np.testing.assert_allclose(out.frame["x"], 0.1 * np.concatenate([[0], np.cumsum(u[:-1])]))
    linear = model.with_integration(hold="linear").simulate(
        None, pd.DataFrame({"time": t, "u": u, "x": 0.0 * t}))
    np.testing.assert_allclose(linear.frame["x"], 0.1 * (np.arange(len(t)) ** 2) / 2)


def test_perturbation_first_and_constants_from_the_record() -> None:
    model = Model(states=["x"], inputs=["u"], constants={"V": "mean(V)", "x0": "first(x)"},
                  equations={"x": "-x + u/V"}, outputs={"x": "x"}, perturbation="first",
                  initial={"x": 0.0})
    t = np.arange(0.0, 3.0, 0.05)
    frame = pd.DataFrame({"time": t, "u": 2.0 + (t > 1), "x": 5.0 + 0 * t,
                          "V": np.linspace(1.0, 3.0, t.size)})
    bound = model.bind(frame)
    assert bound.offsets == {"u": 2.0, "x": 5.0}
    assert bound.constants[-2:].tolist() == pytest.approx([2.0, 5.0])
    out = model.simulate(None, frame).frame
    assert out["x"].iloc[0] == 5.0  # the offset added back
    assert out["x"].iloc[-1] == pytest.approx(5.0 + 0.5 * (1 - math.exp(-(t[-1] - 1.0))),
                                              rel=1e-3)


# ---------------------------------------------------------------------- models as functions
def test_functions_give_what_the_equations_give() -> None:
    """The wing-rock model as python-control style functions (central differences and
    complex step) and as a control.NonlinearIOSystem: the same outputs and sensitivities."""
    import control

    def f(t: float, x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> np.ndarray:
        phi, rate = x
        pdot = (p["a1"] * phi + p["a2"] * rate + p["a3"] * np.sqrt(phi**2) * rate
                + p["a4"] * np.sqrt(rate**2) * rate + p["a5"] * phi**3 + p["b"] * u[0])
        return np.array([rate, pdot])

    def h(t: float, x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> np.ndarray:
        return np.array([x[0], x[1], f(t, x, u, p)[1]])

    names = dict(states=["phi", "p"], inputs=["da"], outputs=["phi", "p", "pdot"],
                 params=WING_ROCK["start"], initial=WING_ROCK["initial"])
    equations = Model(**WING_ROCK)
    record = wing_rock_record()
    expected = equations.simulate(None, record).frame
    system = control.nlsys(f, h, states=["phi", "p"], inputs=["da"],
                           outputs=["phi", "p", "pdot"], params=WING_ROCK["start"])
    for model in (Model.from_functions(f, h, **names),
                  Model.from_functions(f, h, differences="complex-step", **names),
                  Model.from_functions(system, initial=WING_ROCK["initial"])):
        assert not model.exact_derivatives
        got = model.simulate(None, record).frame
        np.testing.assert_allclose(got[["phi", "p", "pdot"]], expected[["phi", "p", "pdot"]],
                                   rtol=1e-12, atol=1e-12)
        b = model.bind(record)
        k = len(model.parameters)
        cols = (np.arange(k, dtype=np.int64), np.full(2, -1, dtype=np.int64), k)
        be = equations.bind(record)
        ref = equations.run(equations.theta(), be, equations.initial_state(be), cols).dY
        sens = model.run(model.theta(), b, model.initial_state(b), cols).dY
        np.testing.assert_allclose(sens, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


def test_functions_are_checked() -> None:
    def f(t: float, x: np.ndarray, u: np.ndarray, p: dict[str, float]) -> np.ndarray:
        return np.zeros(3)

    model = Model.from_functions(f, None, states=["a", "b"], outputs=["a"], params={"k": 1.0})
    with pytest.raises(ParameterError, match=r"f\(t, x, u, params\) returned shape \(3,\)"):
        model.evaluate([0.0, 0.0])
    with pytest.raises(ParameterError, match="without h, the outputs must be states"):
        Model.from_functions(f, None, states=["a"], outputs=["y"])
    with pytest.raises(ParameterError, match="differences must be one of"):
        Model.from_functions(f, None, states=["a"], outputs=["a"], differences="forward")


# ---------------------------------------------------------------------- what users get wrong
LONGITUDINAL = dict(
    states=["V", "alpha", "theta", "q"], inputs=["de", "thrust"],
    constants={"rho": 1.225, "S": 30.0, "c": 1.2, "m": 7500.0, "Iy": 40000.0,
               "g0": 9.80665, "Vref": 100.0},
    define={"qbar": "0.5*rho*V**2", "CL": "CL0 + CLa*alpha", "CD": "CD0 + k*CL**2"},
    equations={"V": "-qbar*S/m*CD + thrust*cos(alpha)/m - g0*sin(theta - alpha)",
               "alpha": "q - qbar*S/(m*V)*CL + g0*cos(theta - alpha)/V",
               "theta": "q",
               "q": "qbar*S*c/Iy*(Cm0 + Cma*alpha + Cmq*q*c/(2*Vref) + Cmde*de)"},
    outputs={"V": "V", "alpha": "alpha", "theta": "theta", "q": "q",
             "ax": "qbar*S/m*(CL*sin(alpha) - CD*cos(alpha)) + thrust/m"},
    initial={"V": "first(V)", "alpha": "first(alpha)", "theta": "first(theta)", "q": 0.0},
    start={"CL0": 0.1, "CLa": 4.0, "CD0": 0.03, "k": 0.05, "Cm0": 0.0, "Cma": -0.5,
           "Cmq": -10.0, "Cmde": -1.0})


def test_the_issue_example_is_a_model() -> None:
    """The longitudinal model the linear layer refused ('alpha*V^2' is neither a state, ...)."""
    model = Model(**LONGITUDINAL, name="longitudinal")
    assert model.parameters == ("CL0", "CLa", "CD0", "k", "Cm0", "Cma", "Cmq", "Cmde")
    A, B, C, D = model.linearize([100.0, 0.05, 0.05, 0.0], [0.0, 2000.0])
    assert A.shape == (4, 4) and B.shape == (4, 2) and C.shape == (5, 4) and D.shape == (5, 2)
    # the pitch-rate row: d q'/d alpha = qbar S c / Iy Cma
    assert A[3, 1] == pytest.approx(0.5 * 1.225 * 100.0**2 * 30 * 1.2 / 40000 * -0.5)


def _with(**changes: object) -> dict[str, object]:
    spec = {k: (dict(v) if isinstance(v, dict) else v) for k, v in LONGITUDINAL.items()}
    for key, value_ in changes.items():
        section, _, name = key.partition("__")
        if name:
            spec[section][name] = value_  # type: ignore[index]
        else:
            spec[section] = value_
    return spec


@pytest.mark.parametrize(("changes", "message"), [
    ({"equations__q": "qbr*S*c/Iy*Cma*alpha"},
     r"model lon, equations.q: unknown name 'qbr' \(did you mean 'qbar'\? .*\) at column 1"),
    ({"equations__theta": "q + thta"}, r"unknown name 'thta' \(did you mean 'theta'\?"),
    ({"equations": {"V": "0", "alpha": "q", "theta": "q"}},
     r"model lon: state 'q' has no equation \(add equations.q\)"),
    ({"equations__gamma": "q"}, r"equations.gamma: 'gamma' is not a state"),
    ({"define": {"CD": "CD0 + k*CL**2", "CL": "CL0 + CLa*alpha", "qbar": "0.5*rho*V**2"}},
     r"define.CD: define 'CL' is used before it is defined .* at column 9"),
    ({"constants__S": "Sw*2"}, r"constants.S: 'Sw' is not one of the constants defined above"),
    ({"initial__q": "alpha"}, r"initial.q: 'alpha' is not one of the constants"),
    ({"initial__w": 0.0}, r"initial.w: 'w' is not a state"),
    ({"start__Cmx": 1.0}, r"start.Cmx: 'Cmx' is not a parameter of the model"),
    ({"equations__q": "Cma*alpha +"}, r"equations.q: expected a number, a name or '\(', "
                                      r"found the end at column 12"),
    ({"constants__S": True}, "a boolean"),
    ({"start__CL0": "0.1"}, "start.CL0: Input should be a valid number"),
    ({"substeps": 0}, "substeps: Input should be greater than or equal to 1"),
    ({"states": ["V", "alpha", "theta", "q", "V"]}, r"'V' is both a state and a state"),
    ({"constants__alpha": 1.0}, r"'alpha' is both a state and a constant"),
    ({"define__sin": "q"}, r"define name 'sin' is a function's name"),
])
def test_model_errors_name_the_model_the_key_and_the_column(changes: dict[str, object],
                                                              message: str) -> None:
    with pytest.raises((ParameterError,
                        __import__("hp115id.errors").errors.InputFileError), match=message):
        Model(**_with(**changes), name="lon")  # type: ignore[arg-type]


def test_record_errors_name_the_channel() -> None:
    model = Model(**LONGITUDINAL, name="lon")
    t = np.arange(0.0, 1.0, 0.1)
    frame = pd.DataFrame({"time": t, "de": 0 * t, "thrust": 0 * t, "V": 100 + 0 * t,
                          "alpha": 0 * t, "theta": 0 * t, "q": 0 * t, "a_x": 0 * t})
    with pytest.raises(ParameterError, match=r"model lon: output 'ax' is not a channel of "
                       r"record .* \(did you mean 'a_x'\?\)"):
        model.bind(frame)
    with pytest.raises(ParameterError, match=r"'Cmz' is not a parameter of model lon "
                       r"\(did you mean 'Cmq'\?\)"):
        model.theta({"Cmz": 1.0})


def test_a_value_that_is_not_finite_names_the_equation_and_the_time() -> None:
    model = Model(states=["x"], equations={"x": "x**2"}, outputs={"x": "x"},
                  initial={"x": 1.0}, name="bad")  # x = 1/(1 - t): infinite at t = 1
    t = np.arange(0.0, 2.0, 0.1)
    with pytest.raises(ParameterError, match=r"model bad: equations.x \('x\*\*2'\) is "
                       r"not finite at t = 1"):
        model.simulate(None, pd.DataFrame({"time": t, "x": 0 * t}))
    log = Model(states=["x"], equations={"x": "-x"}, outputs={"y": "log(x - 2)"},
                initial={"x": 1.0}, name="bad")
    with pytest.raises(ParameterError, match=r"model bad: outputs.y \('log\(x - 2\)'\) is "
                       r"not finite at t = 0 s"):
        log.simulate(None, pd.DataFrame({"time": t, "y": 0 * t}))


def test_a_model_of_outputs_only() -> None:
    """No states: the outputs as functions of the inputs and parameters."""
    model = Model(inputs=["alpha"], outputs={"CL": "CLa*alpha/(1 + exp(a1*(alpha - a2)))"},
                  start={"CLa": 5.0, "a1": 30.0, "a2": 0.3})
    alpha = np.linspace(0, 0.5, 11)
    out = model.simulate(None, pd.DataFrame({"time": alpha * 10, "alpha": alpha,
                                             "CL": 0 * alpha})).frame
    np.testing.assert_allclose(out["CL"], 5 * alpha / (1 + np.exp(30 * (alpha - 0.3))))
