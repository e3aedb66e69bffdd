"""The Section IV closed loop built by paper_diagram: tracking, barrier, contact force, fused = interpreted."""

import math

import numpy as np
import pytest

import blocks
from blocks.errors import ParameterError
from bfnn_blocks import PAPER_DEFAULTS, paper_diagram


def inverse_kinematics(x, y):
    """Elbow-down (q2 < 0, like the paper's q0) joint angles of the unit two-link arm reaching (x, y)."""
    c2 = (x * x + y * y - 2.0) / 2.0
    q2 = -math.acos(c2)
    q1 = math.atan2(y, x) - math.atan2(math.sin(q2), 1.0 + math.cos(q2))
    return q1, q2


def test_true_model_tracks_the_reference_in_free_space():
    d = paper_diagram(model="true", x_w=5.0)          # wall out of reach: free space
    res = blocks.simulate(d, 4.0, solver="rk4", dt=1e-3, record=["arm.x", "imp.x_r", "traj.x_d", "wall.f"])
    m = res.t >= 2.0
    err = np.linalg.norm(res["arm.x"] - res["imp.x_r"], axis=1)[m].max()
    print(f"true model, free space: max |x - x_r| over 2..4 s = {err * 1e3:.2e} mm")
    assert err < 1e-3 * 1e-1            # well below a tenth of a millimetre
    assert np.abs(res["imp.x_r"] - res["traj.x_d"]).max() < 1e-10      # no force: x_r is x_d (RK4 error only)
    assert np.all(res["wall.f"] == 0)


def test_contact_force_approaches_the_ideal_admittance_value():
    xw, xd, kw, Gm = 1.1, 1.2, 1000.0, 100.0
    q0 = inverse_kinematics(1.08, 1.0)
    d = paper_diagram(model="true", target=(xd, 1.0), q0=q0)
    res = blocks.simulate(d, 3.0, solver="rk4", dt=1e-3, record=["wall.f", "arm.x", "imp.x_r"])
    f_ideal = Gm * kw * (xd - xw) / (Gm + kw)
    f_end = res["wall.f"][-1, 0]
    print(f"true model at a wall: f = {f_end:.6f} N, ideal G_m k_w (x_d - x_w)/(G_m + k_w) = {f_ideal:.6f} N")
    assert f_end == pytest.approx(f_ideal, rel=1e-4)
    assert res["arm.x"][-1, 0] == pytest.approx((Gm * xd + kw * xw) / (Gm + kw), abs=1e-5)
    assert any(e.name == "contact" for e in res.events)


def test_fused_path_gives_the_interpreted_trajectory():
    """BFNN mode through node growth and the first wall contact (t = 1.91 s)."""
    d = paper_diagram()
    rec = ["arm.x", "wall.f", "est_D.nodes", "est_C.nodes", "est_G.nodes", "blf.z1"]
    ri = blocks.simulate(d, 2.5, solver="rk4", dt=1e-3, record=rec)
    rf = blocks.simulate(d, 2.5, solver="rk4", dt=1e-3, record=rec, fused=True)
    dev = np.abs(ri["arm.x"] - rf["arm.x"]).max()
    print(f"fused vs interpreted, BFNN mode, 2.5 s: max |x_i - x_f| = {dev:.1e} m")
    assert dev < 1e-12
    for k in ("est_D.nodes", "est_C.nodes", "est_G.nodes"):
        assert np.array_equal(ri[k], rf[k])
    assert ri["est_C.nodes"][-1] > 1 and ri["est_G.nodes"][-1] > 1     # the networks did grow
    assert np.abs(ri.context.x - rf.context.x).max() < 1e-10         # weights too
    assert np.abs(ri.context.z - rf.context.z).max() < 1e-12          # same centres, same insertions


def test_barrier_holds_over_the_paper_scenario():
    """20 s of Section IV (fused path, validated above): |z1_i| < mu_i all along, no capacity overflow."""
    d = paper_diagram()
    res = blocks.simulate(d, 20.0, solver="rk4", dt=1e-3, fused=True,
                          record=["blf.z1", "wall.f", "est_D.nodes", "est_C.nodes", "est_G.nodes",
                                  "est_D.saturated", "est_C.saturated", "est_G.saturated", "arm.x", "traj.x_d"])
    z1 = np.abs(res["blf.z1"]).max(axis=0)
    nodes = [int(res[f"est_{k}.nodes"][-1]) for k in "DCG"]
    print(f"BFNN mode 20 s: max |z1| = {z1.round(4).tolist()} m (mu = 0.5), nodes D/C/G = {nodes}, "
          f"peak contact force {res['wall.f'][:, 0].max():.1f} N")
    assert np.all(z1 < np.asarray(PAPER_DEFAULTS["mu"]))
    assert res.status == "ok"
    for k in "DCG":
        assert res[f"est_{k}.saturated"].max() == 0
    assert 0 < res["wall.f"][:, 0].max() < 100.0       # tens of newtons, not hundreds


