"""The growing BFNN (10)-(14) and the adaptive law (26) of the estimator blocks."""

import math

import numpy as np
import pytest

from blocks.errors import DeclarationError, ParameterError
from bfnn_blocks import CoriolisEstimator, GravityEstimator, InertiaEstimator, NodeCapacityError

from .helpers import casadi_eval, num_ctx, params_of, same

RNG = np.random.default_rng(11)


def grown(est, points, x=None):
    """Discrete/continuous state after feeding ``points`` through the growth update (numpy)."""
    ctx = num_ctx(est, x=x, u=_inputs(est, points[0]))
    for pt in points:
        ctx.u.update(_inputs(est, pt))
        ctx.z = np.asarray(est.grow_nodes(ctx), float).copy()
    return ctx


def _inputs(est, xi):
    u, k = {}, 0
    for port, size in est.in_ports:
        u[port] = np.asarray(xi[k:k + size], float)
        k += size
    u["z2"] = np.array([0.3, -0.2])
    if est.multiplier:
        u[est.multiplier] = np.array([1.5, 0.4])
    return u


def brute_force_output(centres, weights, xi, eta):
    """Eq. (14) written directly: sum_j w_j s_j / sum_j s_j with the Gaussians (10), (13)."""
    s = np.array([np.prod([math.exp(-(xi[i] - c[i]) ** 2 / eta ** 2) for i in range(len(xi))]) for c in centres])
    return (weights.T @ s) / s.sum(), s / s.sum()


def test_output_and_regressor_match_the_formula():
    est = GravityEstimator(Theta=0.2, eta=0.25, N_max=8, c0=(1.8, -1.8))
    pts = [np.array([1.8, -1.8]), np.array([2.1, -1.8]), np.array([1.8, -1.5]), np.array([2.2, -1.3])]
    ctx = grown(est, pts)
    k = int(est.calc_nodes(ctx))
    assert k == 4
    ctx.x = RNG.normal(size=ctx.x.shape)
    W = np.asarray(est.calc_weights(ctx)).reshape(8, 2)[:k]
    centres = ctx.z[:8 * 2].reshape(8, 2)[:k]
    assert np.allclose(centres, pts)
    for xi in (np.array([1.9, -1.7]), np.array([2.5, -1.0]), np.array([8.0, 9.0])):
        ctx.u.update(_inputs(est, xi))
        f_ref, th_ref = brute_force_output(centres, W, xi, 0.25) if np.abs(xi).max() < 5 else (None, None)
        th = est.calc_vartheta(ctx)
        assert th.sum() == pytest.approx(1.0, abs=1e-15) and np.all(th[k:] == 0)
        if f_ref is not None:
            assert np.abs(est.calc_estimate(ctx) - f_ref).max() < 1e-13
            assert np.abs(th[:k] - th_ref).max() < 1e-15
        else:  # far from every centre: plain (14) underflows to 0/0, the shifted form stays finite
            assert np.all(np.isfinite(est.calc_estimate(ctx)))
            assert th[np.argmin(((centres - xi) ** 2).sum(1))] == pytest.approx(1.0)


def test_growth_exactly_at_the_threshold():
    Theta = 0.3
    est = InertiaEstimator(Theta=Theta, N_max=4, c0=(1.0, -1.0))
    c0 = np.array([1.0, -1.0])
    direction = np.array([0.6, 0.8])
    below = grown(est, [c0 + Theta * (1 - 1e-9) * direction])
    assert est.calc_nodes(below) == 1
    at = grown(est, [c0 + Theta * direction * (1 - 1e-15)])
    assert est.calc_nodes(at) == 1
    above = grown(est, [c0 + Theta * (1 + 1e-9) * direction])
    assert est.calc_nodes(above) == 2
    assert np.allclose(above.z[2:4], c0 + Theta * (1 + 1e-9) * direction, atol=0)   # the new centre is the input
    # a later input near the new node adds nothing; one farther than Theta from both does
    assert est.calc_nodes(grown(est, [c0 + 0.31 * direction, c0 + 0.45 * direction])) == 2
    assert est.calc_nodes(grown(est, [c0 + 0.31 * direction, c0 + 0.65 * direction])) == 3


