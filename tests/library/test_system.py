"""Library blocks inside simulated diagrams, against python-control and analytic solutions."""

import math

import control as ct
import numpy as np
import pytest

import blocks
from blocks.errors import SymbolicUnsupportedError
import blocks.library as L

TIGHT = dict(solver="rk45", rtol=1e-10, atol=1e-12)


def _step_into(tf, input_index=0):
    b = blocks.DiagramBuilder()
    m = tf.ninputs
    b.add(L.Step(0.0, np.zeros(m), np.eye(m)[input_index], name="step"))
    b.add(L.TransferFunction(tf, name="g"))
    b.connect("step.y", "g.u")
    return b.build()


@pytest.mark.parametrize("tf", [ct.tf([2.0, 3.0, 1.0], [1.0, 2.0, 5.0]),      # biproper (D != 0)
                                ct.tf([1.0, 3.0], [1.0, 0.8, 4.0]),            # strictly proper, lightly damped
                                ct.tf([6.0], [1.0, 6.0, 11.0, 6.0])])          # third order
def test_transfer_function_step_response_matches_control(tf):
    res = blocks.simulate(_step_into(tf), 10.0, record=["g.y"], record_dt=0.05, **TIGHT)
    truth = ct.step_response(tf, T=res.t).outputs
    assert len(res.t) == 201
    np.testing.assert_allclose(res["g.y"][:, 0], truth, rtol=0, atol=1e-8)


def test_mimo_transfer_function_step_response_matches_control():
    G = ct.tf([[[1.0], [1.0, 2.0]], [[3.0], [1.0, 0.0]]], [[[1.0, 1.0], [1.0, 3.0, 2.0]], [[1.0, 2.0], [1.0, 4.0]]])
    for j in range(2):
        res = blocks.simulate(_step_into(G, j), 6.0, record=["g.y"], record_dt=0.1, **TIGHT)
        # python-control converts a MIMO tf only with slycot: take the truth entry by entry
        truth = np.stack([ct.step_response(G[i, j], T=res.t).outputs for i in range(2)], axis=1)
        np.testing.assert_allclose(res["g.y"], truth, rtol=0, atol=1e-8)


def _piecewise_input(dt):
    # constant on [t_k, t_k+1): u[k] = sin(0.7 k) + 0.3 (the 1e-7 guards against t_k = k dt rounding down)
    return lambda t: [math.sin(0.7 * math.floor(t / dt + 1e-7)) + 0.3]


def _discrete_diagram(block, dt):
    b = blocks.DiagramBuilder()
    b.add(L.FromFunction(_piecewise_input(dt), shape=(1,), name="src"))
    b.add(block)
    b.connect("src.y", f"{block.name}.u")
    return b.build()


def _forced_response_on_grid(sysd, t, dt, x0=None):
    n = int(round(t[-1] / dt)) + 1
    k = np.arange(n)
    y = ct.forced_response(sysd, T=k * dt, U=np.sin(0.7 * k) + 0.3, X0=0 if x0 is None else x0).outputs
    y = np.atleast_2d(y)
    return y[:, np.floor(t / dt + 1e-7).astype(int)].T  # y(t) = y[k] for t_k <= t < t_k+1


def test_discrete_state_space_equals_forced_response_exactly():
    dt = 0.1
    sysd = ct.c2d(ct.ss([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0], [0.5, 1.0]], [[0.2], [0.0]]), dt)
    x0 = np.array([0.3, -0.2])
    res = blocks.simulate(_discrete_diagram(L.StateSpace(sysd, x0=x0, name="d"), dt), 3.0, solver="rk4", dt=0.025,
                          record=["d.y"])
    assert len(res.t) == 121  # samples at and between the sample hits
    np.testing.assert_allclose(res["d.y"], _forced_response_on_grid(sysd, res.t, dt, x0), rtol=0, atol=1e-12)


def test_discrete_transfer_function_equals_forced_response_exactly():
    dt = 0.05
    tf = ct.tf([0.5, -0.2, 0.1], [1.0, -1.2, 0.5], dt)
    res = blocks.simulate(_discrete_diagram(L.TransferFunction(tf, name="d"), dt), 2.0, solver="rk4", dt=0.025,
                          record=["d.y"])
    np.testing.assert_allclose(res["d.y"], _forced_response_on_grid(tf, res.t, dt), rtol=0, atol=1e-12)


def test_discrete_state_space_adaptive_driver_records_after_updates():
    dt = 0.1
    sysd = ct.c2d(ct.ss([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.2]]), dt)
    res = blocks.simulate(_discrete_diagram(L.StateSpace(sysd, name="d"), dt), 1.0, solver="rk45", record=["d.y"])
    np.testing.assert_allclose(res["d.y"], _forced_response_on_grid(sysd, res.t, dt), rtol=0, atol=1e-12)


def test_zero_order_hold_of_the_clock():
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c"))
    b.add(L.ZeroOrderHold(0.1, name="h"))
    b.add(L.Integrator(name="i"))
    b.connect("c.y", "h.u")
    b.connect("h.y", "i.u")
    res = blocks.simulate(b.build(), 0.35, solver="rk4", dt=0.05, record=["h.y", "i.y"])
    np.testing.assert_allclose(res["h.y"], 0.1 * np.floor(res.t / 0.1 + 1e-9), rtol=0, atol=1e-15)
    # integral of the staircase: 0.1 * (0 + 0.1 + 0.2) + 0.05 * 0.3
    assert res["i.y"][-1] == pytest.approx(0.045, abs=1e-14)


