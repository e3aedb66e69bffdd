"""Every wiring and runtime error is typed and names the culprit."""

import numpy as np
import pytest

import blocks
from blocks import errors as E
from _blocks import LTI, Blowup, BouncingBall, MatGain, Pendulum, Source, Square


def lti(name, n_in=1, n_out=2, feed=False):
    D = np.ones((n_out, n_in)) if feed else np.zeros((n_out, n_in))
    return LTI(-np.eye(2), np.ones((2, n_in)), np.ones((n_out, 2)), D, x0=[0.0, 0.0], name=name)


def test_unconnected_input_names_port():
    b = blocks.DiagramBuilder()
    b.add(lti("plant"))
    with pytest.raises(E.UnconnectedInputError) as ei:
        b.build()
    assert ei.value.block == "plant" and ei.value.port == "u"
    assert "plant.u" in str(ei.value) and "export_input" in str(ei.value)


def test_input_wired_twice():
    b = blocks.DiagramBuilder()
    b.add(Source(name="s1"))
    b.add(Source(name="s2"))
    b.add(lti("plant"))
    b.connect("s1.y", "plant.u")
    b.connect("s2.y", "plant.u")
    with pytest.raises(E.DoubleWiringError) as ei:
        b.build()
    msg = str(ei.value)
    assert "plant.u" in msg and "s1.y" in msg and "s2.y" in msg and "Sum" in msg


