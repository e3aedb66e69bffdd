"""blocks.linearize on continuous diagrams: any number of states, named inputs/outputs, analysis points.

The truth is python-control on the same systems (interconnections, feedback, frequency responses).
"""

from __future__ import annotations

import numpy as np
import control as ct
import pytest

import blocks
from blocks import library as L
from blocks.errors import LinearizationError, ParameterError, UnknownNameError

S = [0.1j, 1j, 0.3 + 2j, 7j]


def _same_response(a, b, points=S, tol=1e-12):
    for s in points:
        np.testing.assert_allclose(np.atleast_2d(ct.evalfr(a, s)), np.atleast_2d(ct.evalfr(b, s)),
                                   rtol=tol, atol=tol)


def test_one_state_closed_loop():
    # x' = -2 x (integrator in a loop with a gain); the old code failed inside python-control
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Gain(-2.0, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    d = b.build()
    lin = blocks.linearize(d)
    assert lin.A.tolist() == [[-2.0]] and lin.ninputs == 0 and lin.noutputs == 0
    lin = blocks.linearize(d, outputs=["i.y", "k.y"])
    assert lin.C.tolist() == [[1.0], [-2.0]] and lin.output_labels == ["i_y", "k_y"]
    assert lin.state_labels == ["i_x"]
    resp = ct.initial_response(lin, T=np.linspace(0, 1, 5), X0=[1.0])
    np.testing.assert_allclose(resp.outputs[0], np.exp(-2 * resp.time), rtol=1e-3)


def test_zero_states_static_diagram():
    b = blocks.DiagramBuilder()
    b.add(L.Gain(np.array([[1.0, 2.0], [3.0, 4.0]]), name="k"))
    b.export_input("k.u", name="u")
    b.export_output("k.y", name="y")
    lin = blocks.linearize(b.build(), inputs=["u[1]"], outputs=["y"])
    assert lin.nstates == 0
    assert lin.D.tolist() == [[2.0], [4.0]]
    assert lin.input_labels == ["u[1]"] and lin.output_labels == ["y[0]", "y[1]"]


def _mimo_loop():
    """r (2) -> e = r - y -> ctrl (gain K) -> plant (2x2 state space) -> y."""
    A = np.array([[-1.0, 2.0, 0.0], [0.0, -3.0, 1.0], [1.0, 0.0, -0.5]])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.2]])
    C = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    K = np.array([[2.0, 0.5], [-0.3, 1.5]])
    P = ct.ss(A, B, C, np.zeros((2, 2)))
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace(P, name="plant"))
    b.add(L.Gain(K, name="ctrl"))
    b.add(L.Sum("+-", shape=2, name="err"))
    b.export_input("err.u0", name="r")
    b.connect("plant.y", "err.u1")
    b.connect("err.y", "ctrl.u")
    b.connect("ctrl.y", "plant.u")
    b.export_output("plant.y", name="y")
    return b.build(), P, ct.ss([], [], [], K)


def test_inputs_and_outputs_by_name_and_component():
    d, P, K = _mimo_loop()
    T = ct.feedback(ct.series(K, P), np.eye(2))                  # r -> y
    lin = blocks.linearize(d, inputs=["r[1]"], outputs=["plant.y[0]"])
    assert (lin.ninputs, lin.noutputs) == (1, 1)
    assert lin.input_labels == ["r[1]"] and lin.output_labels == ["plant_y[0]"]
    _same_response(lin, T[0, 1])
    full = blocks.linearize(d)                                  # default: the exported r and y
    _same_response(full, T)
    assert full.input_labels == ["r[0]", "r[1]"] and full.output_labels == ["y[0]", "y[1]"]
    # an input disturbance at the plant input, as an analysis point on the controller output
    Sd = ct.feedback(P, K)                                       # d -> y: P (I + K P)^-1
    lin = blocks.linearize(d, inputs="ctrl.y[0]", outputs=["plant.y"])
    assert lin.input_labels == ["ctrl_y[0]"] and lin.output_labels == ["plant_y[0]", "plant_y[1]"]
    _same_response(lin, Sd[:, 0])
    # the names work with python-control's own indexing by signal name
    assert lin.find_outputs("plant_y") == [0, 1]


