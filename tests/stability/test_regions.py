"""blocks.stability on the two polynomial loops: certified levels against rho* computed here."""

import numpy as np
import pytest

import casadi as ca

import blocks
from blocks.stability import check, evaluate, region_of_attraction

from ._systems import cubic, diagram, lyapunov_P, rho_star, vdp

SYSTEMS = {"vdp": vdp, "cubic": cubic}
_STAR: dict = {}


def star(name):
    if name not in _STAR:
        f = SYSTEMS[name]
        _STAR[name] = rho_star(f, lyapunov_P(f))
    return _STAR[name]


@pytest.mark.parametrize("name", SYSTEMS)
def test_region_of_attraction_certifies_within_a_thousandth_of_rho_star(name):
    f = SYSTEMS[name]
    roa = region_of_attraction(diagram(f), simulate_grid=0, equilibria=name == "cubic")
    rs = star(name)
    assert 0.999 * rs <= roa.rho <= rs
    assert roa.method == "sos" and not roa.lowered
    assert roa.proof.status == "proven" and roa.proof.counts["decreasing"] > 0
    assert roa.upper >= rs * (1 - 1e-9)  # V at a state with Vdot >= 0 bounds rho* from above
    P = lyapunov_P(f)
    assert roa.area == pytest.approx(np.pi * roa.rho / np.sqrt(np.linalg.det(P)), rel=1e-9)
    X = np.random.default_rng(1).standard_normal((5, 2))
    np.testing.assert_allclose(roa.V_at(X), np.einsum("ni,ij,nj->n", X, P, X), rtol=1e-9)
    if name == "cubic":
        # the equilibria on x1 = x2 with 0.1 x1^2 + x1 + 1.9 = 0: the level set stays below V at them
        roots = np.sort(np.roots([0.1, 1.0, 1.9]).real)
        found = sorted(np.asarray(op.x).ravel()[0] for op in roa.equilibria)
        assert any(abs(x - roots[1]) < 1e-8 for x in found)
        assert all(v > roa.rho for v in roa.equilibria_V)


@pytest.mark.parametrize("name", SYSTEMS)
def test_check_proves_just_below_rho_star_and_refutes_just_above(name):
    f = SYSTEMS[name]
    d = diagram(f)
    rs = star(name)
    below = check(d, rho=0.999 * rs, simulate=False)
    assert below.verdict == "proven", str(below)
    assert below.margin < 0 and below.boxes.status == "proven"
    above = check(d, rho=1.001 * rs, t_final=0.5)
    assert above.verdict == "counterexample", str(above)
    x = above.counterexample.x
    P = lyapunov_P(f)
    fx = np.array(f(np, *x), dtype=float)
    assert x @ P @ x <= 1.001 * rs and 2 * x @ P @ fx >= 0     # checked here in plain floats
    run = above.counterexample.simulation
    np.testing.assert_allclose(run.x[0], x)


def test_the_forms_of_V_give_one_verdict_and_a_non_equilibrium_is_named():
    d = diagram(cubic)
    P = lyapunov_P(cubic)
    fs = blocks.fuse(d)
    rho = 0.5 * star("cubic")
    forms = [P, lambda x: ca.mtimes([x.T, ca.DM(P), x]), ca.mtimes([fs.x.T, ca.DM(P), fs.x])]
    for V in forms:
        v = check(d, V=V, rho=rho, simulate=False, sos=False)
        assert v.verdict == "proven" and v.method == "bnb"
        X = np.array([[0.3, -0.2], [1.0, 2.0]])
        np.testing.assert_allclose(evaluate(d, v.V, X), np.einsum("ni,ij,nj->n", X, P, X), rtol=1e-12)
    with pytest.raises(blocks.errors.NotAnEquilibriumError, match=r"sys\.x\[0\].*blocks\.trim"):
        check(diagram(cubic, x0=(0.5, 0.0)), rho=1.0)


def test_evaluate_takes_any_expression_of_the_fused_symbols():
    d = diagram(vdp)
    X = np.array([[0.5, -1.0], [2.0, 0.25], [0.0, 0.0]])
    out = evaluate(d, lambda fs: fs.xdot, X)
    np.testing.assert_allclose(out, np.array([vdp(np, *x) for x in X], dtype=float))
    lie = blocks.lie_derivative(d, lambda fs: ca.sumsqr(fs.x))
    np.testing.assert_allclose(evaluate(d, lie.Vdot, X), [2 * x @ np.array(vdp(np, *x), dtype=float) for x in X])
