"""Tapes compiled to machine code (hp115id.model.native) that the compiled kernels run, against
the numpy reference: every operation of the language at ordinary points and at the edges of
its domain (NaN, infinities, zero, outside [-1, 1]), whole simulations with sensitivities, a
model that is pickled (its addresses belong to the process that compiled them) and one whose
tapes cannot be compiled (it runs the reference)."""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest

from hp115id.model import Model
from hp115id.model.native import NativeUnavailable, compile_tape, tape_ir

ONE_EACH = {"add": "a + b", "sub": "a - b", "mul": "a*b", "div": "a/b", "neg": "-a",
            "square": "a**2", "pow": "a**b", "sin": "sin(a)", "cos": "cos(a)",
            "tan": "tan(a)", "asin": "asin(a)", "acos": "acos(a)", "atan": "atan(a)",
            "atan2": "atan2(a, b)", "sqrt": "sqrt(a)", "exp": "exp(a)", "log": "log(a)",
            "tanh": "tanh(a)", "abs": "abs(a)", "sign": "sign(a)", "min": "min(a, b)",
            "max": "max(a, b)", "where": "where(a, b, 2.5)", "lt": "a < b", "le": "a <= b",
            "gt": "a > b", "ge": "a >= b", "eq": "a == b", "ne": "a != b",
            "smooth": "k*sin(a)*exp(-b) + tanh(a*b)**3 + sqrt(a**2 + b**2)/(1 + c)"}
EDGES = (-math.inf, -2.0, -1.0, -0.5, -0.0, 0.0, 0.3, 1.0, 1.5, math.inf, math.nan)


def _pair(native: bool) -> Model:
    model = Model(states=["a", "b"], inputs=["c"], equations={"a": "b", "b": "-k*a + c"},
                  outputs=dict(ONE_EACH), start={"k": 0.7})
    model.backend.native = native
    return model


def _same(x: np.ndarray, y: np.ndarray) -> None:
    """Equal to rounding: numpy's sin, exp, ... may differ from the C library's in the last
    bit, and the reference sums the Jacobian products in another order."""
    finite = np.abs(y[np.isfinite(y)])
    scale = float(finite.max()) if finite.size else 1.0
    np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-13 * scale, equal_nan=True)


def test_every_operation_is_the_references_at_the_edges_of_its_domain() -> None:
    native, interpreted = _pair(True), _pair(False)
    theta = native.theta()
    for a, b in itertools.product(EDGES, EDGES):
        x, u = np.array([a, b]), np.array([0.2])
        with np.errstate(all="ignore"):
            fast = native.backend.point(x, u, 0.0, theta, np.array([math.pi, 9.80665]),
                                        jacobians=True)
            slow = interpreted.backend.point(x, u, 0.0, theta, np.array([math.pi, 9.80665]),
                                             jacobians=True)
        for part in ("f", "h", "fx", "hx", "hu", "hp"):
            _same(getattr(fast, part), getattr(slow, part))
    assert native.backend.machine_code and not interpreted.backend.machine_code


def test_a_simulation_with_sensitivities_is_the_references() -> None:
    from tests.test_model import WING_ROCK, wing_rock_record

    runs = []
    for native in (True, False):
        model = Model(**WING_ROCK, substeps=2)
        model.backend.native = native
        bound = model.bind(wing_rock_record())
        theta = model.theta()
        q = len(theta) + 2
        cols = (np.arange(len(theta), dtype=np.int64), np.array([len(theta), len(theta) + 1]),
                q)
        runs.append(model.run(theta, bound, model.initial_state(bound), cols))
        assert model.backend.machine_code is native
    _same(runs[0].Y, runs[1].Y)
    _same(runs[0].dY, runs[1].dY)
    _same(runs[0].X, runs[1].X)


def test_a_pickled_model_compiles_its_tapes_again() -> None:
    from tests.test_model import WING_ROCK, wing_rock_record

    model = Model(**WING_ROCK)
    bound = model.bind(wing_rock_record())
    before = model.run(model.theta(), bound, model.initial_state(bound)).Y
    assert model.backend.machine_code
    copy = pickle.loads(pickle.dumps(model))
    assert not copy.backend.machine_code  # no address travels
    after = copy.run(copy.theta(), bound, copy.initial_state(bound)).Y
    assert copy.backend.machine_code
    _same(before, after)


def test_the_ir_has_one_function_per_segment_and_no_call_but_the_c_librarys() -> None:
    model = _pair(True)
    tape = model.backend.equations.h.tape
    text = tape_ir(tape)
    assert [line.split("@")[1].split("(")[0] for line in text.splitlines()
            if line.startswith("define")] == ["segment0", "segment1", "segment2", "segment3"]
    called = {line.split("@")[1].split("(")[0] for line in text.splitlines()
              if " call " in line}
    assert called <= {"llvm.fabs.f64", "llvm.sqrt.f64", *(f"hp115id_{f}" for f in (
        "sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "tanh", "atan2", "pow"))}
    code = compile_tape(tape)
    assert np.all(code.addresses != 0)


def test_a_model_whose_tapes_cannot_be_compiled_runs_the_reference(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.test_model import WING_ROCK, wing_rock_record

    expected = Model(**WING_ROCK)
    bound = expected.bind(wing_rock_record())
    want = expected.run(expected.theta(), bound, expected.initial_state(bound)).Y

    def unavailable(tape: object) -> None:
        raise NativeUnavailable("RuntimeError: no native target")

    monkeypatch.setattr("hp115id.model.backend.compile_tape", unavailable)
    model = Model(**WING_ROCK)
    with pytest.warns(RuntimeWarning, match="could not be compiled to machine code "
                      r"\(RuntimeError: no native target\); the numpy reference runs"):
        got = model.run(model.theta(), bound, model.initial_state(bound)).Y
    assert not model.backend.machine_code and not model.backend.native
    _same(got, want)


def test_a_program_without_its_machine_code_is_refused() -> None:
    """The kernels run nothing but the segments' machine code: a program without their
    addresses would call address 0."""
    tape_function = _pair(True).backend.equations.f
    with pytest.raises(ValueError, match="needs the addresses of its 4 compiled segments"):
        tape_function.program(np.zeros(4, dtype=np.int64))
    with pytest.raises(ValueError, match="needs the addresses"):
        tape_function.program(np.ones(3, dtype=np.int64))


def test_a_tape_is_compiled_once_per_process() -> None:
    # a stage built the same model several times and compiled its tapes each time (16
    # compilations of 5 different tapes in the coupling study and the model fits)
    from hp115id.model import examples

    first = examples.wing_rock().model
    again = examples.wing_rock().model
    codes = [compile_tape(m.backend.equations.f.tape) for m in (first, again)]
    assert codes[0] is codes[1]
    assert not codes[0].addresses.flags.writeable