def test_loop_transfer_at_an_analysis_point_is_c_times_p():
    Pc = ct.tf([2.0], [1.0, 3.0, 2.0])
    Cc = ct.tf([1.5, 0.8], [1.0, 0.0])                          # PI: 1.5 + 0.8 / s
    inner = blocks.DiagramBuilder(name="ctrl")                  # the controller as a subdiagram
    inner.add(L.Sum("+-", shape=1, name="err"))
    inner.add(L.TransferFunction(Cc, name="pi"))
    inner.connect("err.y", "pi.u")
    inner.export_input("err.u0", name="r")
    inner.export_input("err.u1", name="y")
    inner.export_output("pi.y", name="u")
    b = blocks.DiagramBuilder()
    b.add(inner.build())
    b.add(L.TransferFunction(Pc, name="plant"))
    b.connect("ctrl.u", "plant.u")
    b.connect("plant.y", "ctrl.y")
    b.export_input("ctrl.r", name="r")
    b.export_output("plant.y", name="y")
    d = b.build()
    Lref = ct.series(Cc, Pc)                                    # L = C P, computed by python-control
    L_ = blocks.loop_transfer(d, "ctrl.pi.y")
    _same_response(L_, Lref)
    assert L_.input_labels == ["ctrl_pi_y[0]"] == L_.output_labels   # a (1,) port
    _same_response(blocks.loop_transfer(d, "plant.y"), Lref)       # SISO: the same at the plant output
    _same_response(blocks.loop_transfer(d, "ctrl.pi.y", sign=+1), -Lref)
    G = blocks.linearize(d, inputs="ctrl.pi.y", outputs="ctrl.pi.y", openings="ctrl.pi.y")
    _same_response(G, -Lref)                                    # the raw opened transfer: du -> -C P du
    # closing L again gives the diagram's own closed loop r -> y
    _same_response(blocks.linearize(d), ct.feedback(Lref))
    # cut at the plant output: r -> y is the plant driven by the controller, y not fed back
    _same_response(blocks.linearize(d, openings="plant.y"), Lref)


def test_nonlinear_loop_transfer_at_an_operating_point():
    # pendulum theta'' = -(g/l) sin(theta) - b theta' + u with a PD controller, cut at the torque
    from tests.engine._blocks import Pendulum
    b = blocks.DiagramBuilder()
    b.add(Pendulum(x0=(0.4, 0.0), name="pend"))
    b.add(L.Gain(-np.array([[3.0, 1.0]]), name="pd"))
    b.connect("pend.y", "pd.u")
    b.connect("pd.y", "pend.u")
    d = b.build()
    g, ll, damp, th = 9.81, 1.0, 0.2, 0.4
    P = ct.ss([[0, 1], [-(g / ll) * np.cos(th), -damp]], [[0], [1]], np.eye(2), np.zeros((2, 1)))
    Lref = ct.series(P, ct.ss([], [], [], [[3.0, 1.0]]))       # C P with the PD gain [3, 1]
    _same_response(blocks.loop_transfer(d, "pd.y", x0={"pend": [th, 0.0]}), Lref)


