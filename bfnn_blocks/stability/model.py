r"""Structural properties of the arm model that the Lyapunov argument of Section III relies on.

Every check takes an :class:`ArmFunctions` bundle (default: the functions of
:mod:`bfnn_blocks.arm_model`), builds the matrices once on CasADi SX symbols
and evaluates the claim at many points with :func:`blocks.symbolic.lyapunov.evaluate_at`:

* :func:`check_inertia_positive_definite`: D(q) symmetric positive definite,
  and D_x = J^-T D J^-1 (2) positive definite wherever ``|sin q2| >= margin``
  (det J = l1 l2 sin q2); also reports the range of the eigenvalues of D_x,
  whose largest enters the rate gamma of (28);
* :func:`check_skew_joint`: ``Ddot - 2 C`` skew-symmetric, ``Ddot = (dD/dq) qdot``;
* :func:`check_skew_cartesian`: ``Dx_dot - 2 C_x`` skew-symmetric with C_x of
  eq. (3) corrected, or with the eq. (3) as printed (which fails);
* :func:`check_cartesian_equivalence`: (1)-(4) is the joint-space model
  written in Cartesian coordinates (``D_x xddot + C_x xdot + G_x = J^-T tau``);
* :func:`check_gravity_virtual_work`: ``G_x^T dx = G^T dq`` for ``dx = J dq``
  with ``G = dU/dq`` from a potential energy written here independently.

No simplifier in CasADi proves trigonometric identities, so "symbolically
zero" is checked as: the exact CasADi expression, evaluated at random points
(double precision), is zero to a relative tolerance of 1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping

import numpy as np

import casadi as ca

from blocks.backend import CASADI
from blocks.symbolic.lyapunov import evaluate_at

from .. import arm_model
from ..backend_arrays import inv2
from ..arm_model import TABLE_I
from .result import CheckResult, worst_of

__all__ = ["ArmFunctions", "ARM", "cartesian_misprinted", "cartesian_from", "potential_energy", "sample_joint_states",
           "check_inertia_positive_definite", "check_skew_joint", "check_skew_cartesian",
           "check_cartesian_equivalence", "check_gravity_virtual_work", "model_checks"]

SKEW_TOL = 1e-12
"""Relative tolerance of the skew-symmetry and identity checks (double-precision rounding is ~1e-15)."""


def cartesian_misprinted(xp: Any, q: Any, qdot: Any, p: Mapping[str, Any]) -> tuple[Any, Any, Any]:
    """``(D_x, C_x, G_x)`` with eq. (3) exactly as printed: ``C_x = J^-T C J^-1 - J^-T D J^-1 J J^-1``.

    The printed second term has ``J`` where ``Jdot`` belongs, so it reduces to ``J^-T D J^-1``.
    """
    d, c, g = arm_model.joint_dynamics(xp, q, qdot, p)
    j = arm_model.jacobian(xp, q, p)
    ji = inv2(xp, j)
    jit = ji.T
    return jit @ d @ ji, jit @ c @ ji - jit @ d @ ji @ j @ ji, jit @ g


@dataclass(frozen=True)
class ArmFunctions:
    """The model functions a check uses (swap one to check a deliberately wrong model).

    Signatures as in :mod:`bfnn_blocks.arm_model`: ``inertia(xp, q, p)``,
    ``coriolis(xp, q, qdot, p)``, ``gravity(xp, q, p)``, ``jacobian(xp, q, p)``,
    ``jacobian_dot(xp, q, qdot, p)``, ``cartesian(xp, q, qdot, p) -> (D_x, C_x, G_x)``.
    """

    inertia: Callable[..., Any] = arm_model.inertia_matrix
    coriolis: Callable[..., Any] = arm_model.coriolis_matrix
    gravity: Callable[..., Any] = arm_model.gravity_vector
    jacobian: Callable[..., Any] = arm_model.jacobian
    jacobian_dot: Callable[..., Any] = arm_model.jacobian_dot
    cartesian: Callable[..., Any] = arm_model.cartesian_dynamics
    label: str = "arm_model"

    def with_(self, **changes: Any) -> "ArmFunctions":
        """A copy with some functions replaced."""
        return replace(self, **changes)

    def derived(self, **changes: Any) -> "ArmFunctions":
        """A copy with joint functions replaced and ``cartesian`` re-derived from them by (2)-(4), (3) corrected."""
        new = replace(self, **changes)
        return replace(new, cartesian=cartesian_from(new))


def cartesian_from(arm: "ArmFunctions") -> Callable[..., Any]:
    """``cartesian(xp, q, qdot, p)`` built from the joint functions of ``arm`` by (2), (3) corrected, (4)."""
    def cartesian(xp: Any, q: Any, qdot: Any, p: Mapping[str, Any]) -> tuple[Any, Any, Any]:
        j = arm.jacobian(xp, q, p)
        ji = inv2(xp, j)
        d = arm.inertia(xp, q, p)
        c = arm.coriolis(xp, q, qdot, p)
        return ji.T @ d @ ji, ji.T @ (c - d @ ji @ arm.jacobian_dot(xp, q, qdot, p)) @ ji, ji.T @ arm.gravity(xp, q, p)
    return cartesian


ARM = ArmFunctions()
"""The library's model (:mod:`bfnn_blocks.arm_model`, eq. (3) corrected)."""


