"""blocks.stability beyond a fixed quadratic V on a polynomial loop: a searched V of degree 4, a saturated
actuator with a sine (pieces and Taylor models), and an SDP answer that is wrong."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import blocks.stability.roa as roa_module
from blocks.stability import check, region_of_attraction

from ._systems import cubic, diagram, lyapunov_P, pendulum_field, rho_star, saturated_pendulum, vdp


def limit_cycle_area():
    """Area inside the Van der Pol limit cycle (forward time, mu = 1), by the shoelace formula over a period."""
    f = lambda t, x: [x[1], -x[0] + (1 - x[0] ** 2) * x[1]]  # noqa: E731
    x0 = solve_ivp(f, (0, 40), [2.0, 0.0], rtol=1e-11, atol=1e-12).y[:, -1]
    ev = lambda t, x: x[1]  # noqa: E731
    ev.direction = -1
    s = solve_ivp(f, (0, 15), x0, rtol=1e-12, atol=1e-12, events=ev, dense_output=True)
    t0, t1 = s.t_events[0][:2]
    X = s.sol(np.linspace(t0, t1, 100001))
    return 0.5 * abs(np.sum(X[0][:-1] * X[1][1:] - X[0][1:] * X[1][:-1]))


def grid_area(V_at, rho, half=3.0, k=401):
    g = np.linspace(-half, half, k)
    X = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    return (2 * half) ** 2 * np.mean(V_at(X) <= rho)


def test_a_searched_quartic_V_certifies_more_of_van_der_pol_than_the_quadratic_and_less_than_the_cycle():
    d = diagram(vdp)
    quad = region_of_attraction(d, simulate_grid=0, equilibria=False)
    quart = region_of_attraction(d, degree=4, iterations=5, simulate_grid=0, equilibria=False)
    assert quart.proof.status == "proven" and quart.degree == 4
    a2, a4 = grid_area(quad.V_at, quad.rho), grid_area(quart.V_at, quart.rho)
    cycle = limit_cycle_area()
    assert a2 == pytest.approx(quad.area, rel=0.01)
    assert a4 == pytest.approx(quart.area, rel=0.02)
    assert 1.2 * a2 < a4 < cycle
    # every state of the certified set lies inside the limit cycle: its runs converge (reverse time: stable)
    X = np.random.default_rng(0).uniform(-3, 3, (4000, 2))
    inside = X[quart.V_at(X) <= quart.rho][:40]
    for x in inside:
        end = solve_ivp(lambda t, z: vdp(np, *z), (0, 30), x, rtol=1e-9, atol=1e-12).y[:, -1]
        assert np.linalg.norm(end) < 1e-3


def test_saturated_pendulum_with_a_sine_is_proven_below_and_refuted_above_its_rho_star():
    d = saturated_pendulum()
    rs = rho_star(pendulum_field, lyapunov_P(pendulum_field), r_max=1.5)
    below = check(d, rho=0.999 * rs, simulate=False)
    assert below.verdict == "proven", str(below)
    assert below.method == "taylor-sos" and below.sos["pieces"] == 3
    above = check(d, rho=1.001 * rs, sos=False, t_final=1.0)
    assert above.verdict == "counterexample"
    x = above.counterexample.x
    P = lyapunov_P(pendulum_field)
    assert x @ P @ x <= 1.001 * rs and 2 * x @ P @ np.array(pendulum_field(np, *x)) >= 0
    roa = region_of_attraction(d, simulate_grid=0)
    assert 0.999 * rs <= roa.rho <= rs
    # the saturated torque cannot hold the pendulum beyond sin(theta) = 0.7: an equilibrium V never reaches
    eq = [np.asarray(op.x).ravel() for op in roa.equilibria]
    assert any(abs(abs(np.sin(x[0])) - 0.7) < 1e-9 and abs(x[1]) < 1e-9 for x in eq)


@pytest.mark.parametrize("f", [vdp, cubic], ids=["vdp", "cubic"])
def test_an_optimistic_sdp_is_never_reported_as_proven(f, monkeypatch):
    """SCS at a loose tolerance returns a level above rho*; with the local search's upper bound taken away,
    branch-and-bound alone must catch it."""
    d = diagram(f)
    rs = rho_star(f, lyapunov_P(f))
    monkeypatch.setattr(roa_module, "upper_bound", lambda problem, **kw: (float("inf"), None))
    roa = region_of_attraction(d, solver="SCS", solver_options={"eps": 1e-2}, simulate_grid=0, equilibria=False)
    assert roa.sdp_rho > 1.001 * rs          # the SDP is wrong ...
    assert roa.lowered and roa.rho <= rs     # ... and what is reported is not
    assert roa.proof.status == "proven" and roa.rho > 0.99 * rs
    assert any("lowered" in n for n in roa.notes)
    assert check(d, rho=roa.sdp_rho, sos=False, simulate=False).verdict == "counterexample"
