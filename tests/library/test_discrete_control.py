"""DiscretePID, DiscreteIntegrator and KalmanFilter against python-control (c2d, the sampled loop, dlqe)."""

import control as ct
import numpy as np
import pytest

import blocks
import blocks.library as L
from blocks.errors import DeclarationError

T = 0.05
PLANT = ct.tf([2.0], [1.0, 3.0, 2.0])
METHODS = {"forward_euler": "euler", "backward_euler": "backward_diff", "trapezoidal": "tustin"}


@pytest.mark.parametrize("method", list(METHODS))
def test_discrete_pid_loop_matches_python_controls_sampled_loop(method):
    P, I, D, N = 1.5, 2.0, 0.1, 10.0
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, name="r"))
    b.add(L.DiscretePID(P, I, D, N, period=T, method=method, name="pid"))
    b.add(L.TransferFunction(PLANT, name="p"))
    b.connect("r.y", "pid.r"); b.connect("p.y", "pid.y"); b.connect("pid.u", "p.u")
    d = b.build()
    res = blocks.simulate(d, 3.0, dt=T / 10)
    s = ct.tf("s")
    Cd = ct.c2d(P + I / s + D * N * s / (s + N), T, METHODS[method])
    loop = ct.feedback(Cd * ct.c2d(PLANT, T, "zoh"))
    k = np.arange(int(round(3.0 / T)) + 1)
    truth = ct.step_response(loop, k * T).outputs
    rows = np.searchsorted(res.t, k * T - 1e-9)
    np.testing.assert_allclose(res["p.y"][rows, 0], truth, atol=1e-10)
    fused = blocks.simulate(d, 3.0, dt=T / 10, fused=True)
    np.testing.assert_allclose(fused["p.y"], res["p.y"], atol=1e-12)


def test_discrete_pid_limits_and_errors():
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, final=5.0, name="r"))
    b.add(L.DiscretePID(2.0, 3.0, period=T, lower=-1.0, upper=1.0, name="pid"))
    b.add(L.TransferFunction(PLANT, name="p"))
    b.connect("r.y", "pid.r"); b.connect("p.y", "pid.y"); b.connect("pid.u", "p.u")
    res = blocks.simulate(b.build(), 2.0, dt=T)
    assert np.max(res["pid.u"]) == pytest.approx(1.0) and np.min(res["pid.u"]) >= -1.0
    with pytest.raises(DeclarationError, match="method must be one of"):
        L.DiscretePID(method="tustin")


@pytest.mark.parametrize("method, c", [("forward_euler", 0.0), ("backward_euler", 1.0), ("trapezoidal", 0.5)])
def test_discrete_integrator_of_a_ramp_with_limits_and_reset(method, c):
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="t")); b.add(L.Pulse(1.0, period=10.0, duty=0.1, delay=1.0, name="rst"))
    b.add(L.DiscreteIntegrator(2.0, period=0.1, method=method, upper=0.5, reset=True, name="i"))
    b.connect("t.y", "i.u"); b.connect("rst.y", "i.reset")
    res = blocks.simulate(b.build(), 1.5, dt=0.1)
    k = np.arange(16)
    t = k * 0.1
    # y_k = sum of 2 * 0.1 * t_j for j < k plus c * 0.1 * 2 * t_k, capped at 0.5; reset to 0 on [1, 2)
    acc = np.concatenate([[0.0], np.cumsum(0.2 * t)[:-1]])
    truth = np.minimum(acc + c * 0.2 * t, 0.5)
    truth[t >= 1.0 - 1e-9] = 0.0
    rows = np.searchsorted(res.t, t - 1e-9)
    np.testing.assert_allclose(res["i.y"][rows], truth, atol=1e-12)


def test_kalman_filter_error_covariance_is_dlqe_P():
    # a discrete double integrator with process noise on the velocity and a noisy position sensor
    A = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([[0.5 * T * T], [T]])
    C = np.array([[1.0, 0.0]])
    qn, rn = 4.0, 0.01
    kf = L.KalmanFilter(ct.ss(A, np.zeros((2, 1)), C, 0, T), G, [[qn]], [[rn]], name="kf")
    Lg, P, _ = ct.dlqe(A, G, C, [[qn]], [[rn]])
    np.testing.assert_allclose(kf.L, Lg, rtol=1e-12)
    b = blocks.DiagramBuilder()
    b.add(L.WhiteNoise(np.sqrt(qn), period=T, seed=1, name="w"))
    b.add(L.WhiteNoise(np.sqrt(rn), period=T, seed=2, name="v"))
    b.add(L.DiscreteStateSpace(A, G, np.eye(2), np.zeros((2, 1)), T, name="plant"))
    b.add(L.Gain(C, name="c")); b.add(L.Sum("++", name="meas")); b.add(kf); b.add(L.Constant(0.0, name="u0"))
    b.connect("u0.y", "kf.u")
    b.connect("w.y", "plant.u"); b.connect("plant.y", "c.u"); b.connect("c.y", "meas.u0")
    b.connect("v.y", "meas.u1"); b.connect("meas.y", "kf.y")
    n = 20000
    res = blocks.simulate(b.build(), (n - 1) * T, dt=T, fused=True, record=["plant.y", "kf.x_hat"])
    err = (res["plant.y"] - res["kf.x_hat"])[200:]
    cov = np.cov(err.T)
    # sample covariance of ~20000 correlated samples: within 10 % (the errors decorrelate in a few steps)
    np.testing.assert_allclose(np.diag(cov), np.diag(P), rtol=0.1)
    assert abs(cov[0, 1] - P[0, 1]) < 0.15 * np.sqrt(P[0, 0] * P[1, 1])
