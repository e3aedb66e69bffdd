"""dV1/dt by CasADi along the closed loop against (25)-(27), and the bound (28) at random states."""

import numpy as np
import pytest

from blocks.backend import NUMPY
from bfnn_blocks import PAPER_Q0, arm_model, paper_diagram
from bfnn_blocks.stability.derivative import bound_checks, check_identities, constants, evaluate_points
from bfnn_blocks.stability.lyapunov import build_lyapunov
from bfnn_blocks.stability.samples import sample_states

Q_AROUND = np.array([PAPER_Q0, [1.6, -1.3], [1.45, -1.2]])


@pytest.fixture(scope="module")
def true_high_gain():
    return build_lyapunov(paper_diagram(model="true", Kp=1000.0))


@pytest.fixture(scope="module")
def bfnn_paper():
    return build_lyapunov(paper_diagram(model="bfnn", N_max=8))


def _by_name(results):
    return {r.name: r for r in results}


def test_true_model_identities(true_high_gain):
    L = true_high_gain
    out = evaluate_points(L, sample_states(L, Q_AROUND, 60, seed=3))
    res = _by_name(check_identities(L, out))
    for name in ("blf_part", "skew_term", "z2_part", "eq25", "eq27_complete"):
        assert res[name].holds, res[name]
        assert res[name].details["max_relative_error"] < 1e-12
    # (27) printed as an equality drops -z2^T Kr sgn(z2): wrong wherever z2 != 0
    assert not res["eq27_as_printed"].holds


def test_z2_zero_derivative_is_minus_k1_times_blf_computed_independently(true_high_gain):
    L = true_high_gain
    pts = sample_states(L, Q_AROUND, 40, family="z2_zero", seed=4)
    out = evaluate_points(L, pts, ["Vdot", "z2"])
    assert np.abs(out["z2"]).max() < 1e-12
    link = arm_model.TABLE_I
    x = np.array([arm_model.forward_kinematics(NUMPY, q, link) for q in pts["x"][:, 0:2]])
    z1 = x - pts["x"][:, 4:6]  # arm state [q, qdot] then impedance state [x_r, xdot_r]
    mu, k1 = 0.5, np.array([40.0, 60.0])
    V = mu ** 2 / np.pi * np.tan(np.pi * z1 ** 2 / (2 * mu ** 2))
    np.testing.assert_allclose(out["Vdot"], -(V * k1).sum(axis=1), rtol=1e-10)


def test_too_large_gamma_fails_and_corrected_gamma_holds(true_high_gain):
    L = true_high_gain
    out = evaluate_points(L, sample_states(L, Q_AROUND, 80, family="z2_zero", seed=5))
    c = constants(L, out)
    assert c.gamma == pytest.approx(40.0)       # min(k1i) = 40 < 2 lambda_min(Kp)/lambda_max(D_x)
    assert c.gamma_paper == pytest.approx(80.0)  # the paper's min(2 k1i, ...)
    res = _by_name(bound_checks(L, out, c))
    assert res["bound_28_corrected"].holds and res["bound_28_explicit"].holds
    assert not res["bound_28_paper"].holds and res["bound_28_paper"].kind == "paper"
    over = _by_name(bound_checks(L, out, c, gamma_override=1.2 * c.gamma))
    assert not over["bound_28_gamma_override"].holds


def test_bfnn_identities_and_adaptive_law(bfnn_paper):
    L = bfnn_paper
    out = evaluate_points(L, sample_states(L, Q_AROUND, 40, seed=6, nodes=4))
    res = _by_name(check_identities(L, out))
    for name in ("blf_part", "skew_term", "z2_part", "weight_part", "adaptive_law", "eq25", "eq27_complete"):
        assert res[name].holds, res[name]
    # the E_x sign of (25)/(23) as printed, and (27) as an equality, are wrong
    assert not res["eq25_as_printed"].holds
    assert not res["eq27_as_printed"].holds


def test_bfnn_weight_error_decays_at_delta_gamma_not_at_the_papers_rate(bfnn_paper):
    L = bfnn_paper
    out = evaluate_points(L, sample_states(L, Q_AROUND, 40, family="weights_only", seed=7, nodes=4))
    c = constants(L, out)
    assert c.gamma == pytest.approx(1.5)  # min(delta_j Gamma_j) = delta_D = delta_C = 1.5
    res = _by_name(bound_checks(L, out, c))
    assert res["assumption_Kr_bounds_Ex"].holds  # W* ~ the true model at each state: E_x small
    assert res["bound_28_corrected"].holds and res["bound_28_explicit"].holds
    assert not res["bound_28_paper"].holds
    assert not _by_name(bound_checks(L, out, c, gamma_override=2.0 * c.gamma))["bound_28_gamma_override"].holds


def test_flipped_sign_in_C_breaks_the_skew_step_of_the_derivation():
    """V1 and the hand-derived terms with C_x from a C of flipped sign: Dx_dot - 2 C_x is no longer
    skew, so the step from the CasADi derivative to (25) fails; the BLF part does not involve C."""
    from bfnn_blocks.stability.model import ARM

    def flipped(xp, q, qd, p):
        return -arm_model.coriolis_matrix(xp, q, qd, p)
    L = build_lyapunov(paper_diagram(model="true"), cartesian=ARM.derived(coriolis=flipped).cartesian)
    out = evaluate_points(L, sample_states(L, Q_AROUND, 40, seed=8))
    res = _by_name(check_identities(L, out))
    assert res["blf_part"].holds
    assert not res["skew_term"].holds and res["skew_term"].details["max_relative_error"] > 1e-3
    # with the library's model the same points pass
    L0 = build_lyapunov(paper_diagram(model="true"))
    assert _by_name(check_identities(L0, evaluate_points(L0, sample_states(L0, Q_AROUND, 40, seed=8))))[
        "skew_term"].holds
