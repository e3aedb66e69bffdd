"""Bad blocks and bad arguments give a typed error that names the culprit and says how to fix it."""

import numpy as np
import pytest

import blocks
from blocks import Block
from blocks import errors as E
from blocks import library as L
from _blocks import LTI, BouncingBall, Hold, Source


def diagram(*items, connect=()):
    b = blocks.DiagramBuilder()
    for item in items:
        b.add(item)
    for src, dst in connect:
        b.connect(src, dst)
    return b.build()


def lag(name="plant", n=1):
    return LTI(-np.eye(n), np.eye(n), np.eye(n), np.zeros((n, n)), x0=np.zeros(n), name=name)


def decay():
    """A diagram without inputs: x' = -x."""
    return diagram(Deriv(lambda c: -c.x))


class Out(Block):
    """y of declared shape (2,), computed by ``calc`` (from t = t_bad on)."""

    def __init__(self, calc, t_bad=0.0):
        super().__init__("bad")
        self.declare_output("y", (2,), lambda c: calc(c) if c.t >= t_bad else np.zeros(2), feedthrough=())


@pytest.mark.parametrize("calc, says", [
    (lambda c: np.zeros(3), "shape (3,), declared (2,)"),
    (lambda c: "two", "not a number"),
    (lambda c: None, "returned None"),
    (lambda c: np.array([1j, 0.0]), "complex"),
])
@pytest.mark.parametrize("t_bad", [0.0, 0.35])
def test_output_of_the_wrong_kind_names_block_and_port(calc, says, t_bad):
    # a value that turns complex after the start used to be cast by numpy: a ComplexWarning, status "ok"
    d = diagram(Out(calc, t_bad), lag(n=2), connect=[("bad.y", "plant.u")])
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(d, 1.0, dt=0.1)
    err = ei.value
    assert err.block == "bad" and err.port == "y" and says in str(err) and "'y'" in str(err)
    assert "declare_output" in str(err) or "(2,)" in str(err)
    assert err.time == pytest.approx(t_bad, abs=0.051) and err.result is not None


class Deriv(Block):
    def __init__(self, value):
        super().__init__("odd")
        self.value = value
        self.declare_state((2,), [1.0, 0.0])
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return self.value(c)


@pytest.mark.parametrize("value, says", [
    (lambda c: None, "returned None"),
    (lambda c: c.x * (1 + 1e-3j), "complex"),
    (lambda c: np.zeros(3), "shape (3,), declared (2,)"),
])
@pytest.mark.parametrize("solver", ["rk4", "rk45"])
def test_derivative_of_the_wrong_kind_is_reported_not_integrated(value, says, solver):
    # None used to be reported as a non-finite state ("reduce the step"), complex values lost their
    # imaginary part with only a ComplexWarning and status "ok"
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(diagram(Deriv(value)), 1.0, solver=solver)
    assert ei.value.block == "odd" and "derivatives()" in str(ei.value) and says in str(ei.value)
    assert "state's shape (2,)" in str(ei.value)


@pytest.mark.parametrize("solver", ["rk4", "rk45"])
def test_values_that_turn_complex_later_are_named(solver):
    # they used to lose their imaginary part with only a ComplexWarning, status "ok"
    late = diagram(Deriv(lambda c: -c.x * (1 + 1e-3j) if c.t > 0.3 else -c.x))
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(late, 1.0, solver=solver)
    assert ei.value.block == "odd" and "derivatives() returned a complex value" in str(ei.value)
    assert 0.3 < ei.value.time <= 0.4 and ei.value.result is not None
    recorded_only = diagram(Out(lambda c: np.array([1j, 0.0]), t_bad=0.35))  # an output no block reads
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(recorded_only, 1.0, solver=solver)
    assert ei.value.block == "bad" and ei.value.port == "y" and "complex" in str(ei.value)
    assert 0.35 < ei.value.time <= (0.45 if solver == "rk4" else 1.0) and ei.value.result is not None  # rk45: one step


def test_derivative_that_turns_none_later_is_named():
    d = diagram(Deriv(lambda c: None if c.t > 0.3 else -c.x))
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(d, 1.0, dt=0.1)
    assert ei.value.block == "odd" and "returned None" in str(ei.value)
    assert not isinstance(ei.value, E.NonFiniteError)


