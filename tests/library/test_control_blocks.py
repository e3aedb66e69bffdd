"""PID, LeadLag, FirstOrderLowPass, Derivative, StateFeedback and LQR against python-control, scipy and hand ODEs."""

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lsim

import blocks
import blocks.library as L
from blocks.errors import DeclarationError, ParameterError

PLANT = ct.tf([1.0], [1.0, 2.0, 1.0])


def pid_loop(pid, plant=PLANT, r=1.0):
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, final=r, name="r"))
    b.add(pid)
    b.add(L.TransferFunction(plant, name="p"))
    b.connect("r.y", f"{pid.name}.r"); b.connect("p.y", f"{pid.name}.y"); b.connect(f"{pid.name}.u", "p.u")
    return b.build()


@pytest.mark.parametrize("bw, cw", [(1.0, 1.0), (0.5, 0.0)])
def test_pid_closed_loop_matches_python_control(bw, cw):
    P, I, D, N = 2.0, 1.5, 0.4, 20.0
    d = pid_loop(L.PID(P, I, D, N, b=bw, c=cw, name="pid"))
    res = blocks.simulate(d, 8.0, solver="rk45", rtol=1e-11, atol=1e-12, record_dt=0.05)
    s = ct.tf("s")
    c_r, c_y = P * bw + I / s + D * N * cw * s / (s + N), P + I / s + D * N * s / (s + N)
    truth = ct.forced_response(ct.minreal(PLANT * c_r / (1 + PLANT * c_y), verbose=False), res.t,
                               np.ones_like(res.t)).outputs
    np.testing.assert_allclose(res["p.y"][:, 0], truth, atol=2e-7)


def test_ideal_form_equals_parallel_with_scaled_gains():
    a = blocks.simulate(pid_loop(L.PID(2.0, 0.75, 0.2, 20.0, form="ideal", name="pid")), 3.0, dt=5e-3)
    b = blocks.simulate(pid_loop(L.PID(2.0, 1.5, 0.4, 20.0, name="pid")), 3.0, dt=5e-3)
    np.testing.assert_allclose(a["p.y"], b["p.y"], rtol=0, atol=1e-12)


def _hand_pi(t_final, P, I, lo, hi, mode, kb=1.0):
    # plant dx/dt = -x + u, PI on e = 1 - x, integral term q
    def f(t, s):
        x, q = s
        e = 1.0 - x
        v = P * e + q
        u = min(max(v, lo), hi)
        dq = I * e
        if mode == "back_calculation":
            dq += kb * (u - v)
        elif mode == "clamping" and ((v > hi and dq > 0) or (v < lo and dq < 0)):
            dq = 0.0
        return [-x + u, dq]
    return solve_ivp(f, (0, t_final), [0.0, 0.0], method="LSODA", rtol=1e-11, atol=1e-12, dense_output=True,
                     max_step=1e-3)


@pytest.mark.parametrize("mode, tol", [("back_calculation", 1e-6), ("clamping", 5e-4), ("none", 1e-6)])
def test_anti_windup_matches_a_hand_ode(mode, tol):
    # clamping switches the integrator off and on discontinuously: both solutions are first order there
    pid = L.PID(3.0, 4.0, lower=-0.5, upper=1.2, anti_windup=mode, tracking_gain=2.0, name="pid")
    d = pid_loop(pid, plant=ct.tf([1.0], [1.0, 1.0]))
    res = blocks.simulate(d, 6.0, solver="rk4", dt=1e-3, record_dt=0.05)
    truth = _hand_pi(6.0, 3.0, 4.0, -0.5, 1.2, mode, kb=2.0).sol(res.t)[0]
    np.testing.assert_allclose(res["p.y"][:, 0], truth, atol=tol)
    assert np.max(res["pid.u"]) <= 1.2 + 1e-15


def test_anti_windup_actually_limits_the_overshoot():
    peak = {}
    for mode in ("none", "back_calculation", "clamping"):
        d = pid_loop(L.PID(3.0, 4.0, lower=-0.5, upper=1.2, anti_windup=mode, tracking_gain=5.0, name="pid"),
                     plant=ct.tf([1.0], [1.0, 1.0]))
        peak[mode] = float(np.max(blocks.simulate(d, 5.0, dt=5e-3)["p.y"]))
    assert peak["back_calculation"] < peak["none"] - 0.02 and peak["clamping"] < peak["none"] - 0.02


def test_bumpless_change_of_the_integral_gain():
    d = pid_loop(L.PID(2.0, 1.0, name="pid"))
    first = blocks.simulate(d, 3.0, dt=1e-3)
    second = blocks.simulate(d, 3.5, dt=1e-3, context=first.context, params={"pid.I": 5.0})
    assert np.ravel(second.params["pid.I"])[0] == 5.0 and second["pid.u"][-1] != pytest.approx(first["pid.u"][-1], abs=1e-3)
    assert second["pid.u"][0] == pytest.approx(first["pid.u"][-1], abs=1e-12)


