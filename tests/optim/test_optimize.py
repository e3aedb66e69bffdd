"""blocks.optimize and blocks.requirements: a PID tuned against 1/(s+1)^3 meets its step-response envelope and
|u| <= 10 (python-control's step_info and an rk45 re-run as the independent checks); the envelope's pieces;
blocks.sensitivity against closed forms."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks import requirements as R

from .models import pid_loop


def test_pid_tuned_for_ise_meets_overshoot_envelope_and_actuator_limit():
    d = pid_loop(P=1.0, I=0.5, D=0.2)
    env = R.StepResponse("plant.y", overshoot=5.0, rise_time=3.0, settling_time=8.0)
    des = blocks.optimize(d, {"pid.P": (1.0, 0.0, 20.0), "pid.I": (0.5, 0.0, 20.0), "pid.D": (0.2, 0.0, 5.0)},
                          R.ISE("plant.y", reference=1.0), [env, R.Bound("pid.u", -10.0, 10.0)],
                          t_final=12.0, dt=0.01)
    assert des.stats["converged"], des.stats
    start = blocks.simulate(d, 12.0, dt=0.01, record=["plant.y"])
    ise0 = float(R.ISE("plant.y", 1.0).evaluate({"plant.y": np.asarray(start["plant.y"]).reshape(-1, 1)}, start.t))
    assert des.objective < ise0
    for r in des.requirements:
        if r["kind"] == "constraint":  # met in the adaptive re-run within 1e-4
            assert r["check_margin"] >= -1e-4, r
    P, I, D = (float(np.ravel(des.params[k])[0]) for k in ("pid.P", "pid.I", "pid.D"))
    N = 20.0  # the closed loop by python-control: C = P + I/s + D N s / (s + N)
    C = ct.tf([P + D * N, P * N + I, I * N], [1.0, N, 0.0])
    info = ct.step_info(ct.feedback(C * ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), 1))
    assert info["Overshoot"] <= 5.00, info
    assert info["SettlingTime"] <= 8.0 + 1e-3 and info["RiseTime"] <= 3.0
    y = des.check["plant.y"].ravel()
    lo, hi = env.envelope(des.check.t)
    assert np.all(y <= hi + 1e-4) and np.all(y >= lo - 1e-4)
    assert np.max(np.abs(des.check["pid.u"])) <= 10.0 + 1e-4


def test_step_response_envelope_pieces():
    env = R.StepResponse("y", final=2.0, step_time=1.0, rise_time=1.0, rise=80, settling_time=3.0, settling=2,
                         overshoot=10, undershoot=1)
    t = np.array([0.5, 1.0, 1.5, 2.0, 3.5, 4.0, 9.0])
    lo, hi = env.envelope(t)
    np.testing.assert_allclose(lo, [-np.inf, -0.02, -0.02, 1.6, 1.6, 1.96, 1.96])
    np.testing.assert_allclose(hi, [np.inf, 2.2, 2.2, 2.2, 2.2, 2.04, 2.04])
    down = R.StepResponse("y", final=-1.0, overshoot=10.0)
    lo, hi = down.envelope(np.array([0.0, 1.0]))
    np.testing.assert_allclose(lo, [-1.1, -1.1])
    import casadi as ca
    g = env.evaluate({"y": ca.DM(np.full((len(t), 1), 2.1))}, t)
    assert float(-ca.mmax(g)) == pytest.approx(-0.06)  # 2.1 is 0.06 above the settled band
    ks = R.Bound("y", upper=1.0, aggregate="ks", rho=100.0).evaluate({"y": ca.DM([[0.5], [0.9]])}, np.arange(2.0))
    assert -0.1 <= float(ks) <= -0.1 + np.log(2) / 100


def test_integral_costs_against_closed_forms():
    import casadi as ca
    t = np.linspace(0.0, 2.0, 2001)
    y = {"e": ca.DM(t.reshape(-1, 1))}
    assert float(R.ISE("e").evaluate(y, t)) == pytest.approx(8 / 3, rel=1e-6)
    assert float(R.IAE("e").evaluate(y, t)) == pytest.approx(2.0, rel=1e-6)
    assert float(R.ITAE("e").evaluate(y, t)) == pytest.approx(8 / 3, rel=1e-6)
    assert float(R.Track("e", reference=(t, 2 * t)).evaluate(y, t)) == pytest.approx(8 / 3, rel=1e-6)


def test_constraint_passed_as_objective_is_a_typed_error():
    with pytest.raises(blocks.errors.SolverConfigError, match="constraints"):
        blocks.optimize(pid_loop(), ["pid.P"], R.Bound("pid.u", upper=1.0), t_final=1.0)


def test_local_sensitivity_of_a_decay_is_t_exp_kt():
    """x' = k x, x(0) = 1: dx/dk = t e^{k t}."""
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Gain(-0.5, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    s = blocks.sensitivity(b.build(), ["k.K"], t_final=2.0, record=["i.y"], dt=1e-3)
    t = s.times
    np.testing.assert_allclose(s.dy_dp["i.y"][..., 0].ravel(), t * np.exp(-0.5 * t), atol=1e-10)
    np.testing.assert_allclose(s.relative["i.y"][..., 0].ravel(), -0.5 * t, atol=1e-9)


def test_global_sensitivity_of_a_linear_model_gives_its_standardized_coefficients():
    """y(1) = 2 a + 0.5 b with a, b uniform on [0, 1]: SRC = (2, 0.5) / sqrt(4.25), R^2 = 1."""
    b = blocks.DiagramBuilder()
    b.add(L.Constant(0.0, name="a"))
    b.add(L.Constant(0.0, name="b"))
    b.add(L.Gain(2.0, name="ga"))
    b.add(L.Gain(0.5, name="gb"))
    b.add(L.Sum("++", name="s"))
    b.add(L.Integrator(name="i"))
    b.connect("a.y", "ga.u"), b.connect("b.y", "gb.u")
    b.connect("ga.y", "s.u0"), b.connect("gb.y", "s.u1"), b.connect("s.y", "i.u")
    g = blocks.sensitivity(b.build(), {"a.value": (0.0, 1.0), "b.value": (0.0, 1.0)}, t_final=1.0, method="global",
                           record=["i.y"], dt=0.1, samples=200)
    src = g.src["i.y[final]"]
    np.testing.assert_allclose(src, np.array([2.0, 0.5]) / np.sqrt(4.25), atol=0.03)
    assert g.r2["i.y[final]"] == pytest.approx(1.0, abs=1e-9)
    assert g.correlation["i.y[final]"][0] > 0.9