class Ball(BouncingBall):
    def __init__(self, reset):
        super().__init__(name="ball")
        self._events.clear()
        self.declare_event("impact", lambda c: c.x[0], direction=-1, reset=reset)


@pytest.mark.parametrize("reset, says", [
    (lambda c: np.array([0.0, -0.8 * c.x[1]]), "(x_new, z_new)"),            # used to be KeyError: 'ball'
    (lambda c: (np.array([0.0, 1.0, 2.0]), None), "shape (3,), declared (2,)"),
    (lambda c: (None, np.zeros(1)), "no discrete state"),
    (lambda c: 1 / 0, "ZeroDivisionError"),
])
@pytest.mark.parametrize("solver", ["rk4", "rk45"])
def test_bad_reset_names_block_and_event(reset, says, solver):
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(diagram(Ball(reset)), 1.0, solver=solver)
    err = ei.value
    assert err.block == "ball" and "event 'impact'" in str(err) and says in str(err)
    assert err.time == pytest.approx(np.sqrt(2 / 9.81), abs=1e-6) and err.result is not None


class BadHold(Hold):
    def __init__(self, update):
        super().__init__(2, 0.1, name="zoh")
        self._updates.clear()
        self.declare_periodic_update(0.1, update)


@pytest.mark.parametrize("update, says", [
    (lambda c: np.zeros(3), "shape (3,), declared (2,)"),
    (lambda c: np.zeros(2) if c.t < 0.25 else np.zeros(5), "shape (5,), declared (2,)"),
    (lambda c: {}["missing"] if c.t > 0.25 else np.zeros(2), "KeyError"),
])
@pytest.mark.parametrize("solver", ["rk4", "rk45"])
def test_bad_periodic_update_names_the_block(update, says, solver):
    d = diagram(Source(n=2, name="src"), BadHold(update), connect=[("src.y", "zoh.u")])
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(d, 1.0, solver=solver)
    err = ei.value
    assert err.block == "zoh" and "periodic update" in str(err) and says in str(err)
    assert err.result is not None and err.time <= 0.3 + 1e-9


def test_vector_guard_names_the_event():
    class Vec(BouncingBall):
        def __init__(self):
            super().__init__(name="ball")
            self.declare_event("both", lambda c: c.x, direction=0)  # used to be "only 0-dimensional arrays..."

    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(diagram(Vec()), 1.0)
    assert ei.value.block == "ball" and "event 'both'" in str(ei.value) and "one event per component" in str(ei.value)


def test_diagram_input_of_the_wrong_shape():
    b = blocks.DiagramBuilder()
    b.add(lag())
    b.export_input("plant.u", name="u")
    d = b.build()
    with pytest.raises(E.ShapeMismatchError) as ei:
        blocks.simulate(d, 1.0, inputs={"u": [1.0, 2.0]})
    assert ei.value.port == "u" and "(2,)" in str(ei.value) and "(1,)" in str(ei.value)
    with pytest.raises(E.ShapeMismatchError) as ei:
        blocks.simulate(d, 1.0, inputs={"u": lambda t: [t, t]})
    assert ei.value.port == "u" and "(2,)" in str(ei.value) and "function of t" in str(ei.value)
    with pytest.raises(E.ShapeMismatchError):
        blocks.simulate(d, 1.0, inputs={"u": "one"})


@pytest.mark.parametrize("t_final, says", [(float("inf"), "finite"), (float("nan"), "nan"), ("soon", "number")])
def test_t_final_must_be_a_finite_number(t_final, says):
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.simulate(decay(), t_final)
    assert ei.value.parameter == "t_final" and says in str(ei.value)
    assert "before the start" not in str(ei.value)  # nan used to be reported as before the start time


def test_a_recording_too_large_for_memory_is_refused_before_allocating():
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.simulate(decay(), 1e9, dt=1e-3)  # 1e12 samples: used to be numpy's "Unable to allocate 14.6 TiB"
    msg = str(ei.value)
    assert "GiB" in msg and "record_dt" in msg and "record=" in msg and ei.value.parameter == "record_dt"


