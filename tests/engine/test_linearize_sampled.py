"""blocks.linearize on discrete and sampled-data diagrams: python-control's discrete systems as the truth.

A purely discrete diagram is a discrete-time system at its own rate; a loop closed through a hold
(continuous plant, discrete controller) is linearized exactly over a period the user names
(``period=``), and is a typed error without one.
"""

from __future__ import annotations

import numpy as np
import control as ct
import pytest

import blocks
from blocks import library as L
from blocks.errors import LinearizationError

TS = 0.1
PLANT = ct.tf([1.0], [1.0, 3.0, 2.0])
PI = ct.c2d(ct.tf([2.0, 1.0], [1.0, 0.0]), TS, "tustin")        # D != 0
Z = np.exp(1j * np.array([0.05, 0.4, 1.3, 2.9]))                 # points on the unit circle


def _same_response(a, b, tol=1e-11):
    for z in Z:
        np.testing.assert_allclose(np.atleast_2d(ct.evalfr(a, z)), np.atleast_2d(ct.evalfr(b, z)), rtol=tol, atol=tol)


def _loop(plant, controller, hold=True):
    b = blocks.DiagramBuilder()
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.TransferFunction(controller, name="ctrl"))
    b.add(L.TransferFunction(plant, name="plant"))
    b.export_input("e.u0", name="r")
    if hold:
        b.add(L.ZeroOrderHold(TS, shape=(1,), name="zoh"))
        b.connect("e.y", "zoh.u")
        b.connect("zoh.y", "ctrl.u")
    else:
        b.connect("e.y", "ctrl.u")
    b.connect("ctrl.y", "plant.u")
    b.connect("plant.y", "e.u1")
    return b.build()


def test_state_feedback_through_a_hold_is_the_zoh_discretisation():
    P = ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)))
    K = np.array([[2.0, 3.0]])
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace(P, name="plant"))
    b.add(L.Gain(-K, name="k"))
    b.add(L.ZeroOrderHold(TS, shape=1, name="zoh"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "zoh.u")
    b.connect("zoh.y", "plant.u")
    d = b.build()
    with pytest.raises(LinearizationError, match="period="):
        blocks.linearize(d)
    lin = blocks.linearize(d, outputs="plant.y", period=TS)
    Pd = ct.c2d(P, TS, "zoh")
    assert lin.dt == TS and lin.nstates == 2                     # the hold's sample adds no state
    np.testing.assert_allclose(lin.A, Pd.A - Pd.B @ K, rtol=0, atol=1e-13)
    np.testing.assert_allclose(lin.C, np.eye(2), atol=0)
    assert lin.state_labels == ["plant_x[0]", "plant_x[1]"]
    # twice the period: the map of two samples
    lin2 = blocks.linearize(d, outputs="plant.y", period=2 * TS)
    np.testing.assert_allclose(lin2.A, (Pd.A - Pd.B @ K) @ (Pd.A - Pd.B @ K), rtol=0, atol=1e-13)


def test_sampled_data_pi_loop_is_python_controls_discrete_closed_loop():
    d = _loop(PLANT, PI)
    with pytest.raises(LinearizationError, match="period="):
        blocks.linearize(d, inputs="r", outputs="plant.y")
    lin = blocks.linearize(d, inputs="r", outputs="plant.y", period=TS)
    Pd = ct.c2d(ct.ss(PLANT), TS, "zoh")
    truth = ct.feedback(ct.series(ct.ss(PI), Pd), 1)
    assert lin.dt == TS and lin.nstates == truth.nstates
    _same_response(lin, truth)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(lin.A)), np.sort_complex(truth.poles()),
                               atol=1e-12)
    # the loop transfer at the controller output: L = C Pd
    _same_response(blocks.loop_transfer(d, "ctrl.y", period=TS), ct.series(ct.ss(PI), Pd))


