r"""Dynamics of the planar two-link arm in a vertical plane, in joint and Cartesian space.

Pure functions of ``(xp, q, qdot, p)`` where ``xp`` is an array namespace of
:mod:`blocks.backend` (numpy or CasADi), ``q = [q1, q2]`` [rad] (q1 from the
+x axis, q2 relative to link 1), ``qdot`` [rad/s], and ``p`` a mapping with the
link parameters of Table I: ``m1, m2`` [kg], ``l1, l2`` [m], ``I1, I2``
[kg m^2] (about each link's centre of mass, which sits at ``l/2``: uniform
rods) and ``g`` [m/s^2] (gravity along -y).

Joint-space Lagrange-Euler model::

    D(q) qddot + C(q, qdot) qdot + G(q) = tau

with C in Christoffel form, so that ``Ddot - 2 C`` is skew-symmetric. The
Cartesian forms (2)-(4) of the paper, with eq. (3) corrected (it is misprinted
in the paper, see /work/shared/README.md)::

    D_x = J^-T D J^-1                                   (2)
    C_x = J^-T (C - D J^-1 Jdot) J^-1                   (3, corrected)
    G_x = J^-T G                                        (4)

so that ``D_x xddot + C_x xdot + G_x = J^-T tau`` and ``Dx_dot - 2 C_x`` is
skew-symmetric. The closed forms below follow from the Lagrangian
``L = sum_i (1/2 m_i |v_ci|^2 + 1/2 I_i w_i^2) - m_i g y_ci``; the tests check
them against an independent energy / finite-difference Euler-Lagrange
computation.

Vectors are ``(2,)`` on numpy and ``(2, 1)`` on CasADi; matrices ``(2, 2)``.
"""

from __future__ import annotations

from typing import Any, Mapping

from ._xp import inv2, scalar_ns

__all__ = [
    "TABLE_I",
    "inertia_matrix",
    "coriolis_matrix",
    "gravity_vector",
    "joint_dynamics",
    "forward_kinematics",
    "jacobian",
    "jacobian_dot",
    "cartesian_velocity",
    "cartesian_dynamics",
    "joint_acceleration",
]

TABLE_I: dict[str, float] = {"m1": 10.0, "m2": 10.0, "l1": 1.0, "l2": 1.0, "I1": 0.83, "I2": 0.83, "g": 9.8}
"""Table I of the paper: link masses [kg], lengths [m], inertias about the centre of mass [kg m^2], gravity [m/s^2]."""

Params = Mapping[str, Any]


def _inertia_terms(p: Params):
    lc1, lc2 = 0.5 * p["l1"], 0.5 * p["l2"]
    a = p["m1"] * lc1 * lc1 + p["I1"] + p["m2"] * (p["l1"] * p["l1"] + lc2 * lc2) + p["I2"]
    b = p["m2"] * p["l1"] * lc2
    d = p["m2"] * lc2 * lc2 + p["I2"]
    return a, b, d


def inertia_matrix(xp: Any, q: Any, p: Params) -> Any:
    """Joint-space inertia matrix D(q) [kg m^2], symmetric positive definite, shape (2, 2)."""
    S = scalar_ns(xp)
    a, b, d = _inertia_terms(p)
    c2 = S.cos(q[1])
    d12 = d + b * c2
    return xp.matrix([[a + 2.0 * b * c2, d12], [d12, d]])


