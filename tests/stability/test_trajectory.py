"""The Lyapunov claims along short simulated trajectories (RK4, dt = 1e-3)."""

import numpy as np
import pytest

from blocks.backend import NUMPY
from bfnn_blocks import arm_model, paper_diagram
from bfnn_blocks.stability.derivative import bound_checks, constants
from bfnn_blocks.stability.lyapunov import build_lyapunov
from bfnn_blocks.stability.trajectory import (TRAJECTORY_EXPRS, fit_ideal_weights, simulate_for_checks,
                                              trajectory_checks)
from blocks.context import layout_of
from blocks.symbolic.lyapunov import evaluate_along


def _by_name(results):
    return {r.name: r for r in results}


@pytest.fixture(scope="module")
def true_paper():
    d = paper_diagram(model="true")
    L = build_lyapunov(d)
    r, status = simulate_for_checks(d, 2.0)
    return L, r, status


@pytest.fixture(scope="module")
def bfnn_paper():
    d = paper_diagram(model="bfnn", N_max=12)
    L = build_lyapunov(d)
    r, status = simulate_for_checks(d, 1.0)
    return L, r, status


def test_true_model_properties_hold_along_the_trajectory(true_paper):
    L, r, status = true_paper
    assert status == "ok"
    checks, const, info = trajectory_checks(L, r, status=status)
    res = _by_name(checks)
    for c in checks:
        if c.kind == "property":
            assert c.holds, c
    # V1 is V_BLF + 1/2 z2^T D_x z2 and decreases at every sample (sgn term dissipative)
    assert np.all(info["arrays"]["Vdot"] < 0)
    # gamma: the Kp term binds for the paper's gains, 2*80/lambda_max(D_x) (lambda_max ~ 14.9 kg)
    assert const.gamma == pytest.approx(2 * 80.0 / const.lam_max_Dx)
    assert const.gamma == const.gamma_paper and const.nu == 0.0
    assert res["bound_28_paper"].holds


def test_too_large_gamma_fails_along_the_trajectory(true_paper):
    L, r, _ = true_paper
    out = evaluate_along(L.fs, r, {k: L.exprs[k] for k in TRAJECTORY_EXPRS})
    c = constants(L, out)
    slowest = -np.max(out["Vdot"] / out["V"])  # the slowest decay rate seen along the run
    assert slowest > c.gamma
    ok = _by_name(bound_checks(L, out, c, gamma_override=0.99 * slowest, t=r.t))["bound_28_gamma_override"]
    bad = _by_name(bound_checks(L, out, c, gamma_override=1.05 * slowest, t=r.t))["bound_28_gamma_override"]
    assert ok.holds and not bad.holds
    assert bad.where["t"] == pytest.approx(r.t[np.argmax(out["Vdot"] / out["V"])], abs=0.05)


def test_bfnn_trajectory(bfnn_paper):
    L, r, status = bfnn_paper
    checks, const, info = trajectory_checks(L, r, status=status)
    res = _by_name(checks)
    for c in checks:
        if c.kind == "property":
            assert c.holds, c
    # the paper's gamma has no weight term: with V1 dominated by |W*|^2/2, (28) as printed fails
    assert not res["bound_28_paper"].holds
    assert const.gamma == pytest.approx(1.5)
    # W* fit: least squares, so the residual of the true G_x (numpy, from the recorded q) is
    # orthogonal to the recorded regressors
    fit = info["Wstar_fit"]
    assert fit["G"]["rms_residual"] < 0.2 * fit["G"]["rms_true"]
    w, _ = fit_ideal_weights(L, r)
    th = evaluate_along(L.fs, r, {"th": L.fs.signal("est_G.vartheta")})["th"]
    arm = layout_of(L.diagram).x_slots["arm"]
    gx = np.array([arm_model.cartesian_dynamics(NUMPY, x[arm.start:arm.start + 2], x[arm.start + 2:arm.start + 4],
                                                arm_model.TABLE_I)[2] for x in r.x])
    resid = gx - th @ w["G"].reshape(-1, 2)
    assert np.abs(th.T @ resid).max() < 1e-8 * np.abs(th.T @ gx).max()
    # node insertions change z and make V1 jump; the number of changes is bounded by the nodes added
    slots = layout_of(L.diagram).z_slots
    added = 0
    for k in "DCG":
        lay, s = L.diagram.flat.leaves[f"est_{k}"].layout, slots[f"est_{k}"]
        added += int(lay.count(r.z[-1][s.start:s.stop])) - 1  # each network starts with one node
    assert 1 <= info["V1_jumps"]["count"] <= added