def potential_energy(q: Any, p: Mapping[str, Any]) -> Any:
    """U(q) [J] of two uniform rods (centres of mass at l/2), gravity along -y; independent of arm_model."""
    y1 = 0.5 * p["l1"] * ca.sin(q[0])
    y2 = p["l1"] * ca.sin(q[0]) + 0.5 * p["l2"] * ca.sin(q[0] + q[1])
    return p["g"] * (p["m1"] * y1 + p["m2"] * y2)


def sample_joint_states(n: int, *, seed: int = 0, sin_margin: float = 0.1, qdot_max: float = 3.0) -> tuple[
        np.ndarray, np.ndarray]:
    """``n`` random ``(q, qdot)`` with ``|sin q2| >= sin_margin`` (away from singular J), shapes (n, 2)."""
    rng = np.random.default_rng(seed)
    q = np.empty((0, 2))
    while len(q) < n:
        c = rng.uniform(-np.pi, np.pi, size=(2 * n, 2))
        q = np.vstack([q, c[np.abs(np.sin(c[:, 1])) >= sin_margin]])
    return q[:n], rng.uniform(-qdot_max, qdot_max, size=(n, 2))


def _symbols():
    return ca.SX.sym("q", 2), ca.SX.sym("qdot", 2)


def _vec(m: Any) -> Any:
    m = ca.SX(m)
    return ca.reshape(m.T, m.numel(), 1)  # row-major


def _mat(rows: np.ndarray) -> np.ndarray:
    return rows.reshape(-1, 2, 2)


def _where_q(q: np.ndarray, qd: np.ndarray | None, i: int) -> dict[str, Any]:
    w = {"q": q[i].tolist(), "sin_q2": float(np.sin(q[i, 1]))}
    if qd is not None:
        w["qdot"] = qd[i].tolist()
    return w


def check_inertia_positive_definite(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I, *,
                                    sin_margin: float = 0.1, n_grid: int = 61) -> CheckResult:
    """D(q) symmetric positive definite on a grid of q; D_x too where ``|sin q2| >= sin_margin``.

    Margin: the smallest eigenvalue of the symmetric parts [kg m^2 for D, kg for D_x],
    minus the asymmetry (so a non-symmetric matrix also fails).
    """
    q, qd = _symbols()
    g1 = np.linspace(-np.pi, np.pi, n_grid)
    Q = np.array([[a, b] for a in g1 for b in g1 if abs(np.sin(b)) >= sin_margin])
    out = evaluate_at([q, qd], [Q, np.zeros(2)],
                      {"D": _vec(arm.inertia(CASADI, q, p)), "Dx": _vec(arm.cartesian(CASADI, q, qd, p)[0])})
    res = {}
    for key in ("D", "Dx"):
        M = _mat(out[key])
        asym = np.abs(M - M.transpose(0, 2, 1)).max(axis=(1, 2))
        eig = np.linalg.eigvalsh(0.5 * (M + M.transpose(0, 2, 1)))
        res[key] = (eig, asym)
    lo_D, asym_D = res["D"][0][:, 0], res["D"][1]
    lo_X, asym_X = res["Dx"][0][:, 0], res["Dx"][1]
    margins = np.minimum(lo_D - asym_D, lo_X - asym_X)
    m, i = worst_of(margins)
    return CheckResult(
        "inertia_positive_definite",
        "D(q) and D_x(q) = J^-T D J^-1 (2) are symmetric positive definite where |sin q2| >= "
        f"{sin_margin} (J non-singular)", "property", m > 0, m, _where_q(Q, None, i),
        {"points": len(Q), "sin_margin": sin_margin, "lambda_min_D": float(lo_D.min()),
         "lambda_max_D": float(res["D"][0][:, 1].max()), "lambda_min_Dx": float(lo_X.min()),
         "lambda_max_Dx": float(res["Dx"][0][:, 1].max()), "max_asymmetry": float(max(asym_D.max(), asym_X.max())),
         "margin_units": "kg m^2 (D) / kg (D_x): smallest eigenvalue minus asymmetry", "model": arm.label})