def test_simulate_needs_a_built_diagram():
    b = blocks.DiagramBuilder()
    b.add(lag())
    with pytest.raises(E.ArgumentTypeError) as ei:
        blocks.simulate(b, 1.0)
    assert "build()" in str(ei.value) and isinstance(ei.value, TypeError)
    with pytest.raises(E.ArgumentTypeError) as ei:
        blocks.simulate(lag("alone"), 1.0)
    assert "DiagramBuilder" in str(ei.value)


def test_block_without_super_init_is_explained():
    class Forgot(Block):
        def __init__(self):
            self.declare_output("y", (), lambda c: 0.0)

    with pytest.raises(E.BlockNotInitializedError) as ei:
        Forgot()
    msg = str(ei.value)
    assert "Forgot" in msg and "super().__init__" in msg and isinstance(ei.value, E.DeclarationError)
    assert not hasattr(Forgot.__new__(Forgot), "_inputs")  # still an AttributeError for hasattr


@pytest.mark.parametrize("max_step", [0.0, -1.0])
def test_max_step_must_be_positive(max_step):
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.simulate(decay(), 1.0, solver="rk45", max_step=max_step)
    assert ei.value.parameter == "max_step" and "max_step must be > 0" in str(ei.value)


@pytest.mark.parametrize("kw, close", [("tolerence", "rtol"), ("stepsize", "dt"), ("recrod", "record"),
                                       ("method", "solver")])
def test_unknown_keyword_suggests_the_close_one(kw, close):
    with pytest.raises(E.UnknownKeywordError) as ei:
        blocks.simulate(decay(), 1.0, **{kw: 1e-3})
    assert isinstance(ei.value, TypeError) and ei.value.keyword == kw
    assert f"'{kw}'" in str(ei.value) and f"'{close}'" in str(ei.value)


@pytest.mark.parametrize("d, name", [({"dt": "abc"}, "dt"), ({"solver": "rk45", "rtol": [1e-3]}, "rtol"),
                                     ({"max_steps": 2.5}, "max_steps"), ({"dtt": 1e-3}, "dtt")])
def test_solver_config_from_dict_checks_values(d, name):
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.SolverConfig.from_dict(d)
    assert ei.value.parameter == name and name in str(ei.value)


def test_function_block_says_that_input_shapes_declares_the_inputs():
    with pytest.raises(E.DeclarationError) as ei:
        L.Function(lambda u: -u)
    assert "input_shapes" in str(ei.value) and "input_shapes=[()]" in str(ei.value)
    f = L.Function(lambda u: -u, input_shapes=[()])  # the fix the message gives works
    assert list(f.input_ports) == ["u"]


def test_product_docstring_and_behaviour_agree():
    # the docstring said 1/0 gives a reported inf; a constant 0.0 raises ZeroDivisionError
    doc = L.Product.__doc__
    assert "raises" in doc and "BlockRuntimeError" in doc and "NonFiniteError" in doc
    for source, kind in ((L.Constant(0.0, name="zero"), E.BlockRuntimeError), (L.Sine(name="zero"), E.NonFiniteError)):
        d = diagram(source, L.Product("/", name="inv"), connect=[("zero.y", "inv.u")])
        with pytest.raises(kind) as ei:
            blocks.simulate(d, 0.1)
        assert ei.value.block == "inv" and ei.value.time == 0.0 and ei.value.result is not None


def test_algebraic_loop_message_names_blocks_that_exist():
    # it suggested "a Delay", which blocks.library does not have
    class Sq(Block):
        def __init__(self, name):
            super().__init__(name)
            self.declare_input("u", ())
            self.declare_output("y", (), lambda c: c.u["u"] ** 2)

    b = blocks.DiagramBuilder()
    b.add(Sq("a"))
    b.add(Sq("b"))
    b.connect("a.y", "b.u")
    b.connect("b.y", "a.u")
    with pytest.raises(E.AlgebraicLoopError) as ei:
        b.build()
    import re
    msg = str(ei.value)
    named = set(re.findall(r"\ban? ([A-Z][A-Za-z]+)\b", msg))
    assert "Integrator" in named and named & {"UnitDelay", "Delay", "ZeroOrderHold"}
    assert all(hasattr(L, n) for n in named), named