def test_hybrid_loop_without_a_period_is_a_typed_error():
    # a ZOH closes the loop: a continuous linearization would hold the sample and return A = [[0, 1], [0, 0]]
    P = ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)))
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace(P, name="plant"))
    b.add(L.Gain(-np.array([[2.0, 3.0]]), name="k"))
    b.add(L.ZeroOrderHold(0.1, shape=1, name="zoh"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "zoh.u")
    b.connect("zoh.y", "plant.u")
    with pytest.raises(LinearizationError, match="zoh") as e:
        blocks.linearize(b.build())
    assert e.value.block == "zoh"


def test_discrete_states_that_do_not_enter_are_ignored():
    # a ZOH that only observes the loop does not change the continuous linearization
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(name="i"))
    b.add(L.Gain(-2.0, name="k"))
    b.add(L.ZeroOrderHold(0.1, name="zoh"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    b.connect("i.y", "zoh.u")
    assert blocks.linearize(b.build(), outputs="i.y").A.tolist() == [[-2.0]]


def test_bad_names_are_typed_errors_with_suggestions():
    d, _, _ = _mimo_loop()
    with pytest.raises(UnknownNameError, match="plant.y"):
        blocks.linearize(d, outputs=["plant.yy"])
    with pytest.raises(UnknownNameError, match="out of range"):
        blocks.linearize(d, inputs=["r[2]"])
    with pytest.raises(UnknownNameError, match="'plant.u'"):
        blocks.linearize(d, inputs=["plant.u"])             # an input port is no signal
    with pytest.raises(UnknownNameError, match="twice"):
        blocks.linearize(d, outputs=["y", "y[0]"])
    with pytest.raises(ParameterError, match="sign"):
        blocks.loop_transfer(d, "ctrl.y", sign=0)
    with pytest.raises(ParameterError, match="x0"):
        blocks.linearize(d, x0=[0.0])


def test_frequency_response_bode_and_nyquist_through_python_control():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    d, P, K = _mimo_loop()
    omega = np.logspace(-2, 2, 30)
    resp = blocks.frequency_response(d, "r[0]", "plant.y[1]", omega)
    ref = ct.frequency_response(ct.feedback(ct.series(K, P), np.eye(2))[1, 0], omega)
    np.testing.assert_allclose(resp.complex, ref.complex, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(resp.omega, omega)
    mimo = blocks.frequency_response(d, ["r[0]", "r[1]"], "plant.y", omega)
    assert mimo.complex.shape == (2, 2, 30)
    cp = resp.plot()                                              # Bode, through python-control
    mag_line = cp.lines[0, 0][0]
    np.testing.assert_allclose(mag_line.get_ydata(), np.abs(ref.complex), rtol=1e-12)
    # Nyquist of the loop transfer at the first controller output, the second one cut: L = (K P)[0, 0]
    L_ = blocks.loop_transfer(d, "ctrl.y[0]", openings="ctrl.y[1]")
    Lref = ct.series(P, K)[0, 0]
    _same_response(L_, Lref)
    n = ct.nyquist_response(L_).count
    assert n == ct.nyquist_response(Lref).count
    # Nyquist's criterion: encirclements = unstable closed-loop poles - unstable open-loop poles
    unstable = lambda sys: int(np.sum(sys.poles().real > 0))
    assert n == unstable(ct.feedback(Lref)) - unstable(Lref)
    plt.close("all")


def test_unknown_keywords_name_the_closest_one():
    d, _, _ = _mimo_loop()
    with pytest.raises(blocks.errors.UnknownKeywordError, match="'outputs'"):
        blocks.linearize(d, output=["y"])
    with pytest.raises(blocks.errors.UnknownKeywordError, match="'openings'"):
        blocks.loop_transfer(d, "ctrl.y", opening="plant.y")
    with pytest.raises(blocks.errors.UnknownKeywordError, match="'free'"):
        blocks.trim(d, fre=["r"])
    assert blocks.linearize(d, context=d.create_context()).nstates == 3     # a named positional is fine


def _relaxing_loop():
    """x' = 2 - x: the equilibrium is x = 2; at the default x = 0 the derivative is 2."""
    from blocks import library as Lib
    b = blocks.DiagramBuilder("relax")
    b.add(Lib.Integrator(name="plant"))
    b.add(Lib.Constant(2.0, name="c"))
    b.add(Lib.Sum("-+", name="s"))
    b.connect("plant.y", "s.u0")
    b.connect("c.y", "s.u1")
    b.connect("s.y", "plant.u")
    b.export_output("plant.y", "y")
    return b.build()


def test_linearize_off_equilibrium_warns_with_the_residual():
    import warnings
    from blocks.errors import NotEquilibriumWarning
    d = _relaxing_loop()
    with pytest.warns(NotEquilibriumWarning, match=r"not an equilibrium.*d\(plant_x\)/dt = 2\b.*trim"):
        sys = blocks.linearize(d)
    np.testing.assert_array_equal(sys.derivative_residual, [2.0])
    np.testing.assert_array_equal(sys.A, [[-1.0]])  # the Jacobian itself is right; the point is not a rest point
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # at the equilibrium: no warning, a zero residual
        at_rest = blocks.linearize(d, x0=[2.0])
    np.testing.assert_array_equal(at_rest.derivative_residual, [0.0])
