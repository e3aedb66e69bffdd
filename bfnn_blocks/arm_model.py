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
in the paper: as printed, ``Dx_dot - 2 C_x`` is not skew-symmetric;
``bfnn check`` shows it)::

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

from typing import Any, Mapping, NamedTuple

from . import matrix2x2 as m2
from .backend_arrays import scalar_ns

__all__ = [
    "TABLE_I", "ArmTerms", "arm_terms", "jacobian_terms", "cartesian_terms", "solve_dynamics",
    "inertia_matrix", "coriolis_matrix", "gravity_vector", "joint_dynamics", "forward_kinematics",
    "jacobian", "jacobian_dot", "cartesian_velocity", "cartesian_dynamics", "joint_acceleration",
]

TABLE_I: dict[str, float] = {"m1": 10.0, "m2": 10.0, "l1": 1.0, "l2": 1.0, "I1": 0.83, "I2": 0.83, "g": 9.8}
"""Table I of the paper: link masses [kg], lengths [m], inertias about the centre of mass [kg m^2], gravity [m/s^2]."""

Params = Mapping[str, Any]


class ArmTerms(NamedTuple):
    """All model terms at one ``(q, qdot)`` as tuples of scalars (see :mod:`bfnn_blocks.matrix2x2`).

    ``D, C, J, Jdot`` are row-major 2x2 tuples, ``G, x, xdot`` 2-tuples.
    Computing them together shares the trigonometry; the public functions
    below return arrays. (A named tuple: immutable, and built several times
    faster than a frozen dataclass on the simulation's hot path.)
    """

    D: tuple
    C: tuple
    G: tuple
    J: tuple
    Jdot: tuple
    x: tuple
    xdot: tuple


def arm_terms(xp: Any, q: Any, qdot: Any, p: Params, scalars: bool = False) -> ArmTerms:
    """Joint-space model, kinematics and their derivatives at ``(q, qdot)``.

    ``q`` and ``qdot`` are arrays (numpy ``(2,)`` / CasADi ``(2, 1)``), or
    2-tuples of scalars with ``scalars=True``.

    Closed forms (uniform rods, ``lc = l/2``), from the Lagrangian::

        D11 = m1 lc1^2 + I1 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I2
        D12 = m2 (lc2^2 + l1 lc2 cos q2) + I2,   D22 = m2 lc2^2 + I2
        h = -m2 l1 lc2 sin q2,   C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]   (Christoffel form)
        G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2),   G2 = m2 lc2 g cos(q1 + q2)
    """
    S = scalar_ns(xp)
    q1, q2 = q if scalars else m2.vec(xp, q)
    w1, w2 = qdot if scalars else m2.vec(xp, qdot)
    l1, l2, m1, mm2, g = p["l1"], p["l2"], p["m1"], p["m2"], p["g"]
    lc1, lc2 = 0.5 * l1, 0.5 * l2
    s1, c1, s2, c2 = S.sin(q1), S.cos(q1), S.sin(q2), S.cos(q2)
    s12, c12 = S.sin(q1 + q2), S.cos(q1 + q2)
    b = mm2 * l1 * lc2
    d22 = mm2 * lc2 * lc2 + p["I2"]
    d11 = m1 * lc1 * lc1 + p["I1"] + mm2 * (l1 * l1 + lc2 * lc2) + p["I2"] + 2.0 * b * c2
    d12 = d22 + b * c2
    h = -b * s2
    w12 = w1 + w2
    g2 = mm2 * lc2 * g * c12
    J = _jacobian(l1, l2, s1, c1, s12, c12)
    return ArmTerms(
        D=(d11, d12, d12, d22),
        C=(h * w2, h * w12, -h * w1, 0.0 * h),
        G=((m1 * lc1 + mm2 * l1) * g * c1 + g2, g2),
        J=J,
        Jdot=(-l1 * c1 * w1 - l2 * c12 * w12, -l2 * c12 * w12, -l1 * s1 * w1 - l2 * s12 * w12, -l2 * s12 * w12),
        x=(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12),
        xdot=m2.mv(J, (w1, w2)),
    )


def _jacobian(l1: Any, l2: Any, s1: Any, c1: Any, s12: Any, c12: Any) -> tuple:
    return (-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)


def jacobian_terms(xp: Any, q1: Any, q2: Any, p: Params) -> tuple:
    """The Jacobian alone, row-major ``(J11, J12, J21, J22)`` [m/rad]: the same operations as :func:`arm_terms`' ``J``.

    Parameters
    ----------
    xp : backend
        Numpy or CasADi backend, or a namespace of element-wise numpy functions with
        ``symbolic=True`` (then ``q1``, ``q2`` may be whole time series).
    q1, q2 : scalar or numpy.ndarray
        Joint angles [rad] (equal shapes).
    p : mapping
        Link lengths ``l1``, ``l2`` [m] (:data:`TABLE_I`).
    """
    S = scalar_ns(xp)
    q12 = q1 + q2
    return _jacobian(p["l1"], p["l2"], S.sin(q1), S.cos(q1), S.sin(q12), S.cos(q12))