@pytest.mark.parametrize("cls", [InertiaEstimator, CoriolisEstimator, GravityEstimator])
def test_output_is_continuous_at_insertion(cls):
    est = cls(N_max=6)
    n = sum(k for _, k in est.in_ports)
    ctx = num_ctx(est, u=_inputs(est, np.zeros(n)))
    ctx.x = RNG.normal(size=ctx.x.shape)      # adapted weights, so the output is not trivially 0
    xi = np.zeros(n)
    jumps = []
    for _ in range(4):
        xi = xi + 0.8 + 0.1 * RNG.normal(size=n)   # always farther than Theta from every centre
        ctx.u.update(_inputs(est, xi))
        before = est.calc_estimate(ctx).copy()
        k = est.calc_nodes(ctx)
        ctx.z = np.asarray(est.grow_nodes(ctx), float).copy()
        assert est.calc_nodes(ctx) == k + 1
        jumps.append(np.abs(est.calc_estimate(ctx) - before).max())
    print(f"{cls.__name__}: largest output jump at insertion {max(jumps):.1e}")
    assert max(jumps) < 1e-13
    # without the weight rule (new weight 0) the output would jump: the test can fail
    lay = est.layout
    a = lay.N * (lay.n + 1)
    z_bad = ctx.z.copy()
    k = int(est.calc_nodes(ctx)) - 1
    z_bad[a + k * lay.m:a + (k + 1) * lay.m] = -ctx.x[k * lay.m:(k + 1) * lay.m]
    bad = num_ctx(est, x=ctx.x, z=z_bad, u=ctx.u)
    assert np.abs(est.calc_estimate(bad) - est.calc_estimate(ctx)).max() > 1e-3


def test_symbolic_growth_equals_numeric_growth():
    est = CoriolisEstimator(N_max=5)
    ctx = num_ctx(est, u=_inputs(est, np.zeros(4)))
    ctx.x = RNG.normal(size=ctx.x.shape)
    for xi in (np.array([0.1, 0.1, 0.1, 0.1]), np.array([0.6, 0.2, -0.3, 0.2]), np.array([0.0, 1.0, 0.0, 0.0])):
        ctx.u.update(_inputs(est, xi))
        z_num = np.asarray(est.grow_nodes(ctx), float)
        z_sym = casadi_eval(est, est.grow_nodes, ctx)
        assert same(z_num, z_sym) < 1e-13
        ctx.z = z_num.copy()
    assert est.calc_nodes(ctx) == 3


def test_capacity_error_and_saturate_policy():
    pts = [np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([2.0, 0.0])]
    est = GravityEstimator(Theta=0.2, N_max=2, name="est_G")
    with pytest.raises(NodeCapacityError) as err:
        grown(est, pts)
    assert err.value.block == "est_G" and "N_max = 2" in str(err.value)
    sat = GravityEstimator(Theta=0.2, N_max=2, capacity_policy="saturate")
    ctx = grown(sat, pts[:2])
    ctx.u.update(_inputs(sat, pts[2]))
    f_before = sat.calc_estimate(ctx).copy()
    ctx.z = np.asarray(sat.grow_nodes(ctx), float)
    assert sat.calc_nodes(ctx) == 2 and sat.calc_saturated(ctx) == 1.0
    assert np.array_equal(sat.calc_estimate(ctx), f_before)
    # the symbolic update also refuses to grow and records the flag
    ctx2 = grown(sat, pts[:2])
    ctx2.u.update(_inputs(sat, pts[2]))
    z_sym = casadi_eval(sat, sat.grow_nodes, ctx2)
    assert same(z_sym, ctx.z) == 0.0
    assert [e.name for e in est.events] == ["capacity"] and est.events[0].error
    with pytest.raises(ParameterError) as err:
        GravityEstimator(capacity_policy="grow")
    assert err.value.parameter == "capacity_policy"