def test_a_discrete_diagram_is_python_controls_discrete_system():
    Pd = ct.c2d(ct.ss(PLANT), TS, "zoh")
    d = _loop(ct.tf(Pd), PI, hold=False)                        # every block discrete at TS
    lin = blocks.linearize(d, inputs="r", outputs="plant.y")     # no period needed: the diagram's rate
    truth = ct.feedback(ct.series(ct.ss(PI), Pd), 1)
    assert lin.dt == TS and lin.nstates == truth.nstates
    _same_response(lin, truth, tol=1e-10)
    _same_response(blocks.loop_transfer(d, "ctrl.y"), ct.series(ct.ss(PI), Pd), tol=1e-10)
    resp = blocks.frequency_response(d, "r", "plant.y", [0.3, 3.0])
    np.testing.assert_allclose(resp.complex, ct.frequency_response(truth, [0.3, 3.0]).complex, rtol=1e-10)


def test_two_rate_loop_equals_its_simulated_samples():
    # controller at 0.1 s, a measurement filter at 0.02 s: the map over 0.1 s against the simulation
    filt = ct.c2d(ct.tf([1.0], [0.05, 1.0]), 0.02, "zoh")
    b = blocks.DiagramBuilder()
    b.add(L.Step(step_time=0.0, shape=(1,), name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.ZeroOrderHold(TS, shape=(1,), name="zoh"))
    b.add(L.TransferFunction(PI, name="ctrl"))
    b.add(L.TransferFunction(PLANT, name="plant"))
    b.add(L.ZeroOrderHold(0.02, shape=(1,), name="adc"))
    b.add(L.TransferFunction(filt, name="filt"))
    for src, dst in [("r.y", "e.u0"), ("e.y", "zoh.u"), ("zoh.y", "ctrl.u"), ("ctrl.y", "plant.u"),
                     ("plant.y", "adc.u"), ("adc.y", "filt.u"), ("filt.y", "e.u1")]:
        b.connect(src, dst)
    d = b.build()
    res = blocks.simulate(d, 3.0, solver="rk45", rtol=1e-12, atol=1e-14, record=["plant.y"])
    lin = blocks.linearize(d, inputs="r.y", outputs="plant.y", period=TS)
    k = np.arange(31)
    ref = ct.forced_response(lin, k * TS, np.ones(31)).outputs
    idx = np.searchsorted(res.t, k * TS - 1e-9)
    np.testing.assert_allclose(res["plant.y"][idx, 0], ref, rtol=0, atol=1e-9)


def test_bad_periods():
    d = _loop(PLANT, PI)
    with pytest.raises(LinearizationError, match="multiple"):
        blocks.linearize(d, inputs="r", outputs="plant.y", period=0.15)
    with pytest.raises(blocks.errors.ParameterError, match="period"):
        blocks.linearize(d, inputs="r", outputs="plant.y", period=-1.0)


def test_trim_of_a_sampled_data_loop_then_its_linearization():
    # r = 1: the PI removes the error, so y = 1 and the plant input is 1 / P(0) = 2; the holds and the
    # controller's discrete state are unknowns of the trim (the fixed point of an instant's discrete work)
    d = _loop(PLANT, PI)
    op = blocks.trim(d, u0={"r": 1.0})
    assert op.residual < 1e-12
    res = blocks.simulate(d, 2.0, context=op, solver="rk45", rtol=1e-12, atol=1e-14, record=["plant.y", "ctrl.y"])
    np.testing.assert_allclose(res["plant.y"][:, 0], 1.0, atol=1e-9)     # it stays there
    np.testing.assert_allclose(res["ctrl.y"][:, 0], 2.0, atol=1e-9)
    lin = blocks.linearize(d, op, inputs="r", outputs="plant.y", period=TS)
    _same_response(lin, ct.feedback(ct.series(ct.ss(PI), ct.c2d(ct.ss(PLANT), TS, "zoh")), 1))