def cartesian_terms(t: ArmTerms) -> tuple[tuple, tuple, tuple]:
    """``(D_x, C_x, G_x)`` as tuples (eqs. (2), (3) corrected, (4)).

    ``D_x = J^-T D J^-1``, ``C_x = J^-T (C - D J^-1 Jdot) J^-1``, ``G_x = J^-T G``.
    """
    j_inv = m2.minv(t.J)
    j_inv_t = m2.mt(j_inv)
    dj = m2.mm(t.D, j_inv)
    cd = m2.mm(dj, t.Jdot)
    c_x = m2.mm(m2.mm(j_inv_t, tuple(a - b for a, b in zip(t.C, cd))), j_inv)
    return m2.mm(j_inv_t, dj), c_x, m2.mv(j_inv_t, t.G)


def solve_dynamics(t: ArmTerms, qdot: tuple, tau: tuple) -> tuple:
    """``qddot = D^-1 (tau - C qdot - G)`` on tuples."""
    return m2.mv(m2.minv(t.D), m2.vsub(m2.vsub(tau, m2.mv(t.C, qdot)), t.G))


def _rest(q: Any) -> Any:
    return q * 0.0


def inertia_matrix(xp: Any, q: Any, p: Params) -> Any:
    """Joint-space inertia matrix D(q) [kg m^2], symmetric positive definite, shape (2, 2)."""
    return m2.to_mat(xp, arm_terms(xp, q, _rest(q), p).D)


def coriolis_matrix(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """Coriolis/centrifugal matrix C(q, qdot) [kg m^2/s] in Christoffel form, shape (2, 2).

    ``C_kj = sum_i c_ijk qdot_i`` with ``c_ijk = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k)``,
    so that ``Ddot - 2 C`` is skew-symmetric.
    """
    return m2.to_mat(xp, arm_terms(xp, q, qdot, p).C)


def gravity_vector(xp: Any, q: Any, p: Params) -> Any:
    """Gravity torque G(q) = dU/dq [N m], shape (2,), gravity along -y."""
    return m2.to_vec(xp, arm_terms(xp, q, _rest(q), p).G)


def joint_dynamics(xp: Any, q: Any, qdot: Any, p: Params) -> tuple[Any, Any, Any]:
    """``(D, C, G)`` of the joint-space model ``D qddot + C qdot + G = tau``."""
    t = arm_terms(xp, q, qdot, p)
    return m2.to_mat(xp, t.D), m2.to_mat(xp, t.C), m2.to_vec(xp, t.G)


def forward_kinematics(xp: Any, q: Any, p: Params) -> Any:
    """End-effector position x = [l1 cos q1 + l2 cos(q1+q2), l1 sin q1 + l2 sin(q1+q2)] [m], shape (2,)."""
    S = scalar_ns(xp)
    q1, q2 = m2.vec(xp, q)
    return xp.stack([p["l1"] * S.cos(q1) + p["l2"] * S.cos(q1 + q2),
                     p["l1"] * S.sin(q1) + p["l2"] * S.sin(q1 + q2)])


def jacobian(xp: Any, q: Any, p: Params) -> Any:
    """Jacobian J = dx/dq [m/rad], shape (2, 2); det J = l1 l2 sin q2 (singular at q2 = 0, pi)."""
    return m2.to_mat(xp, arm_terms(xp, q, _rest(q), p).J)


def jacobian_dot(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """Time derivative of the Jacobian along ``qdot``, shape (2, 2)."""
    return m2.to_mat(xp, arm_terms(xp, q, qdot, p).Jdot)


def cartesian_velocity(xp: Any, q: Any, qdot: Any, p: Params) -> Any:
    """End-effector velocity xdot = J qdot [m/s], shape (2,)."""
    return m2.to_vec(xp, arm_terms(xp, q, qdot, p).xdot)


def cartesian_dynamics(xp: Any, q: Any, qdot: Any, p: Params) -> tuple[Any, Any, Any]:
    """``(D_x, C_x, G_x)`` of eqs. (2), (3) corrected, (4).

    Returns
    -------
    D_x : (2, 2) [kg]
    C_x : (2, 2) [kg/s]
    G_x : (2,) [N]
    """
    d_x, c_x, g_x = cartesian_terms(arm_terms(xp, q, qdot, p))
    return m2.to_mat(xp, d_x), m2.to_mat(xp, c_x), m2.to_vec(xp, g_x)


def joint_acceleration(xp: Any, q: Any, qdot: Any, tau: Any, p: Params) -> Any:
    """qddot = D^-1 (tau - C qdot - G) [rad/s^2] for joint torques ``tau`` [N m], shape (2,)."""
    return m2.to_vec(xp, solve_dynamics(arm_terms(xp, q, qdot, p), m2.vec(xp, qdot), m2.vec(xp, tau)))
