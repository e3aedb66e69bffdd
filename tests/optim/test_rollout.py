"""blocks.differentiable: the fused path's samples exactly, and derivatives equal to finite differences of
simulate(params=...) (a mass-spring-damper, a PID loop, a sampled-data loop, a StateSpace's A entries)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import blocks
from blocks.optim import SwitchingParameterWarning

from .models import delayed_step, msd, pid_loop, sampled_pi, state_space

CASES = {
    "msd": (msd, ["msd.m", "msd.k", "msd.c"], "msd.y", 6.0, 0.01),
    "pid": (pid_loop, ["pid.P", "pid.I", "pid.D"], "plant.y", 6.0, 0.01),
    "sampled": (sampled_pi, ["pi.P", "pi.I"], "plant.y", 4.0, 0.01),
    "matrix": (state_space, ["plant.A"], "plant.y", 4.0, 0.01),
}


def _cost(y, t):
    """A least-squares cost against a fixed reference, J = sum (y - sin t)^2."""
    return float(np.sum((y.ravel() - np.sin(t)) ** 2))


@pytest.mark.parametrize("case", list(CASES))
def test_rollout_is_the_fused_run_and_its_gradient_is_central_differences_of_simulate(case):
    make, names, signal, T, dt = CASES[case]
    d = make()
    ro = blocks.differentiable(d, names, t_final=T, record=[signal], dt=dt)
    y = ro()[signal]
    fused = blocks.simulate(d, T, dt=dt, fused=True, record=[signal])
    interp = blocks.simulate(d, T, dt=dt, record=[signal])
    np.testing.assert_array_equal(ro.times, fused.t)
    assert np.max(np.abs(y - fused[signal])) == 0.0
    assert np.max(np.abs(y - interp[signal])) <= 1e-14
    # gradient of the cost from the exact Jacobian, against central differences of simulate(params=...)
    J = ro.jacobian()[:, 0, :]
    grad = 2 * (y.ravel() - np.sin(ro.times)) @ J
    ctx = blocks.Context.default(d)
    fd = np.zeros(len(ro.names))
    for j, name in enumerate(ro.names):
        base, _, idx = name.partition("[")
        value = np.array(ctx.get_parameter(base), dtype=float)
        where = tuple(int(i) for i in idx[:-1].split(",")) if idx else ()
        h = 1e-5 * max(1.0, abs(value[where]))
        out = []
        for s in (+h, -h):
            v = value.copy()
            v[where] += s
            res = blocks.simulate(d, T, dt=dt, params={base: v}, record=[signal])
            out.append(_cost(res[signal], res.t))
        fd[j] = (out[0] - out[1]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-7, atol=1e-9 * np.max(np.abs(fd)))


def test_a_step_time_is_warned_and_differentiated_by_finite_differences():
    """y = 1 - exp(-(t - T)) after the step: dy/dT = -exp(-(t - T)) (0 before the step, where AD also gives 0)."""
    d = delayed_step(1.0)
    with pytest.warns(SwitchingParameterWarning, match="r.step_time"):
        ro = blocks.differentiable(d, ["r.step_time"], t_final=4.0, record=["plant.y"], dt=0.01)
    assert ro.switching == ["r.step_time"]
    y = ro()["plant.y"].ravel()
    t = ro.times
    J = ro.jacobian()[:, 0, 0]
    exact = np.where(t > 1.0, -np.exp(-(t - 1.0)), 0.0)
    far = np.abs(t - 1.0) > 0.05  # finite differences over two steps smear the kink of the derivative
    np.testing.assert_allclose(J[far], exact[far], atol=2e-3)
    # the gradient of a cost against the analytic one: within the O(dt) of the fixed-step grid
    target = np.where(t >= 1.3, 1.0 - np.exp(-(t - 1.3)), 0.0)
    g = 2 * (y - target) @ J
    g_exact = 2 * (np.where(t >= 1.0, 1 - np.exp(-(t - 1.0)), 0.0) - target) @ exact
    assert abs(g - g_exact) <= 0.02 * abs(g_exact)


def test_bad_names_and_state_parameters_are_typed_errors():
    d = msd()
    with pytest.raises(blocks.errors.UnknownNameError, match="msd.k"):
        blocks.differentiable(d, ["msd.kk"], t_final=1.0)
    with pytest.raises(blocks.errors.UnknownNameError, match="x0_free"):
        blocks.differentiable(d, ["msd.k"], t_final=1.0, x0_free=["nope"])
    with pytest.raises(blocks.errors.ParameterError, match="x0_free=\\['plant'\\]"):
        blocks.differentiable(state_space(), ["plant.x0"], t_final=1.0)


def test_initial_states_are_inputs_and_their_jacobian_is_the_state_transition():
    """For the free response of a StateSpace, d y / d x0 = C e^{A t} (here through the RK4 rollout)."""
    import scipy.linalg
    d = state_space(2)
    ro = blocks.differentiable(d, ["plant.A[0,0]"], t_final=1.0, record=["plant.y"], dt=1e-3, x0_free=["plant"])
    assert ro.x0_names == ["plant.x[0]", "plant.x[1]"]
    import casadi as ca
    f = ro.function
    p, x0, z0, u = ro.base(params={"u.amplitude": 0.0})
    xf = ca.MX.sym("xf", 2)
    jac = ca.Function("j", [xf], [ca.jacobian(f(ro.theta0, xf, p, x0, z0, u)[-1, 0], xf)])
    A = blocks.Context.default(d).get_parameter("plant.A")
    C = blocks.Context.default(d).get_parameter("plant.C")
    np.testing.assert_allclose(np.array(jac(x0)).ravel(), (C @ scipy.linalg.expm(A * 1.0)).ravel(), rtol=1e-10)


@pytest.mark.parametrize("case", ["msd", "sampled"])
def test_the_compiled_adjoint_gradient_equals_the_forward_jacobian(case):
    """The backward sweep over the fused step (states, discrete states and per-run constants) against forward
    mode through the rollout, and the rollout's own adjoint cost function against both."""
    import casadi as ca

    from blocks.optim.gradient import fused_gradient
    make, names, signal, T, dt = CASES[case]
    d = make()
    ro = blocks.differentiable(d, names, t_final=T, record=[signal], dt=dt)
    y = ro()[signal].ravel()
    forward = 2 * (y - np.sin(ro.times)) @ ro.jacobian()[:, 0, :]
    grad = fused_gradient(d, names, t_final=T, record=[signal], dt=dt)

    def cost(sig, t):
        e = sig[signal].reshape(len(t)) - np.sin(t)
        return float(e @ e), {signal: 2 * e}

    J, g, res = grad(ro.theta0, cost)
    assert J == pytest.approx(float(np.sum((y - np.sin(ro.times)) ** 2)), rel=1e-14)
    np.testing.assert_allclose(g, forward, rtol=1e-10, atol=1e-12 * np.max(np.abs(forward)))
    ref = ca.DM(np.sin(ro.times)).T
    cf = ro.cost_function(lambda S: ca.sumsqr(S[:, 0] - ref.T))
    out = cf(ro.theta0, [], *ro.base())
    np.testing.assert_allclose(np.array(out[1]).ravel(), forward, rtol=1e-10, atol=1e-12 * np.max(np.abs(forward)))


@pytest.mark.parametrize("scheme", ["euler", "heun", "ralston3", "rk38"])
def test_every_fixed_step_scheme_is_the_fused_run(scheme):
    """The rollout derives from the one step definition of blocks.schemes, so every scheme's samples are the
    fused path's exactly (a ZOH + discrete PI loop: the discrete work as well)."""
    d = sampled_pi()
    ro = blocks.differentiable(d, ["pi.P"], t_final=2.0, record=["plant.y"], dt=0.01, solver=scheme)
    fused = blocks.simulate(d, 2.0, dt=0.01, solver=scheme, fused=True, record=["plant.y"])
    interp = blocks.simulate(d, 2.0, dt=0.01, solver=scheme, record=["plant.y"])
    assert np.max(np.abs(ro()["plant.y"] - fused["plant.y"])) == 0.0
    assert np.max(np.abs(ro()["plant.y"] - interp["plant.y"])) <= 1e-14