def _lyapunov_check(est, rng, delta, Gamma):
    """d/dt(|W~|^2 / (2 Gamma)) + z2^T (f_hat - f*) a  ==  -delta W~ . W_hat, for random everything."""
    n = sum(k for _, k in est.in_ports)
    pts = [rng.normal(size=n) * 2 for _ in range(5)]
    p = params_of(est, delta=delta, Gamma=Gamma)
    ctx = num_ctx(est, p=p, u=_inputs(est, pts[0]))
    for pt in pts:
        ctx.u.update(_inputs(est, pt))
        ctx.z = np.asarray(est.grow_nodes(ctx), float).copy()
    ctx.x = rng.normal(size=ctx.x.shape)
    ctx.u.update(_inputs(est, rng.normal(size=n)))
    ctx.u["z2"] = rng.normal(size=2)
    if est.multiplier:
        ctx.u[est.multiplier] = rng.normal(size=2)
    lay = est.layout
    k = int(est.calc_nodes(ctx))
    W = np.asarray(est.calc_weights(ctx)).reshape(lay.N, lay.m)
    W_star = np.zeros_like(W)
    W_star[:k] = rng.normal(size=(k, lay.m))     # ideal weights on the active nodes
    Wt = W - W_star
    Wdot = np.asarray(est.derivatives(ctx)).reshape(lay.N, lay.m)
    th = est.calc_vartheta(ctx)
    f_tilde = (Wt.T @ th).reshape(est.output_shape)
    a = ctx.u[est.multiplier] if est.multiplier else None
    coupling = ctx.u["z2"] @ (f_tilde @ a if a is not None else f_tilde)
    # the network's parameters are the k active rows (inactive slots hold arbitrary numbers here)
    lhs = np.sum(Wt[:k] * Wdot[:k]) / Gamma + coupling
    rhs = -delta * np.sum(Wt[:k] * W[:k])
    return lhs, rhs, Wdot, k


@pytest.mark.parametrize("cls", [InertiaEstimator, CoriolisEstimator, GravityEstimator])
def test_adaptive_law_cancels_the_coupling_term_of_25(cls):
    rng = np.random.default_rng(5)
    for delta, Gamma in ((0.0, 1.0), (1.5, 1.0), (2.0, 3.7)):
        lhs, rhs, Wdot, k = _lyapunov_check(cls(N_max=8), rng, delta, Gamma)
        assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)
        assert np.all(Wdot[k:] == 0)      # inactive slots do not move


def test_adaptive_law_sign():
    """With delta = 0, the law moves the estimate so that z2^T f_hat a decreases (at rate -Gamma |theta|^2 |z2|^2 |a|^2)."""
    est = InertiaEstimator(N_max=4, c0=(0.0, 0.0))
    ctx = num_ctx(est, p=params_of(est, delta=0.0, Gamma=2.0), u=_inputs(est, np.array([0.05, 0.0])))
    ctx.x = RNG.normal(size=ctx.x.shape)
    z2, a = ctx.u["z2"], ctx.u["alpha1dot"]
    Wdot = np.asarray(est.derivatives(ctx)).reshape(4, 4)
    th = est.calc_vartheta(ctx)
    rate = z2 @ (Wdot.T @ th).reshape(2, 2) @ a
    assert rate == pytest.approx(-2.0 * (th @ th) * (z2 @ z2) * (a @ a), rel=1e-13)
    assert rate < 0
    # sigma-modification alone pulls the weights to zero
    ctx.u["z2"] = np.zeros(2)
    ctx.p["delta"] = 1.5
    Wd = np.asarray(est.derivatives(ctx)).reshape(4, 4)
    W = np.asarray(est.calc_weights(ctx)).reshape(4, 4)
    assert np.allclose(Wd[0], -2.0 * 1.5 * W[0])


def test_estimator_parameters_and_keywords():
    with pytest.raises(ParameterError) as err:
        InertiaEstimator(Theta=-0.3)
    assert err.value.parameter == "Theta"
    with pytest.raises(ParameterError) as err:
        InertiaEstimator(delta=-1.0)
    assert err.value.parameter == "delta"
    with pytest.raises(ParameterError) as err:
        InertiaEstimator(Gamma=0.0)
    assert err.value.parameter == "Gamma"
    with pytest.raises(DeclarationError) as err:
        InertiaEstimator(Thetaa=0.3)
    assert "Theta" in str(err.value)
    est = CoriolisEstimator()
    assert est.parameters["eta"].default == 0.5          # eta defaults to Theta (paper gives none)
    assert set(est.input_ports) == {"q", "qdot", "z2", "alpha1"}
    assert est.output_ports["estimate"].feedthrough == ("q", "qdot")