def _skew_result(name: str, claim: str, kind: str, N: np.ndarray, q: np.ndarray, qd: np.ndarray,
                 extra: dict[str, Any]) -> CheckResult:
    S = N + N.transpose(0, 2, 1)
    scale = np.maximum(np.abs(N).max(axis=(1, 2)), 1.0)
    rel = np.abs(S).max(axis=(1, 2)) / scale
    m, i = worst_of(SKEW_TOL - rel)
    return CheckResult(name, claim, kind, m >= 0, m, _where_q(q, qd, i),
                       {"points": len(q), "max_relative_symmetric_part": float(rel.max()), "tolerance": SKEW_TOL,
                        "margin_units": "tolerance - |N + N^T|_max / max(1, |N|_max)", **extra})


def check_skew_joint(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I, *, n_points: int = 500,
                     seed: int = 0) -> CheckResult:
    """``N = Ddot - 2 C`` with ``Ddot = (dD/dq) qdot`` (CasADi) satisfies ``N + N^T = 0``."""
    q, qd = _symbols()
    D = ca.SX(arm.inertia(CASADI, q, p))
    Ddot = ca.reshape(ca.jtimes(ca.reshape(D, 4, 1), q, qd), 2, 2)
    N = Ddot - 2 * ca.SX(arm.coriolis(CASADI, q, qd, p))
    Q, QD = sample_joint_states(n_points, seed=seed)
    out = evaluate_at([q, qd], [Q, QD], {"N": _vec(N)})
    return _skew_result("skew_joint", "Ddot - 2C is skew-symmetric in joint space (Christoffel C)", "property",
                        _mat(out["N"]), Q, QD, {"model": arm.label})


def _cartesian_N(cartesian: Callable[..., Any], p: Mapping[str, float]):
    q, qd = _symbols()
    Dx, Cx, _ = cartesian(CASADI, q, qd, p)
    Dx = ca.SX(Dx)
    Dxdot = ca.reshape(ca.jtimes(ca.reshape(Dx, 4, 1), q, qd), 2, 2)  # x depends on t through q only
    return q, qd, Dxdot - 2 * ca.SX(Cx)


def check_skew_cartesian(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I, *, n_points: int = 500,
                         seed: int = 1, misprinted: bool = False) -> CheckResult:
    """``Dx_dot - 2 C_x`` skew-symmetric, with C_x from ``arm.cartesian`` or the misprinted eq. (3).

    With ``misprinted=True`` the result is a ``paper`` claim (eq. (3) as printed), expected to fail.
    """
    cart = cartesian_misprinted if misprinted else arm.cartesian
    q, qd, N = _cartesian_N(cart, p)
    Q, QD = sample_joint_states(n_points, seed=seed)
    out = evaluate_at([q, qd], [Q, QD], {"N": _vec(N)})
    if misprinted:
        claim = "Dx_dot - 2C_x is skew-symmetric with eq. (3) as printed: C_x = J^-T C J^-1 - J^-T D J^-1 J J^-1"
        return _skew_result("skew_cartesian_eq3_as_printed", claim, "paper", _mat(out["N"]), Q, QD,
                            {"corrected_form": "C_x = J^-T (C - D J^-1 Jdot) J^-1"})
    return _skew_result("skew_cartesian", "Dx_dot - 2C_x is skew-symmetric with C_x = J^-T (C - D J^-1 Jdot) J^-1 "
                        "(eq. (3) corrected)", "property", _mat(out["N"]), Q, QD, {"model": arm.label})