@pytest.mark.parametrize("kw,name", [({"Kpp": 3.0}, "Kpp"), ({"m1": -10.0}, "m1"), ({"Kp": (80.0, -1.0)}, "Kp"),
                                     ({"K1": (0.0, 60.0)}, "K1"), ({"mu": (0.5, 0.0)}, "mu"),
                                     ({"q0": (0.3, -0.3)}, "q0"), ({"mu": (0.04, 0.5)}, "q0"),
                                     ({"Kr": [[20.0, 5.0], [5.0, 20.0]]}, "Kr"), ({"D_m": -0.1}, "D_m"),
                                     ({"Theta_D": -1.0}, "Theta"), ({"k_w": -5.0}, "k_w")])
def test_bad_overrides_are_typed_errors_naming_the_parameter(kw, name):
    with pytest.raises(ParameterError) as err:
        paper_diagram(**kw)
    assert err.value.parameter == name, str(err.value)
    if name == "Kpp":
        assert "Did you mean 'Kp'" in str(err.value)
    if name == "q0":
        assert "barrier" in str(err.value)


def test_options_reach_the_blocks():
    d = paper_diagram(sign="tanh", eps=0.02, gamma=2.0, k_w=500.0, model="bfnn")
    ctx = d.create_context()
    assert ctx.get_parameter("ctrl.eps") == 0.02 and ctx.get_parameter("wall.k_w") == 500.0
    assert ctx.get_parameter("est_C.Gamma") == 2.0 and ctx.get_parameter("est_G.delta") == 2.0
    assert ctx.get_parameter("est_D.Theta") == 0.3 and np.array_equal(ctx.get_parameter("blf.K1"), np.diag([40, 60]))
    assert "est_D" not in paper_diagram(model="true").flat.leaves


def test_exact_linearization_contains_the_target_impedance_poles():
    """In free space the impedance reference is linear and driven by nothing: its poles are the roots
    of D_m s^2 + C_m s + G_m (per axis), whatever the arm does. The symbolic path must find them."""
    d = paper_diagram(model="true", sign="tanh", eps=0.05, x_w=5.0, D_m=0.1, C_m=20.0, G_m=(100.0, 60.0))
    sys = blocks.linearize(d)
    eig = np.linalg.eigvals(sys.A)
    for gm in (100.0, 60.0):
        for root in np.roots([0.1, 20.0, gm]):
            assert np.min(np.abs(eig - root)) < 1e-9 * abs(root)
    assert sys.nstates == 8


def test_capacity_overflow_in_a_run_is_one_typed_error_on_every_path():
    """Est_C needs its third node at t = 0.298 s; with N_max = 2 the run stops, never silently, and the
    interpreted, fused and batch paths raise the same type with the same attributes."""
    from bfnn_blocks import NodeCapacityError
    d = paper_diagram(N_max=2)
    with pytest.raises(NodeCapacityError) as err:
        blocks.simulate(d, 0.5, solver="rk4", dt=1e-3, record=["est_C.nodes"])
    assert type(err.value) is NodeCapacityError
    assert err.value.block == "est_C" and err.value.time == pytest.approx(0.298)
    errors = [err.value]
    with pytest.raises(NodeCapacityError) as err:
        blocks.simulate(d, 0.5, solver="rk4", dt=1e-3, record=["est_C.nodes"], fused=True)
    errors.append(err.value)
    (batch,) = blocks.batch_simulate(d, [{}], 0.5, dt=1e-3, record=["est_C.nodes"], simd=False)
    errors.append(batch)
    for e in errors:
        assert type(e) is NodeCapacityError and e.block == "est_C" and e.parameter == "N_max"
        assert "all N_max = 2 slots are used" in str(e) and abs(e.time - 0.298) <= 1e-3
        assert e.result.status == "error" and e.result["est_C.nodes"][-1] == 2
    res = blocks.simulate(paper_diagram(N_max=2, capacity_policy="saturate"), 0.5, solver="rk4", dt=1e-3,
                          record=["est_C.nodes", "est_C.saturated"])
    assert res["est_C.nodes"][-1] == 2 and res["est_C.saturated"][-1] == 1.0


def test_diagram_pickles_and_runs_the_same():
    """Blocks hold no values and no unpicklable closures: a pickled diagram (process pools) runs identically."""
    import pickle
    d = paper_diagram()
    r1 = blocks.simulate(d, 0.05, solver="rk4", dt=1e-3, record=["arm.x", "est_C.nodes"])
    d2 = pickle.loads(pickle.dumps(d))
    r2 = blocks.simulate(d2, 0.05, solver="rk4", dt=1e-3, record=["arm.x", "est_C.nodes"])
    assert np.array_equal(r1["arm.x"], r2["arm.x"]) and np.array_equal(r1["est_C.nodes"], r2["est_C.nodes"])
    blocks.symbolic.fuse(d)
    for block in d.flat.leaves.values():       # the symbolic memo of the estimators is not pickled
        pickle.dumps(block)
