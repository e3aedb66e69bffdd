"""Saturation and DeadZone inside a loop against the closed-form hybrid solution (one switch each).

* ``x' = sat(k (r - x), -U, U)``, ``x(0) = 0``: ``x = U t`` until ``k (r - x) = U`` at ``t1 = (r - U / k) / U``,
  then ``x = r - (U / k) exp(-k (t - t1))``.
* ``x' = 1 - 2 dz(x)`` with the dead band [-0.5, 0.5], ``x(0) = 0``: ``x = t`` until ``t1 = 0.5``, then
  ``x = 1 - 0.5 exp(-2 (t - t1))``.
"""

import numpy as np
import pytest

import blocks
from blocks import library as L

K, R, U = 4.0, 2.0, 1.0
T1_SAT = (R - U / K) / U
T_END = 3.0


def sat_loop():
    b = blocks.DiagramBuilder()
    b.add(L.Constant(R, name="r")); b.add(L.Sum("+-", name="e")); b.add(L.Gain(K, name="k"))
    b.add(L.Saturation(-U, U, name="sat")); b.add(L.Integrator(name="x"))
    b.connect("r.y", "e.u0"); b.connect("x.y", "e.u1"); b.connect("e.y", "k.u"); b.connect("k.y", "sat.u")
    b.connect("sat.y", "x.u")
    return b.build()


def sat_exact(t):
    t = np.asarray(t)
    return np.where(t < T1_SAT, U * t, R - (U / K) * np.exp(-K * (t - T1_SAT)))


def dz_loop():
    b = blocks.DiagramBuilder()
    b.add(L.DeadZone(-0.5, 0.5, name="dz")); b.add(L.Gain(-2.0, name="g")); b.add(L.Constant(1.0, name="one"))
    b.add(L.Sum("++", name="s")); b.add(L.Integrator(name="x"))
    b.connect("x.y", "dz.u"); b.connect("dz.y", "g.u"); b.connect("g.y", "s.u0"); b.connect("one.y", "s.u1")
    b.connect("s.y", "x.u")
    return b.build()


def dz_exact(t):
    t = np.asarray(t)
    return np.where(t < 0.5, t, 1.0 - 0.5 * np.exp(-2.0 * (t - 0.5)))


@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau"])
def test_saturation_loop_restarts_at_the_corner_and_stays_at_the_tolerance(solver):
    rtol = 1e-7
    res = blocks.simulate(sat_loop(), T_END, solver=solver, rtol=rtol, atol=1e-10)
    err = np.max(np.abs(res["x.y"] - sat_exact(res.t)))
    assert err <= 10 * rtol * R, err
    # the corner is located once (the witness 'upper' leaves at t1, to the tolerance of the state), and the
    # run restarted there: a sample at the located time
    up = [e.time for e in res.events if e.name == "upper"]
    assert len(up) == 1 and abs(up[0] - T1_SAT) <= 10 * rtol * R
    assert np.min(np.abs(res.t - up[0])) <= 1e-12


@pytest.mark.parametrize("solver", ["rk4", "euler"])
def test_saturation_loop_fixed_step_converges_to_the_hybrid_solution(solver):
    errs = [np.max(np.abs((r := blocks.simulate(sat_loop(), T_END, solver=solver, dt=dt))["x.y"] - sat_exact(r.t)))
            for dt in (0.02, 0.01)]
    order = 2 if solver == "rk4" else 1  # the step across the corner costs O(h^2) locally (kink in x')
    assert errs[1] <= errs[0] / 2 ** order * 1.3 and errs[1] < 1e-2


@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau"])
def test_deadzone_loop_against_the_hybrid_solution(solver):
    rtol = 1e-7
    res = blocks.simulate(dz_loop(), T_END, solver=solver, rtol=rtol, atol=1e-10)
    err = np.max(np.abs(res["x.y"] - dz_exact(res.t)))
    assert err <= 10 * rtol, err
