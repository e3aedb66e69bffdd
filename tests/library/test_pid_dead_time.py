"""The issue's loop: PID with anti-windup around a first-order lag with 1 s dead time, in 4 blocks and
4 connections without a shape argument, against a method-of-steps solution of the delay equation."""

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import blocks
import blocks.library as L

P, I, KB, LO, HI, DELAY = 0.8, 0.5, 1.0, -0.5, 1.5, 1.0


def build():
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, final=1.0, name="r"))
    b.add(L.PID(P, I, lower=LO, upper=HI, anti_windup="back_calculation", tracking_gain=KB, name="pid"))
    b.add(L.TransportDelay(DELAY, name="dead"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="lag"))
    b.connect("r.y", "pid.r"); b.connect("lag.y", "pid.y")
    b.connect("pid.u", "dead.u"); b.connect("dead.y", "lag.u")
    return b


def method_of_steps(t_final):
    """x' = -x + u(t - 1), u = sat(P e + q), q' = I e + Kb (u - v), e = 1 - x; u = 0 before t = 0."""
    def control(x, q):
        v = P * (1.0 - x) + q
        return np.clip(v, LO, HI), v

    prev = None
    segments = []
    for k in range(int(np.ceil(t_final / DELAY))):
        def f(t, s, prev=prev):
            x, q = s
            u, v = control(x, q)
            if prev is None:
                ud = 0.0
            else:
                xd, qd = prev.sol(t - DELAY)
                ud = control(xd, qd)[0]
            return [-x + ud, I * (1.0 - x) + KB * (u - v)]
        y0 = [0.0, 0.0] if prev is None else prev.y[:, -1]
        prev = solve_ivp(f, (k * DELAY, (k + 1) * DELAY), y0, method="LSODA", rtol=1e-11, atol=1e-12,
                         dense_output=True, max_step=2e-3)
        segments.append(prev)
    return lambda t: np.array([segments[min(int(s // DELAY), len(segments) - 1)].sol(s)[0] for s in t])


def test_pid_dead_time_loop_is_small_and_matches_the_delay_equation():
    b = build()
    assert len(b._children) <= 6 and len(b._connections) <= 6
    d = b.build()
    res = blocks.simulate(d, 8.0, dt=1e-3, record_dt=0.1)
    truth = method_of_steps(8.0)(res.t)
    # the controller's jump at t = 0 arrives at t = 1 s, a known switch time of the delay: every stage of the
    # step ending there sees the history before t = 0, so the jump costs nothing (it cost 0.8 dt / 6 = 1.3e-4
    # when the last stage saw it); what is left is the reference's own error (the same 1.8e-8 at dt = 5e-4)
    np.testing.assert_allclose(res["lag.y"][:, 0], truth, atol=3e-8)
    at_1 = np.argmin(np.abs(res.t - 1.0))
    assert abs(res["lag.y"][at_1, 0] - truth[at_1]) < 1e-12
    assert np.max(res["pid.u"]) <= HI
    fused = blocks.simulate(d, 8.0, dt=1e-3, record_dt=0.1, fused=True, record=["lag.y"])
    np.testing.assert_allclose(fused.t, res.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fused["lag.y"], res["lag.y"], rtol=0, atol=1e-12)
