"""Engine results against analytic solutions, scipy and python-control."""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg

import blocks
from _blocks import LTI, BouncingBall, Hold, MatGain, Pendulum


def double_integrator():
    b = blocks.DiagramBuilder()
    b.add(LTI([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1)), x0=[1.0, 0.0], name="plant"))
    b.add(MatGain([[-2.0, -3.0]], name="k"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "plant.u")
    return b.build()


X1_EXACT = 2 * math.exp(-10) - math.exp(-20)  # closed-loop poles -1, -2


@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau", "lsoda"])
def test_double_integrator_adaptive(solver):
    res = blocks.simulate(double_integrator(), 10.0, solver=solver, rtol=1e-10, atol=1e-12)
    assert res.t[-1] == 10.0
    assert abs(res["plant.y"][-1, 0] - X1_EXACT) < 1e-9


def test_rk4_global_error_is_fourth_order():
    d = double_integrator()
    errs = [abs(blocks.simulate(d, 10.0, solver="rk4", dt=h)["plant.y"][-1, 0] - X1_EXACT)
            for h in (0.2, 0.1, 0.05)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.8 < p < 4.2 for p in orders), orders
    e_euler = [abs(blocks.simulate(d, 10.0, solver="euler", dt=h)["plant.y"][-1, 0] - X1_EXACT)
               for h in (0.01, 0.005)]
    assert 0.9 < math.log2(e_euler[0] / e_euler[1]) < 1.1


def ball_impacts(g=9.81, e=0.8, h0=1.0, n=2):
    t, v, out = math.sqrt(2 * h0 / g), math.sqrt(2 * g * h0), []
    for _ in range(n):
        out.append(t)
        v *= e
        t += 2 * v / g
    return out


@pytest.mark.parametrize("solver,kw", [("rk45", dict(rtol=1e-10, atol=1e-12)), ("rk4", dict(dt=1e-2)),
                                       ("rk4", dict(dt=0.07))])
def test_bouncing_ball_impact_times(solver, kw):
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    res = blocks.simulate(b.build(), 1.5, solver=solver, **kw)
    impacts = [e.time for e in res.events_named("impact")]
    exact = ball_impacts()
    assert len(impacts) == 2
    assert exact[0] == pytest.approx(0.45152, abs=1e-5) and exact[1] == pytest.approx(1.17396, abs=1e-5)
    # RK4 integrates the parabola exactly, so only event location limits the fixed-step times, even on a
    # coarse grid whose points miss the impacts by up to half a step
    assert np.allclose(impacts, exact, atol=1e-6, rtol=0), (impacts, exact)
    assert all(e.direction == -1 for e in res.events)
    assert np.all(res["ball.h"] > -1e-9)


def test_sampled_data_zoh_equals_exact_discretisation():
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[1.5, 0.7]])
    T = 0.1
    b = blocks.DiagramBuilder()
    b.add(LTI(A, B, np.eye(2), np.zeros((2, 1)), x0=[1.0, -0.5], name="plant"))
    b.add(Hold(2, T, name="zoh"))
    b.add(MatGain(-K, name="k"))
    b.connect("plant.y", "zoh.u")
    b.connect("zoh.y", "k.u")
    b.connect("k.y", "plant.u")
    d = b.build()
    # exact: x_{k+1} = Phi x_k + Gam u_k, u_k = -K x_k
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Phi, Gam = M[:2, :2], M[:2, 2:]
    xs = [np.array([1.0, -0.5])]
    for _ in range(30):
        xs.append(Phi @ xs[-1] + Gam @ (-K @ xs[-1]))
    xs = np.array(xs)
    for solver, kw in [("rk4", dict(dt=1e-3, record_dt=T)), ("dop853", dict(rtol=1e-13, atol=1e-14, record_dt=T))]:
        res = blocks.simulate(d, 3.0, solver=solver, **kw)
        assert np.allclose(res.t, T * np.arange(31), atol=1e-12)
        assert np.abs(res["plant.y"] - xs).max() < 1e-10, solver
        # the hold sampled at t = 0 (first sample at the start time)
        assert np.allclose(res["zoh.y"][0], [1.0, -0.5])