def test_pid_linearizes_to_the_analytic_matrices_and_fused_agrees():
    P, I, D, N, bw, cw = 2.0, 1.5, 0.4, 20.0, 0.7, 0.3
    b = blocks.DiagramBuilder()
    b.add(L.PID(P, I, D, N, b=bw, c=cw, name="pid"))
    b.export_input("pid.r", "r"); b.export_input("pid.y", "y"); b.export_output("pid.u", "u")
    sys = blocks.linearize(b.build())
    np.testing.assert_allclose(sys.A, [[0, 0], [0, -N]], atol=1e-14)
    np.testing.assert_allclose(sys.B, [[I, -I], [N * cw, -N]], atol=1e-14)
    np.testing.assert_allclose(sys.C, [[1, -D * N]], atol=1e-14)
    np.testing.assert_allclose(sys.D, [[P * bw + D * N * cw, -P - D * N]], atol=1e-14)
    d = pid_loop(L.PID(P, I, D, N, lower=-1.0, upper=2.0, name="pid"))
    a = blocks.simulate(d, 4.0, dt=1e-3)
    f = blocks.simulate(d, 4.0, dt=1e-3, fused=True)
    np.testing.assert_allclose(f["p.y"], a["p.y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(f["pid.u"], a["pid.u"], rtol=0, atol=1e-12)


def test_pid_errors():
    with pytest.raises(ParameterError, match="'N' must be > 0"):
        L.PID(1.0, N=0.0)
    with pytest.raises(DeclarationError, match="anti_windup must be one of"):
        L.PID(1.0, anti_windup="integrator_clamp")
    with pytest.raises(ParameterError, match="lower must be <= upper"):
        L.PID(1.0, lower=2.0, upper=1.0)
    with pytest.raises(DeclarationError, match="unknown keyword argument 'Kp'"):
        L.PID(Kp=1.0)


def _response(block, t_final=4.0, dt=1e-3):
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 3.0, name="src")); b.add(block)
    b.connect("src.y", f"{block.name}.u")
    res = blocks.simulate(b.build(), t_final, solver="rk45", rtol=1e-11, atol=1e-12, record_dt=dt)
    return res.t, res[f"{block.name}.y"]


def _lag(t, T, w=3.0):
    """x of dx/dt = (sin(w t) - x) / T, x(0) = 0, in closed form."""
    return (np.sin(w * t) - w * T * np.cos(w * t) + w * T * np.exp(-t / T)) / (1.0 + (w * T) ** 2)


@pytest.mark.parametrize("block, truth", [
    (L.LeadLag(2.0, 0.5, 0.1, name="f"), lambda t: 2.0 * (5.0 * np.sin(3 * t) - 4.0 * _lag(t, 0.1))),
    (L.FirstOrderLowPass(0.3, name="f"), lambda t: _lag(t, 0.3)),
    (L.Derivative(50.0, name="f"), lambda t: 50.0 * (np.sin(3 * t) - _lag(t, 1 / 50.0))),
])
def test_filters_match_their_closed_form_sine_response(block, truth):
    t, y = _response(block)
    np.testing.assert_allclose(y, truth(t), atol=1e-8)


def test_lowpass_matches_scipy_lsim():
    t, y = _response(L.FirstOrderLowPass(0.3, name="f"))
    _, truth, _ = lsim(([1.0], [0.3, 1.0]), np.sin(3.0 * t), t)
    np.testing.assert_allclose(y, truth, atol=1e-6)   # lsim holds the sampled input linearly: O(dt^2)


def test_derivative_approximates_du_dt_below_its_bandwidth():
    t, y = _response(L.Derivative(1000.0, name="f"))
    late = t > 0.1
    np.testing.assert_allclose(y[late], 3.0 * np.cos(3.0 * t[late]), atol=2e-2)


def test_lqr_gain_is_python_controls_and_regulates():
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Q, R = np.diag([10.0, 1.0]), np.array([[0.1]])
    plant = L.StateSpace(ct.ss(A, B, np.eye(2), np.zeros((2, 1))), x0=[1.0, 0.0], name="plant")
    k = L.LQR(plant, Q, R, name="k")
    K, _, E = ct.lqr(A, B, Q, R)
    np.testing.assert_allclose(k.K, K, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(k.poles), np.sort_complex(E), rtol=1e-10)
    b = blocks.DiagramBuilder()
    b.add(plant); b.add(k)
    b.connect("plant.y", "k.x"); b.connect("k.u", "plant.u")
    res = blocks.simulate(b.build(), 3.0, solver="rk45", rtol=1e-11, atol=1e-12, record_dt=0.5)
    truth = ct.initial_response(ct.ss(A - B @ K, B, np.eye(2), 0), res.t, [1.0, 0.0]).outputs
    np.testing.assert_allclose(res["plant.y"].T, truth, atol=1e-8)
    with pytest.raises(DeclarationError, match="model must be"):
        L.LQR("plant", Q, R)


def test_lqr_on_a_diagram_designs_on_its_exact_linearization():
    # a pendulum about its upright equilibrium, written as a nonlinear Function: A = [[0, 1], [g/l, 0]]
    g_l = 9.81 / 0.5
    b = blocks.DiagramBuilder("pend")
    b.add(L.Integrator(shape=(2,), name="x"))
    b.add(L.Function(lambda x, u, xp: xp.stack([x[1], g_l * xp.sin(x[0]) + u]), {"x": (2,), "u": ()}, (2,),
                     name="f"))
    b.connect("x.y", "f.x"); b.connect("f.y", "x.u")
    b.export_input("f.u", "u"); b.export_output("x.y", "x")
    Q, R = np.diag([5.0, 1.0]), np.array([[0.2]])
    k = L.LQR(b.build(), Q, R, name="k")
    K, _, _ = ct.lqr(np.array([[0.0, 1.0], [g_l, 0.0]]), np.array([[0.0], [1.0]]), Q, R)
    np.testing.assert_allclose(k.K, K, rtol=1e-10)
