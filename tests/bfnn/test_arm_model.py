"""The arm's D, C, G, J, Jdot and Cartesian forms against independent computations.

Independent truth: kinetic and potential energy of the two uniform links
computed from their centre-of-mass positions (numerically differentiated),
finite-difference Euler-Lagrange equations, energy conservation of the free
arm integrated by scipy, and the joint-space equation mapped to Cartesian space.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from blocks.backend import NUMPY as xp
from bfnn_blocks import arm_model as am

P = dict(am.TABLE_I)
RNG = np.random.default_rng(7)
H = 1e-6


def com_positions(q, p=P):
    """Link centre-of-mass positions, written from the geometry (not from arm_model)."""
    q1, q12 = q[0], q[0] + q[1]
    c1 = 0.5 * p["l1"] * np.array([math.cos(q1), math.sin(q1)])
    elbow = p["l1"] * np.array([math.cos(q1), math.sin(q1)])
    c2 = elbow + 0.5 * p["l2"] * np.array([math.cos(q12), math.sin(q12)])
    return c1, c2


def kinetic_energy(q, qd, p=P):
    """Kinetic energy from centre-of-mass velocities (central differences of positions) and link rates."""
    a1, a2 = com_positions(q + H * qd, p)
    b1, b2 = com_positions(q - H * qd, p)
    v1, v2 = (a1 - b1) / (2 * H), (a2 - b2) / (2 * H)
    w1, w2 = qd[0], qd[0] + qd[1]
    return 0.5 * (p["m1"] * v1 @ v1 + p["I1"] * w1 ** 2 + p["m2"] * v2 @ v2 + p["I2"] * w2 ** 2)


def potential_energy(q, p=P):
    c1, c2 = com_positions(q, p)
    return p["g"] * (p["m1"] * c1[1] + p["m2"] * c2[1])


def samples(n=20):
    for _ in range(n):
        q = RNG.uniform(-math.pi, math.pi, 2)
        if abs(math.sin(q[1])) < 0.2:
            q[1] += 0.5
        yield q, RNG.uniform(-2, 2, 2)


def test_inertia_matrix_equals_energy_quadratic_form():
    worst = 0.0
    for q, qd in samples():
        D = am.inertia_matrix(xp, q, P)
        # polarisation recovers the full quadratic form from three energies
        e = np.eye(2)
        T11 = 2 * kinetic_energy(q, e[0])
        T22 = 2 * kinetic_energy(q, e[1])
        T12 = kinetic_energy(q, e[0] + e[1]) - 0.5 * (T11 + T22)
        D_ref = np.array([[T11, T12], [T12, T22]])
        worst = max(worst, np.abs(D - D_ref).max())
        assert np.allclose(D, D.T, atol=0)
        assert np.linalg.eigvalsh(D).min() > 0
        assert abs(0.5 * qd @ D @ qd - kinetic_energy(q, qd)) < 1e-7
    print(f"max |D - D_energy| = {worst:.2e}")
    assert worst < 1e-7


def test_gravity_is_gradient_of_potential():
    for q, _ in samples():
        G = am.gravity_vector(xp, q, P)
        G_ref = np.array([(potential_energy(q + H * e) - potential_energy(q - H * e)) / (2 * H) for e in np.eye(2)])
        assert np.abs(G - G_ref).max() < 1e-6


def test_coriolis_satisfies_euler_lagrange_and_skew_symmetry():
    worst_el = worst_skew = 0.0
    for q, qd in samples():
        C = am.coriolis_matrix(xp, q, qd, P)
        Ddot = (am.inertia_matrix(xp, q + H * qd, P) - am.inertia_matrix(xp, q - H * qd, P)) / (2 * H)
        # Euler-Lagrange: C qdot = Ddot qdot - dT/dq
        dTdq = np.array([(0.5 * qd @ am.inertia_matrix(xp, q + H * e, P) @ qd
                          - 0.5 * qd @ am.inertia_matrix(xp, q - H * e, P) @ qd) / (2 * H) for e in np.eye(2)])
        worst_el = max(worst_el, np.abs(C @ qd - (Ddot @ qd - dTdq)).max())
        N = Ddot - 2 * C
        worst_skew = max(worst_skew, np.abs(N + N.T).max())
    print(f"Euler-Lagrange residual {worst_el:.2e}, |N + N^T| {worst_skew:.2e}")
    assert worst_el < 1e-6 and worst_skew < 1e-6


def test_sign_flipped_coriolis_fails_the_skew_check():
    """The skew-symmetry check is able to fail: a wrong C is caught."""
    q, qd = np.array([0.3, 1.1]), np.array([0.7, -1.2])
    Ddot = (am.inertia_matrix(xp, q + H * qd, P) - am.inertia_matrix(xp, q - H * qd, P)) / (2 * H)
    N = Ddot + 2 * am.coriolis_matrix(xp, q, qd, P)
    assert np.abs(N + N.T).max() > 1.0


def test_free_arm_conserves_energy_and_power_balance():
    """Integrate D qddot + C qdot + G = tau with scipy: with tau = 0 the total energy is conserved."""
    def rhs(t, s):
        return np.concatenate([s[2:], am.joint_acceleration(xp, s[:2], s[2:], np.zeros(2), P)])
    s0 = np.array([0.4, 0.9, 0.5, -0.3])
    sol = solve_ivp(rhs, (0, 2.0), s0, rtol=1e-11, atol=1e-12, dense_output=True)
    E = [kinetic_energy(s[:2], s[2:]) + potential_energy(s[:2]) for s in sol.y.T]
    drift = np.max(np.abs(np.array(E) - E[0]))
    print(f"energy drift over 2 s: {drift:.2e} J (E0 = {E[0]:.3f} J)")
    assert drift < 1e-6
    # with a torque the energy rate equals the power tau . qdot
    tau = np.array([3.0, -1.5])
    q, qd = np.array([0.2, 0.8]), np.array([0.4, 0.6])
    qdd = am.joint_acceleration(xp, q, qd, tau, P)
    def energy(dt):
        qq, vv = q + dt * qd + 0.5 * dt * dt * qdd, qd + dt * qdd
        return kinetic_energy(qq, vv) + potential_energy(qq)
    h = 1e-4
    assert abs((energy(h) - energy(-h)) / (2 * h) - tau @ qd) < 1e-4


def test_kinematics_jacobian_and_its_derivative():
    for q, qd in samples():
        x = am.forward_kinematics(xp, q, P)
        tip = np.array([math.cos(q[0]) + math.cos(q[0] + q[1]), math.sin(q[0]) + math.sin(q[0] + q[1])])
        assert np.abs(x - tip).max() < 1e-15
        J = am.jacobian(xp, q, P)
        J_ref = np.column_stack([(am.forward_kinematics(xp, q + H * e, P) - am.forward_kinematics(xp, q - H * e, P))
                                 / (2 * H) for e in np.eye(2)])
        assert np.abs(J - J_ref).max() < 1e-8
        Jd_ref = (am.jacobian(xp, q + H * qd, P) - am.jacobian(xp, q - H * qd, P)) / (2 * H)
        assert np.abs(am.jacobian_dot(xp, q, qd, P) - Jd_ref).max() < 1e-8
        assert abs(np.linalg.det(J) - math.sin(q[1])) < 1e-13


def test_cartesian_forms_reproduce_joint_dynamics():
    """D_x xddot + C_x xdot + G_x = J^-T tau with xddot = J qddot + Jdot qdot (eqs. (1)-(4), (3) corrected)."""
    worst = 0.0
    for q, qd in samples():
        tau = RNG.uniform(-50, 50, 2)
        qdd = am.joint_acceleration(xp, q, qd, tau, P)
        J, Jd = am.jacobian(xp, q, P), am.jacobian_dot(xp, q, qd, P)
        xd, xdd = J @ qd, J @ qdd + Jd @ qd
        Dx, Cx, Gx = am.cartesian_dynamics(xp, q, qd, P)
        lhs = Dx @ xdd + Cx @ xd + Gx
        rhs = np.linalg.solve(J.T, tau)
        worst = max(worst, np.abs(lhs - rhs).max() / (1 + np.abs(rhs).max()))
        assert np.allclose(Gx, np.linalg.solve(J.T, am.gravity_vector(xp, q, P)), rtol=1e-13, atol=1e-11)
    print(f"max relative residual of the Cartesian equation: {worst:.2e}")
    assert worst < 1e-11


def test_cartesian_skew_symmetry_and_misprinted_eq3_fails():
    """Dx_dot - 2 C_x is skew along a trajectory; the printed eq. (3) (J for Jdot) is not."""
    worst = 0.0
    for q, qd in samples():
        Dxp = am.cartesian_dynamics(xp, q + H * qd, qd, P)[0]
        Dxm = am.cartesian_dynamics(xp, q - H * qd, qd, P)[0]
        Dx_dot = (Dxp - Dxm) / (2 * H)
        Dx, Cx, _ = am.cartesian_dynamics(xp, q, qd, P)
        N = Dx_dot - 2 * Cx
        worst = max(worst, np.abs(N + N.T).max())
        assert np.linalg.eigvalsh(Dx).min() > 0
    print(f"max |N_x + N_x^T| = {worst:.2e}")
    assert worst < 1e-5
    q, qd = np.array([1.8, -1.8]), np.array([0.5, -0.7])
    J = am.jacobian(xp, q, P)
    Ji = np.linalg.inv(J)
    D, C = am.inertia_matrix(xp, q, P), am.coriolis_matrix(xp, q, qd, P)
    Cx_printed = Ji.T @ C @ Ji - Ji.T @ D @ Ji @ J @ Ji
    Dx_dot = (am.cartesian_dynamics(xp, q + H * qd, qd, P)[0] - am.cartesian_dynamics(xp, q - H * qd, qd, P)[0]) / (2 * H)
    N = Dx_dot - 2 * Cx_printed
    assert np.abs(N + N.T).max() > 1.0


@pytest.mark.parametrize("fn", ["inertia_matrix", "gravity_vector", "forward_kinematics", "jacobian"])
def test_link_parameters_are_used(fn):
    """Changing a link parameter changes the model as the independent energy says (not Table I hard-coded)."""
    p2 = dict(P, m1=3.0, m2=7.0, l1=0.8, l2=1.3, I1=0.2, I2=0.9, g=9.81)
    q = np.array([0.7, 1.2])
    if fn == "inertia_matrix":
        D = am.inertia_matrix(xp, q, p2)
        qd = np.array([0.3, -0.8])
        assert abs(0.5 * qd @ D @ qd - kinetic_energy(q, qd, p2)) < 1e-7
    elif fn == "gravity_vector":
        G = am.gravity_vector(xp, q, p2)
        G_ref = [(potential_energy(q + H * e, p2) - potential_energy(q - H * e, p2)) / (2 * H) for e in np.eye(2)]
        assert np.allclose(G, G_ref, atol=1e-6)
    elif fn == "forward_kinematics":
        c1, c2 = com_positions(q, p2)
        tip = c2 + 0.5 * p2["l2"] * np.array([math.cos(q.sum()), math.sin(q.sum())])
        assert np.allclose(am.forward_kinematics(xp, q, p2), tip, atol=1e-15)
    else:
        assert abs(np.linalg.det(am.jacobian(xp, q, p2)) - 0.8 * 1.3 * math.sin(q[1])) < 1e-13