@pytest.mark.parametrize("solver, opts", [("rk45", dict(rtol=1e-10, atol=1e-12)), ("rk4", dict(dt=1e-3))])
def test_saturation_corners_are_located(solver, opts):
    b = blocks.DiagramBuilder()
    b.add(L.Sine(name="s"))
    b.add(L.Saturation(-0.5, 0.5, name="sat"))
    b.add(L.Integrator(name="i"))
    b.connect("s.y", "sat.u")
    b.connect("sat.y", "i.u")
    res = blocks.simulate(b.build(), 4.0, solver=solver, record=["i.y"], **opts)
    fired = [(e.block, e.name, e.direction) for e in res.events]
    assert fired == [("sat", "upper", 1), ("sat", "upper", -1), ("sat", "lower", -1)]
    np.testing.assert_allclose([e.time for e in res.events], [math.pi / 6, 5 * math.pi / 6, 7 * math.pi / 6],
                               rtol=0, atol=1e-9)
    # integral of the clipped sine over [0, 4]
    c = math.cos
    exact = (1 - c(math.pi / 6)) + 0.5 * (4 * math.pi / 6) + (c(5 * math.pi / 6) - c(7 * math.pi / 6)) - 0.5 * (4 - 7 * math.pi / 6)
    assert res["i.y"][-1] == pytest.approx(exact, abs=1e-7)


def test_oscillator_from_routing_blocks_and_fused_path():
    # x' = [x1, -x0] wired as Integrator -> Demux -> (Gain -1) -> Mux -> Integrator
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(2, x0=[1.0, 0.0], name="x"))
    b.add(L.Demux(2, name="split"))
    b.add(L.Gain(-1.0, name="neg"))
    b.add(L.Mux(2, name="join"))
    b.connect("x.y", "split.u")
    b.connect("split.y1", "join.u0")
    b.connect("split.y0", "neg.u")
    b.connect("neg.y", "join.u1")
    b.connect("join.y", "x.u")
    d = b.build()
    res = blocks.simulate(d, 2 * math.pi, record=["x.y"], solver="rk45", rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(res["x.y"][-1], [1.0, 0.0], rtol=0, atol=1e-9)
    r1 = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2, record=["x.y"])
    r2 = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2, record=["x.y"], fused=True)
    np.testing.assert_allclose(r2["x.y"], r1["x.y"], rtol=0, atol=1e-12)


def test_sampled_data_loop_interpreted_equals_fused():
    dt = 0.1
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, 0.0, 0.5, shape=(1,), name="ref"))
    b.add(L.Sum("+-", shape=(1,), name="err"))
    b.add(L.StateSpace(ct.ss([[1.0]], [[dt]], [[2.0]], [[1.5]], dt), name="pi"))  # discrete PI
    b.add(L.Saturation(-0.6, 0.6, shape=(1,), name="sat"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="plant"))
    for src, dst in [("ref.y", "err.u0"), ("plant.y", "err.u1"), ("err.y", "pi.u"), ("pi.y", "sat.u"),
                     ("sat.y", "plant.u")]:
        b.connect(src, dst)
    d = b.build()
    r1 = blocks.simulate(d, 5.0, solver="rk4", dt=1e-2, record=["plant.y", "sat.y"])
    r2 = blocks.simulate(d, 5.0, solver="rk4", dt=1e-2, record=["plant.y", "sat.y"], fused=True)
    for sig in ("plant.y", "sat.y"):
        np.testing.assert_allclose(r2[sig], r1[sig], rtol=0, atol=1e-12)
    assert abs(r1["plant.y"][-1, 0] - 0.5) < 0.05  # the integral action brings the plant to the reference


def test_linearized_transfer_function_diagram_has_the_tf_frequency_response():
    G = ct.tf([[[1.0], [1.0, 2.0]], [[3.0], [1.0, 0.0]]], [[[1.0, 1.0], [1.0, 3.0, 2.0]], [[1.0, 2.0], [1.0, 4.0]]])
    b = blocks.DiagramBuilder(name="d")
    b.add(L.TransferFunction(G, name="g"))
    b.export_input("g.u", name="u")
    b.export_output("g.y", name="y")
    lin = blocks.linearize(b.build())
    for s in (0.3j, 1j, 0.5 + 2j, 10j):
        np.testing.assert_allclose(ct.evalfr(lin, s), ct.evalfr(G, s), rtol=1e-12, atol=1e-14)


def test_linearized_issue_loop_is_a_minus_bkc():
    A, B, C = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2)
    K = np.array([[2.0, 3.0]])
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace(ct.ss(A, B, C, np.zeros((2, 1))), x0=[1.0, 0.0], name="plant"))
    b.add(L.Gain(-K, name="k"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "plant.u")
    lin = blocks.linearize(b.build())
    np.testing.assert_array_equal(lin.A, A - B @ K @ C)


def test_numeric_only_library_blocks_are_refused_by_the_symbolic_path():
    b = blocks.DiagramBuilder()
    b.add(L.FromFunction(lambda t: math.sin(t), name="src"))
    b.add(L.Integrator(name="i"))
    b.connect("src.y", "i.u")
    with pytest.raises(SymbolicUnsupportedError, match="'src'") as e:
        blocks.linearize(b.build())
    assert e.value.block == "src"