def pendulum_diagram():
    b = blocks.DiagramBuilder()
    b.add(Pendulum(x0=(0.8, 0.0), name="pend"))
    b.add(LTI([[-1.0]], [[1.0, 0.0]], [[-2.0]], [[-3.0, -1.0]], x0=[0.0], name="ctrl"))
    b.connect("pend.y", "ctrl.u")
    b.connect("ctrl.y", "pend.u")
    return b.build()


def test_matches_python_control_interconnection():
    g, l, damp = 9.81, 1.0, 0.2

    def pend_rhs(t, x, u, params):
        return [x[1], -(g / l) * np.sin(x[0]) - damp * x[1] + u[0]]

    pend = ct.nlsys(pend_rhs, lambda t, x, u, params: x, inputs=["tau"], outputs=["th", "om"], states=2,
                    name="pend")
    ctrl = ct.ss([[-1.0]], [[1.0, 0.0]], [[-2.0]], [[-3.0, -1.0]], inputs=["th", "om"], outputs=["tau"],
                 name="ctrl")
    cl = ct.interconnect([pend, ctrl], inplist=[], outlist=["th", "om"], inputs=[], outputs=["th", "om"])
    T = np.linspace(0, 5, 51)
    ref = ct.input_output_response(cl, T, 0, X0=[0.8, 0.0, 0.0], solve_ivp_method="DOP853",
                                   solve_ivp_kwargs=dict(rtol=1e-12, atol=1e-13))
    res = blocks.simulate(pendulum_diagram(), 5.0, solver="dop853", rtol=1e-12, atol=1e-13, record_dt=0.1)
    assert np.abs(res["pend.y"][:, 0] - ref.outputs[0]).max() < 1e-8
    assert np.abs(res["pend.y"][:, 1] - ref.outputs[1]).max() < 1e-8


def test_linearize_nonlinear_diagram():
    d = pendulum_diagram()
    x0 = np.array([0.3, -0.2, 0.1])
    lin = blocks.linearize(d, x0=x0)
    g, l, damp = 9.81, 1.0, 0.2
    # analytic: tau = -2 xc - 3 th - om; th'' = -(g/l) sin th - b om + tau; xc' = -xc + th
    A_exact = np.array([[0.0, 1.0, 0.0],
                        [-(g / l) * math.cos(x0[0]) - 3.0, -damp - 1.0, -2.0],
                        [1.0, 0.0, -1.0]])
    assert np.abs(lin.A - A_exact).max() < 1e-12
    assert lin.state_labels == ["pend_x[0]", "pend_x[1]", "ctrl_x[0]"]  # python-control allows no "." in names

    def rhs(t, x, u, params):
        tau = -2 * x[2] - 3 * x[0] - x[1]
        return [x[1], -(g / l) * np.sin(x[0]) - damp * x[1] + tau, -x[2] + x[0]]

    sys = ct.nlsys(rhs, None, inputs=0, states=3)
    # python-control differentiates numerically; its default eps = 1e-6 alone costs ~1.4e-6 here
    ref = ct.linearize(sys, x0, 0, eps=1e-8)
    assert np.abs(lin.A - ref.A).max() < 1e-6


def test_linearize_with_exported_io_matches_state_space():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [2.0]])
    C = np.array([[1.0, 0.5]])
    D = np.array([[0.25]])
    b = blocks.DiagramBuilder()
    b.add(LTI(A, B, C, D, x0=[0.0, 0.0], name="p"))
    b.export_input("p.u", name="u")
    b.export_output("p.y", name="y")
    lin = blocks.linearize(b.build(), u0=[0.0])
    for ours, ref in zip((lin.A, lin.B, lin.C, lin.D), (A, B, C, D)):
        assert np.array_equal(ours, ref)