def check_cartesian_equivalence(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I, *, n_points: int = 500,
                                seed: int = 2, misprinted: bool = False) -> CheckResult:
    """(1)-(4) equal the joint model: ``D_x xddot + C_x xdot + G_x = J^-T tau`` for ``xddot = J qddot + Jdot qdot``.

    ``qddot = D^-1 (tau - C qdot - G)`` with the joint functions of ``arm`` and random ``tau`` [N m].
    """
    q, qd = _symbols()
    tau = ca.SX.sym("tau", 2)
    D, C, G = (ca.SX(v) for v in (arm.inertia(CASADI, q, p), arm.coriolis(CASADI, q, qd, p),
                                  arm.gravity(CASADI, q, p)))
    J, Jd = ca.SX(arm.jacobian(CASADI, q, p)), ca.SX(arm.jacobian_dot(CASADI, q, qd, p))
    qdd = ca.solve(D, tau - C @ qd - G)
    xd, xdd = J @ qd, J @ qdd + Jd @ qd
    Dx, Cx, Gx = (cartesian_misprinted if misprinted else arm.cartesian)(CASADI, q, qd, p)
    lhs = ca.SX(Dx) @ xdd + ca.SX(Cx) @ xd + ca.SX(Gx)
    rhs = ca.solve(J.T, tau)
    Q, QD = sample_joint_states(n_points, seed=seed)
    T = np.random.default_rng(seed + 100).uniform(-100, 100, size=(n_points, 2))
    out = evaluate_at([q, qd, tau], [Q, QD, T], {"r": lhs - rhs, "s": rhs})
    rel = np.abs(out["r"]).max(axis=1) / np.maximum(np.abs(out["s"]).max(axis=1), 1.0)
    m, i = worst_of(SKEW_TOL * 1e3 - rel)  # two solves and inverses near |sin q2| = 0.1: allow 1e-9
    name = "cartesian_equivalence" + ("_eq3_as_printed" if misprinted else "")
    claim = ("D_x xddot + C_x xdot + G_x = J^-T tau (1)-(4) is the joint model D qddot + C qdot + G = tau "
             + ("with eq. (3) as printed" if misprinted else "with eq. (3) corrected"))
    return CheckResult(name, claim, "paper" if misprinted else "property", m >= 0, m,
                       {**_where_q(Q, QD, i), "tau": T[i].tolist()},
                       {"points": n_points, "max_relative_residual": float(rel.max()), "tolerance": SKEW_TOL * 1e3,
                        "margin_units": "tolerance - |residual| / max(1, |J^-T tau|) [-]", "model": arm.label})


def check_gravity_virtual_work(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I, *, n_points: int = 500,
                               seed: int = 3) -> CheckResult:
    """``G_x = J^-T G`` (4) is the Cartesian gravity force: ``G_x^T (J dq) = (dU/dq)^T dq`` for every dq.

    U is :func:`potential_energy` (written independently of :mod:`arm_model`);
    the joint gravity ``G`` of ``arm`` is also compared with ``dU/dq``.
    """
    q, qd = _symbols()
    U = potential_energy(q, p)
    gradU = ca.jacobian(U, q).T
    J = ca.SX(arm.jacobian(CASADI, q, p))
    Gx = ca.SX(arm.cartesian(CASADI, q, qd, p)[2])
    Q, QD = sample_joint_states(n_points, seed=seed)
    out = evaluate_at([q, qd], [Q, QD], {"vw": J.T @ Gx - gradU, "G": ca.SX(arm.gravity(CASADI, q, p)) - gradU,
                                         "U": gradU})
    scale = np.maximum(np.abs(out["U"]).max(axis=1), 1.0)
    rel = np.maximum(np.abs(out["vw"]).max(axis=1), np.abs(out["G"]).max(axis=1)) / scale
    m, i = worst_of(SKEW_TOL * 1e3 - rel)
    return CheckResult("gravity_virtual_work", "G_x = J^-T G (4): G_x^T dx = G^T dq for dx = J dq, and G = dU/dq",
                       "property", m >= 0, m, _where_q(Q, None, i),
                       {"points": n_points, "max_relative_residual": float(rel.max()), "tolerance": SKEW_TOL * 1e3,
                        "margin_units": "tolerance - max(|J^T G_x - dU/dq|, |G - dU/dq|) / max(1, |dU/dq|) [-]",
                        "model": arm.label})


def model_checks(arm: ArmFunctions = ARM, p: Mapping[str, float] = TABLE_I) -> list[CheckResult]:
    """All model-property checks, including eq. (3) as printed (a ``paper`` claim)."""
    return [check_inertia_positive_definite(arm, p), check_skew_joint(arm, p), check_skew_cartesian(arm, p),
            check_skew_cartesian(arm, p, misprinted=True), check_cartesian_equivalence(arm, p),
            check_cartesian_equivalence(arm, p, misprinted=True), check_gravity_virtual_work(arm, p)]
