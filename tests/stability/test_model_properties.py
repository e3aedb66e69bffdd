"""Model-property checks pass on the library's arm and fail on deliberately wrong models."""

import numpy as np

from blocks.backend import NUMPY
from bfnn_blocks import arm_model
from bfnn_blocks.stability.model import (ARM, cartesian_misprinted, check_cartesian_equivalence,
                                         check_gravity_virtual_work, check_inertia_positive_definite,
                                         check_skew_cartesian, check_skew_joint, model_checks, sample_joint_states)


def flipped_coriolis(xp, q, qdot, p):
    return -arm_model.coriolis_matrix(xp, q, qdot, p)


def test_all_properties_hold_on_the_library_model():
    res = {r.name: r for r in model_checks()}
    for name in ("inertia_positive_definite", "skew_joint", "skew_cartesian", "cartesian_equivalence",
                 "gravity_virtual_work"):
        assert res[name].kind == "property" and res[name].holds, res[name]
    assert res["skew_joint"].details["max_relative_symmetric_part"] < 1e-12
    # eq. (3) as printed is reported (kind "paper"), and it fails
    for name in ("skew_cartesian_eq3_as_printed", "cartesian_equivalence_eq3_as_printed"):
        assert res[name].kind == "paper" and not res[name].holds and res[name].margin < -1.0


def test_inertia_eigenvalues_match_the_closed_form():
    # D depends on q2 only: a = 10*0.25 + 0.83 + 10*(1 + 0.25) + 0.83, b = 10*1*0.5, d = 10*0.25 + 0.83
    a, b, d = 2.5 + 0.83 + 12.5 + 0.83, 5.0, 2.5 + 0.83
    lo = min(np.linalg.eigvalsh([[a + 2 * b * c, d + b * c], [d + b * c, d]])[0] for c in [np.cos(v) for v in np.linspace(-np.pi, np.pi, 61) if abs(np.sin(v)) >= 0.1])
    r = check_inertia_positive_definite()
    assert abs(r.details["lambda_min_D"] - lo) < 1e-9 * lo


def test_flipped_sign_in_C_fails_both_skew_checks():
    wrong = ARM.derived(coriolis=flipped_coriolis, label="C with flipped sign")
    j, c = check_skew_joint(wrong), check_skew_cartesian(wrong)
    assert not j.holds and j.margin < -1.0
    assert not c.holds and c.margin < -1.0
    # a consistent re-derivation from the correct joint model passes
    assert check_skew_cartesian(ARM.derived()).holds


def test_misprinted_eq3_fails_skew_and_equivalence():
    assert not check_skew_cartesian(misprinted=True).holds
    assert not check_skew_cartesian(ARM.with_(cartesian=cartesian_misprinted)).holds
    assert not check_cartesian_equivalence(misprinted=True).holds
    # the misprint: the second term is J^-T D J^-1, not J^-T D J^-1 Jdot J^-1
    q, qd = sample_joint_states(1, seed=5)
    _, c_bad, _ = cartesian_misprinted(NUMPY, q[0], qd[0], arm_model.TABLE_I)
    d, c, _ = arm_model.joint_dynamics(NUMPY, q[0], qd[0], arm_model.TABLE_I)
    ji = np.linalg.inv(arm_model.jacobian(NUMPY, q[0], arm_model.TABLE_I))
    np.testing.assert_allclose(c_bad, ji.T @ c @ ji - ji.T @ d @ ji, rtol=1e-12, atol=1e-12)


def test_wrong_gravity_mapping_fails_virtual_work():
    def cart_wrong(xp, q, qdot, p):
        dx, cx, _ = arm_model.cartesian_dynamics(xp, q, qdot, p)
        ji = np.linalg.inv(arm_model.jacobian(xp, q, p)) if not xp.symbolic else None
        import casadi as ca
        ji = ca.inv(arm_model.jacobian(xp, q, p)) if xp.symbolic else ji
        return dx, cx, ji @ arm_model.gravity_vector(xp, q, p)  # J^-1 G instead of J^-T G
    assert check_gravity_virtual_work().holds
    assert not check_gravity_virtual_work(ARM.with_(cartesian=cart_wrong)).holds


def test_non_positive_definite_inertia_fails():
    def bad_inertia(xp, q, p):
        return arm_model.inertia_matrix(xp, q, p) - 3.5 * xp.matrix([[1.0, 0.0], [0.0, 1.0]])
    r = check_inertia_positive_definite(ARM.derived(inertia=bad_inertia))
    assert not r.holds and r.margin < 0