def test_shape_mismatch_shows_both_ends_and_shapes():
    b = blocks.DiagramBuilder()
    b.add(lti("plant", n_out=2))
    b.add(MatGain(np.ones((1, 3)), name="k"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "plant.u")
    with pytest.raises(E.ShapeMismatchError) as ei:
        b.build()
    msg = str(ei.value)
    assert "plant.y" in msg and "(2,)" in msg and "k.u" in msg and "(3,)" in msg


def test_unknown_names_suggest_close_matches():
    b = blocks.DiagramBuilder()
    b.add(lti("plant"))
    b.add(MatGain(np.ones((1, 2)), name="gain"))
    with pytest.raises(E.UnknownNameError) as ei:
        b.connect("plnat.y", "gain.u")
    assert "did you mean 'plant'" in str(ei.value).lower() and ei.value.block == "plnat"
    with pytest.raises(E.UnknownNameError) as ei:
        b.connect("plant.yy", "gain.u")
    assert "'y'" in str(ei.value) and ei.value.port == "yy"
    with pytest.raises(E.UnknownNameError) as ei:
        b.connect("plant.y", "gain.y")
    assert "is an output port" in str(ei.value)


def test_duplicate_names():
    b = blocks.DiagramBuilder()
    b.add(lti("plant"))
    with pytest.raises(E.DuplicateNameError) as ei:
        b.add(lti("plant"))
    assert ei.value.block == "plant"


def test_algebraic_loop_prints_port_chain():
    b = blocks.DiagramBuilder()
    b.add(Square(name="a"))
    b.add(Square(name="b"))
    b.connect("a.y", "b.u")
    b.connect("b.y", "a.u")
    with pytest.raises(E.AlgebraicLoopError) as ei:
        b.build()
    chain = ei.value.loop
    assert chain[0] == chain[-1] and len(chain) == 5
    text = " -> ".join(chain)
    assert text in ("a.u -> a.y -> b.u -> b.y -> a.u", "b.u -> b.y -> a.u -> a.y -> b.u")
    assert text in str(ei.value) and "UnitDelay" in str(ei.value) and "feedthrough=()" in str(ei.value)


def test_no_false_loop_through_a_state_output():
    # plant.y has no feedthrough: the loop plant -> square -> plant is fine at the port level
    b = blocks.DiagramBuilder()
    b.add(lti("plant", n_in=2, n_out=2))
    b.add(Square(2, name="sq"))
    b.connect("plant.y", "sq.u")
    b.connect("sq.y", "plant.u")
    b.build()


def test_loop_across_hierarchy_levels():
    inner = blocks.DiagramBuilder("inner")
    inner.add(Square(name="s"))
    inner.export_input("s.u", name="u")
    inner.export_output("s.y", name="y")
    sub = inner.build()
    assert sub.output_ports["y"].feedthrough == ("u",)
    b = blocks.DiagramBuilder()
    b.add(sub)
    b.add(Square(name="t"))
    b.connect("inner.y", "t.u")
    b.connect("t.y", "inner.u")
    with pytest.raises(E.AlgebraicLoopError) as ei:
        b.build()
    assert "inner.s.u" in ei.value.loop


def test_hierarchical_names_and_results():
    inner = blocks.DiagramBuilder("robot")
    inner.add(Pendulum(name="arm"))
    inner.add(MatGain([[-1.0, -0.5]], name="pd"))
    inner.connect("arm.y", "pd.u")
    inner.connect("pd.y", "arm.u")
    inner.export_output("arm.y", name="q")
    b = blocks.DiagramBuilder()
    b.add(inner.build())
    d = b.build()
    res = blocks.simulate(d, 0.1, dt=0.01)
    assert "robot.arm.y" in res.names and "robot.q" in res.names
    assert np.array_equal(res["robot.q"], res["robot.arm.y"])
    assert "robot.arm.y" in d.connection_table() and "robot.pd.u" in d.connection_table()
    dot = d.to_dot()
    assert dot.startswith("digraph") and "cluster_robot" in dot


@pytest.mark.filterwarnings("ignore:overflow")
def test_nonfinite_state_stops_with_block_and_time_and_keeps_result():
    b = blocks.DiagramBuilder()
    b.add(Pendulum(name="calm"))
    b.add(Blowup(1.0, name="bomb"))
    b.add(MatGain([[0.0, 0.0]], name="k"))
    b.connect("calm.y", "k.u")
    b.connect("k.y", "calm.u")
    d = b.build()
    # fixed step: the state overflows; adaptive: the step size collapses first. Both name the block.
    for solver, kind, kw in (("rk4", E.NonFiniteError, {"dt": 1e-3}), ("rk45", E.SimulationError, {})):
        with pytest.raises(kind) as ei:
            blocks.simulate(d, 2.0, solver=solver, **kw)
        err = ei.value
        assert err.block == "bomb" and "bomb" in str(err)
        assert 0.9 < err.time <= 1.05  # escape time 1/x0 = 1 s
        assert err.result is not None and err.result.status == "error"
        assert len(err.result.t) > 10 and np.all(np.isfinite(err.result["calm.y"]))


def test_block_exception_names_block():
    class Bad(Square):
        def __init__(self):
            super().__init__(name="bad")
            self._outputs.clear()
            self.declare_output("y", (1,), self.calc, feedthrough=())

        def calc(self, c):
            if c.t > 0.5:
                raise ValueError("sensor unplugged")
            return np.zeros(1)

    b = blocks.DiagramBuilder()
    b.add(Bad())
    b.add(Source(name="src"))
    b.add(lti("plant"))
    b.connect("src.y", "bad.u")
    b.connect("bad.y", "plant.u")
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(b.build(), 1.0, dt=0.1)
    assert ei.value.block == "bad" and "sensor unplugged" in str(ei.value) and ei.value.result is not None


def test_parameter_errors_name_parameter():
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    d = b.build()
    with pytest.raises(E.ParameterError) as ei:
        blocks.simulate(d, 1.0, params={"ball.gg": 1.0})
    assert ei.value.parameter == "gg" and "'g'" in str(ei.value)
    with pytest.raises(E.ParameterError) as ei:
        blocks.simulate(d, 1.0, params={"bal.g": 1.0})
    assert "ball.g" in str(ei.value)
    with pytest.raises(E.ParameterError):
        blocks.simulate(d, 1.0, params={"ball.g": [1.0, 2.0]})
    with pytest.raises(E.ParameterError):
        blocks.simulate(d, 1.0, params={"ball.g": float("nan")})


def test_solver_options_validated_and_unknown_keywords_rejected():
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    d = b.build()
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.simulate(d, 1.0, solver="rk54")
    assert "rk45" in str(ei.value)
    with pytest.raises(E.SolverConfigError):
        blocks.simulate(d, 1.0, solver="rk4", dt=-1.0)
    with pytest.raises(E.SolverConfigError):
        blocks.simulate(d, 1.0, solver="rk4", dt=0.01, record_dt=0.015)
    with pytest.raises(TypeError):
        blocks.simulate(d, 1.0, stepsize=0.1)
    with pytest.raises(E.UnknownNameError):
        blocks.simulate(d, 1.0, record=["ball.hh"])


def test_feedthrough_misdeclaration_is_explained():
    class Sneaky(Square):
        def __init__(self):
            super().__init__(name="sneaky")
            self._outputs.clear()
            self.declare_output("y", (1,), lambda c: c.u["u"], feedthrough=())

    b = blocks.DiagramBuilder()
    b.add(Sneaky())
    b.add(lti("plant", n_out=1))
    b.connect("sneaky.y", "plant.u")
    b.connect("plant.y", "sneaky.u")
    with pytest.raises(E.BlockRuntimeError) as ei:
        blocks.simulate(b.build(), 1.0, dt=0.1)
    assert ei.value.block == "sneaky" and "feedthrough" in str(ei.value)


def test_terminal_event_with_error_text():
    from blocks import Block

    class Barrier(Block):
        def __init__(self):
            super().__init__("barrier")
            self.declare_input("u", (2,))
            self.declare_output("y", (), lambda c: 0.0, feedthrough=())
            self.declare_event("limit", lambda c: 0.5 - c.u["u"][0], direction=-1,
                               error="barrier constraint reached")

    b = blocks.DiagramBuilder()
    b.add(Pendulum(x0=(0.0, 2.0), name="p"))
    b.add(Barrier())
    b.add(MatGain([[0.0, 0.0]], name="k"))
    b.connect("p.y", "barrier.u")
    b.connect("p.y", "k.u")
    b.connect("k.y", "p.u")
    with pytest.raises(E.TerminalEventError) as ei:
        blocks.simulate(b.build(), 2.0, dt=1e-2)
    err = ei.value
    assert err.block == "barrier" and "barrier constraint reached" in str(err)
    th = err.result.context.x[0]
    assert abs(th - 0.5) < 1e-9  # stopped on the constraint, not a step later


def test_diagram_input_needs_a_value():
    b = blocks.DiagramBuilder()
    b.add(lti("plant"))
    b.export_input("plant.u", name="u")
    d = b.build()
    with pytest.raises(E.UnconnectedInputError) as ei:
        blocks.simulate(d, 1.0)
    assert "inputs={'u'" in str(ei.value)
    res = blocks.simulate(d, 1.0, inputs={"u": lambda t: np.array([np.sin(t)])}, solver="rk45", rtol=1e-10)
    assert res.t[-1] == 1.0


def test_zeno_events_stop_with_a_typed_error():
    # restitution 0.5: impacts accumulate at t = sqrt(2/g) (1 + 2 e / (1 - e)) = 1.354 s
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    d = b.build()
    with pytest.raises(E.SimulationError) as ei:
        blocks.simulate(d, 2.0, solver="rk45", rtol=1e-10, atol=1e-12, params={"ball.e": 0.5})
    assert ei.value.block == "ball" and "Zeno" in str(ei.value)
    assert 1.3 < ei.value.time < 1.36 and ei.value.result is not None


@pytest.mark.filterwarnings("ignore:invalid value")
def test_nonfinite_output_without_state_is_reported():
    from blocks import Block

    class Sqrt(Block):
        def __init__(self):
            super().__init__("root")
            self.declare_input("u", (1,))
            self.declare_output("y", (1,), lambda c: np.sqrt(c.u["u"]))

    b = blocks.DiagramBuilder()
    b.add(Source(1.0, 1.0, name="s"))   # sin t turns negative after t = pi
    b.add(Sqrt())
    b.connect("s.y", "root.u")
    with pytest.raises(E.NonFiniteError) as ei:
        blocks.simulate(b.build(), 4.0, dt=0.01)
    assert ei.value.block == "root" and ei.value.port == "y"
    assert ei.value.time == pytest.approx(np.pi, abs=0.011)