def coriolis_matrix(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """Coriolis/centrifugal matrix C(q, qdot) [kg m^2/s] in Christoffel form, shape (2, 2).

    ``C_kj = sum_i c_ijk qdot_i`` with ``c_ijk = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k)``;
    for this arm ``h = -m2 l1 lc2 sin q2`` and ``C = [[h qdot2, h (qdot1 + qdot2)], [-h qdot1, 0]]``.
    """
    S = scalar_ns(xp)
    _, b, _ = _inertia_terms(p)
    h = -b * S.sin(q[1])
    return xp.matrix([[h * qdot[1], h * (qdot[0] + qdot[1])], [-h * qdot[0], 0.0 * h]])


def gravity_vector(xp: Any, q: Any, p: Params) -> Any:
    """Gravity torque G(q) = dU/dq [N m], shape (2,), gravity along -y."""
    S = scalar_ns(xp)
    lc1, lc2 = 0.5 * p["l1"], 0.5 * p["l2"]
    c1, c12 = S.cos(q[0]), S.cos(q[0] + q[1])
    g2 = p["m2"] * lc2 * p["g"] * c12
    return xp.stack([(p["m1"] * lc1 + p["m2"] * p["l1"]) * p["g"] * c1 + g2, g2])


def joint_dynamics(xp: Any, q: Any, qdot: Any, p: Params) -> tuple[Any, Any, Any]:
    """``(D, C, G)`` of the joint-space model ``D qddot + C qdot + G = tau``."""
    return inertia_matrix(xp, q, p), coriolis_matrix(xp, q, qdot, p), gravity_vector(xp, q, p)


def forward_kinematics(xp: Any, q: Any, p: Params) -> Any:
    """End-effector position x = [l1 cos q1 + l2 cos(q1+q2), l1 sin q1 + l2 sin(q1+q2)] [m], shape (2,)."""
    S = scalar_ns(xp)
    q12 = q[0] + q[1]
    return xp.stack([p["l1"] * S.cos(q[0]) + p["l2"] * S.cos(q12),
                     p["l1"] * S.sin(q[0]) + p["l2"] * S.sin(q12)])


def jacobian(xp: Any, q: Any, p: Params) -> Any:
    """Jacobian J = dx/dq [m/rad], shape (2, 2); det J = l1 l2 sin q2 (singular at q2 = 0, pi)."""
    S = scalar_ns(xp)
    q12 = q[0] + q[1]
    s1, c1, s12, c12 = S.sin(q[0]), S.cos(q[0]), S.sin(q12), S.cos(q12)
    l1, l2 = p["l1"], p["l2"]
    return xp.matrix([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def jacobian_dot(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """Time derivative of the Jacobian along ``qdot``, shape (2, 2)."""
    S = scalar_ns(xp)
    q12 = q[0] + q[1]
    w1, w12 = qdot[0], qdot[0] + qdot[1]
    s1, c1, s12, c12 = S.sin(q[0]), S.cos(q[0]), S.sin(q12), S.cos(q12)
    l1, l2 = p["l1"], p["l2"]
    return xp.matrix([[-l1 * c1 * w1 - l2 * c12 * w12, -l2 * c12 * w12],
                      [-l1 * s1 * w1 - l2 * s12 * w12, -l2 * s12 * w12]])


def cartesian_velocity(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """End-effector velocity xdot = J qdot [m/s], shape (2,)."""
    return jacobian(xp, q, p) @ qdot


def cartesian_dynamics(xp: Any, q: Any, qdot: Any, p: Params) -> tuple[Any, Any, Any]:
    """``(D_x, C_x, G_x)`` of eqs. (2), (3) corrected, (4).

    Returns
    -------
    D_x : (2, 2) [kg]
    C_x : (2, 2) [kg/s]
    G_x : (2,) [N]
    """
    d, c, gv = joint_dynamics(xp, q, qdot, p)
    j_inv = inv2(xp, jacobian(xp, q, p))
    j_inv_t = j_inv.T
    dj = d @ j_inv
    d_x = j_inv_t @ dj
    c_x = j_inv_t @ (c - dj @ jacobian_dot(xp, q, qdot, p)) @ j_inv
    return d_x, c_x, j_inv_t @ gv


def joint_acceleration(xp: Any, q: Any, qdot: Any, tau: Any, p: Params) -> Any:
    """qddot = D^-1 (tau - C qdot - G) [rad/s^2] for joint torques ``tau`` [N m], shape (2,)."""
    d, c, gv = joint_dynamics(xp, q, qdot, p)
    return inv2(xp, d) @ (tau - c @ qdot - gv)
