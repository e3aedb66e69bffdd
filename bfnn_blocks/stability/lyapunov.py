r"""The Lyapunov function V1 (24) of the closed loop, its derivative by CasADi, and the terms of (25)-(27).

:func:`build_lyapunov` fuses a :func:`~bfnn_blocks.paper_diagram` (``model="true"``
or ``"bfnn"``) and builds, on the fused symbols,

``V1 = sum_i mu_i^2/pi tan(pi z1i^2/(2 mu_i^2)) + 1/2 z2^T D_x z2 + sum_j 1/(2 Gamma_j) |W_j - W*_j|^2``   (24)

(the last sum only in BFNN mode; ``j`` runs over the D, C, G networks, ``W*_j``
are free SX symbols: the ideal weights of (22), constant in time). Its time
derivative along the closed loop is :func:`blocks.symbolic.lyapunov.time_derivative`:
CasADi differentiates through the control law (21), the adaptive laws (26),
the impedance reference (5), the wall (32) and the arm, with nothing
substituted by hand.

Separately, the terms of the hand derivation are written here from their
definitions, each from independent ingredients (the BLF formulas, the
Cartesian model of :mod:`arm_model`, the estimator outputs, the laws as printed):

=================  ==========================================================
``k1``             ``-sum_i k1i V_BLF,i``  (from ``rho_i phi_i = V_BLF,i``)
``cross``          ``rho^T z2`` (cancelled between the BLF and the z2 part)
``Kp``             ``-z2^T Kp z2``
``robust``         ``-z2^T Kr s(z2)``, ``s = sgn`` or ``tanh(./eps)``
``E``              ``-z2^T E_x``, ``E_x = eps_D alpha1dot + eps_C alpha1 + eps_G``,
                   ``eps = (true model) - W*^T vartheta`` (22)
``Wz``             ``z2^T (Dtilde alpha1dot + Ctilde alpha1 + Gtilde)``,
                   ``tilde = hat - W*^T vartheta``
``Wdot``           ``sum_j (1/Gamma_j) Wtilde_j . d/dt W_j`` (the actual rate)
``sigma``          ``-sum_j delta_j Wtilde_j . W_j``
``law``            ``sum_j [-vartheta_j Wtilde_j . (z2 a_j^T) + ...] - delta_j Wtilde_j . W_j``
                   (26) substituted by hand
=================  ==========================================================

so that, if the paper's derivation is right,
``dV1/dt = k1 + Kp + robust + E + Wz + Wdot`` (25, with ``-E_x``: see below) and
``= k1 + Kp + sigma + robust + E`` (27 plus the terms (27) drops).

Sign of E_x. With (22), ``eps = true - W*^T vartheta``, the error dynamics (23) has
``hat D - D_x = Dtilde - eps_D``, i.e. ``-E_x`` where the paper prints ``+E_x``.
The bound only uses ``|E_x| < K_r``, so the misprint is harmless; both signs
are reported.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca

from blocks.backend import CASADI
from blocks.symbolic.lyapunov import time_derivative

from .. import arm_model, blf
from ..arm_model import TABLE_I

__all__ = ["LyapunovModel", "build_lyapunov", "NETWORKS", "TANH_CONSTANT"]

NETWORKS = ("D", "C", "G")
"""The estimated quantities of (22), blocks ``est_D``, ``est_C``, ``est_G``."""

TANH_CONSTANT = 0.2785
"""``max_z (|z| - z tanh(z/eps)) / eps = max_u (u - u tanh u) = 0.27846``: with ``tanh(z2/eps)`` in
place of ``sgn(z2)`` the robust term is ``-Kr_ii |z2_i| + 0.2785 eps Kr_ii`` at worst per axis,
which adds ``0.2785 eps sum_i Kr_ii`` to nu."""


@dataclass
class LyapunovModel:
    """V1 (24), its CasADi derivative and the hand-derived terms, on one fused diagram.

    Attributes
    ----------
    diagram : blocks.Diagram
    fs : blocks.symbolic.FusedSystem
    mode : {"true", "bfnn"}
    sign : {"sgn", "tanh"}
    w_star : dict of str to casadi.SX
        Symbols of the ideal weights (BFNN mode), flattened row-major ``(N, m)``.
    exprs : dict of str to casadi.SX
        ``V, V_blf, V_z2, V_W`` and their CasADi derivatives ``Vdot, Vdot_blf, Vdot_z2, Vdot_W``;
        the terms listed in the module docstring (``T_k1`` ... ``T_law``); and helpers
        ``lam_max_Dx``, ``lam_min_Kp``, ``E_x`` (2), ``Kr_diag`` (2), ``z1``, ``z2``, ``q``.
    constants : dict
        Symbols of the gains: ``k1`` (2,), ``delta`` (per network), ``Gamma``, ``eps``.
    """

    diagram: Any
    fs: Any
    mode: str
    sign: str
    w_star: dict[str, Any]
    exprs: dict[str, Any] = field(default_factory=dict)
    constants: dict[str, Any] = field(default_factory=dict)

    @property
    def symbols(self) -> list[Any]:
        """``[t, x, z, u, p, W*_D, W*_C, W*_G]`` (the W* only in BFNN mode)."""
        return self.fs.args + [self.w_star[k] for k in NETWORKS if k in self.w_star]

    def network_sizes(self) -> dict[str, tuple[int, int]]:
        """``{"D": (N, m), ...}``: slots and outputs per network."""
        leaves = self.diagram.flat.leaves
        return {k: (leaves[f"est_{k}"].layout.N, leaves[f"est_{k}"].layout.m) for k in self.w_star}


def _col(v: Any) -> Any:
    v = ca.SX(v)
    return ca.reshape(v, v.numel(), 1)


def _eig2(M: Any) -> tuple[Any, Any]:
    """Eigenvalues (min, max) of a symmetric 2x2 SX matrix, in closed form."""
    a, b, d = M[0, 0], 0.5 * (M[0, 1] + M[1, 0]), M[1, 1]
    m, r = 0.5 * (a + d), ca.sqrt(0.25 * (a - d) ** 2 + b * b)
    return m - r, m + r


def build_lyapunov(diagram: Any, *, cartesian: Callable[..., Any] | None = None) -> LyapunovModel:
    """Build V1 (24) and the terms of (25)-(27) on ``diagram`` (a :func:`paper_diagram`).

    Parameters
    ----------
    diagram : blocks.Diagram
        Needs blocks ``arm``, ``imp``, ``blf``, ``ctrl`` and in BFNN mode ``est_D``, ``est_C``, ``est_G``
        wired as by :func:`bfnn_blocks.paper_diagram`.
    cartesian : callable, optional
        ``cartesian(xp, q, qdot, p) -> (D_x, C_x, G_x)``, the model that V1 and the hand-derived
        terms use (default :func:`bfnn_blocks.arm_model.cartesian_dynamics`, the plant's own);
        pass a deliberately wrong one to see the checks fail.

    Returns
    -------
    LyapunovModel
    """
    import blocks
    from blocks.errors import UnknownNameError

    leaves = diagram.flat.leaves
    for need in ("arm", "blf", "ctrl", "imp"):
        if need not in leaves:
            raise UnknownNameError(f"build_lyapunov needs a block '{need}' (a bfnn_blocks.paper_diagram); "
                                   f"the diagram has {sorted(leaves)}", block=need)
    mode = "bfnn" if "est_D" in leaves else "true"
    sign = leaves["ctrl"].sign
    fs = blocks.fuse(diagram)
    xs = fs.state("arm")
    q, qd = xs[0:2], xs[2:4]
    link = {k: fs.param(f"arm.{k}") for k in TABLE_I}
    cart = arm_model.cartesian_dynamics if cartesian is None else cartesian
    Dx, Cx, Gx = (ca.SX(v) for v in cart(CASADI, q, qd, link))

    z1, z2 = fs.signal("blf.z1"), fs.signal("blf.z2")
    alpha1, alpha1dot = fs.signal("blf.alpha1"), fs.signal("blf.alpha1dot")
    mu, K1 = fs.param("blf.mu"), fs.param("blf.K1")
    Kp, Kr, eps = fs.param("ctrl.Kp"), fs.param("ctrl.Kr"), fs.param("ctrl.eps")
    k1 = ca.vertcat(K1[0, 0], K1[1, 1])
    Krd = ca.vertcat(Kr[0, 0], Kr[1, 1])

    Vi = ca.vertcat(*[blf.blf_value(CASADI, z1[i], mu[i]) for i in range(2)])
    # rho from its printed formula (21), not from the block: the check compares the two derivations
    rho = ca.vertcat(*[z1[i] / ca.cos(ca.pi * z1[i] ** 2 / (2 * mu[i] ** 2)) ** 2 for i in range(2)])
    s = ca.sign(z2) if sign == "sgn" else ca.tanh(z2 / eps)

    V_blf = ca.sum1(Vi)
    V_z2 = 0.5 * ca.dot(z2, Dx @ z2)
    e: dict[str, Any] = {}
    e["T_k1"] = -ca.dot(k1, Vi)
    e["T_cross"] = ca.dot(rho, z2)
    e["T_Kp"] = -ca.dot(z2, Kp @ z2)
    e["T_robust"] = -ca.dot(z2, Krd * s)
    Dxdot = ca.reshape(time_derivative(fs, Dx), 2, 2)
    e["T_skew"] = 0.5 * ca.dot(z2, (Dxdot - 2 * Cx) @ z2)

    w_star: dict[str, Any] = {}
    zero = ca.SX(0.0)
    E_x = ca.SX.zeros(2, 1)
    Wz = zero
    Wdot = zero
    sigma = zero
    law = zero
    V_W = zero
    consts: dict[str, Any] = {"k1": k1, "eps": eps}
    if mode == "bfnn":
        true_terms = {"D": Dx, "C": Cx, "G": Gx}
        mult = {"D": alpha1dot, "C": alpha1, "G": None}
        for k in NETWORKS:
            est = leaves[f"est_{k}"]
            N, m = est.layout.N, est.layout.m
            Ws = ca.SX.sym(f"Wstar_{k}", N * m)
            w_star[k] = Ws
            W = fs.signal(f"est_{k}.weights")            # (N*m, 1) row-major (N, m)
            th = fs.signal(f"est_{k}.vartheta")           # (N, 1)
            Gam, dl = fs.param(f"est_{k}.Gamma"), fs.param(f"est_{k}.delta")
            consts[f"Gamma_{k}"], consts[f"delta_{k}"] = Gam, dl
            Wt = W - Ws
            V_W = V_W + ca.dot(Wt, Wt) / (2 * Gam)
            Wt_mat = ca.reshape(Wt, m, N).T              # (N, m)
            W_mat = ca.reshape(W, m, N).T
            Ws_mat = ca.reshape(Ws, m, N).T
            ideal = Ws_mat.T @ th                         # (m, 1): W*^T vartheta, row-major flat
            hat = _col(fs.signal(f"est_{k}.estimate"))
            tilde = hat - ideal                           # = Wtilde^T vartheta
            a = mult[k]
            if a is None:
                err = _col(true_terms[k]) - ideal         # eps_G (2,)
                E_x = E_x + err
                Wz = Wz + ca.dot(z2, tilde)
                # (26): d/dt W_j = -Gamma (vartheta_j z2 + delta W_j)
                cross = ca.dot(th, Wt_mat @ z2)
            else:
                err_m = true_terms[k] - ca.reshape(ideal, 2, 2).T  # eps (2, 2), ideal row-major
                E_x = E_x + err_m @ a
                Wz = Wz + ca.dot(z2, ca.reshape(tilde, 2, 2).T @ a)
                # vec(z2 a^T) row-major; Wtilde_j . vec(z2 a^T) = z2^T Wtilde_j(2x2) a
                za = _col(ca.reshape((z2 @ a.T).T, 4, 1))
                cross = ca.dot(th, Wt_mat @ za)
            Wdot = Wdot + ca.dot(Wt, time_derivative(fs, W)) / Gam
            sig_k = -dl * ca.sum1(ca.sum2(Wt_mat * W_mat))
            sigma = sigma + sig_k
            law = law - cross + sig_k
            e[f"nu_{k}"] = 0.5 * dl * ca.dot(Ws, Ws)
            e[f"Wstar_sq_{k}"] = ca.dot(Ws, Ws)
            e[f"V_W_{k}"] = ca.dot(Wt, Wt) / (2 * Gam)
            e[f"theta_{k}"] = th
            e[f"true_{k}"] = _col(true_terms[k].T) if a is not None else _col(true_terms[k])  # row-major
    e["T_E"] = -ca.dot(z2, E_x)
    e["T_Wz"] = Wz
    e["T_Wdot"] = Wdot
    e["T_sigma"] = sigma
    e["T_law"] = law
    V = V_blf + V_z2 + V_W
    e.update(V=V, V_blf=V_blf, V_z2=V_z2, V_W=V_W)
    e["Vdot"] = time_derivative(fs, V)
    e["Vdot_blf"] = time_derivative(fs, V_blf)
    e["Vdot_z2"] = time_derivative(fs, V_z2)
    e["Vdot_W"] = time_derivative(fs, V_W) if mode == "bfnn" else zero
    lo, hi = _eig2(Dx)
    e["lam_min_Dx"], e["lam_max_Dx"] = lo, hi
    e["lam_min_Kp"] = _eig2(0.5 * (Kp + Kp.T))[0]
    e["E_x"] = E_x
    e["Kr_diag"] = Krd
    e["z1"], e["z2"], e["q"], e["qdot"], e["alpha1"] = z1, z2, q, qd, alpha1
    e["half_z1_sq"] = 0.5 * ca.dot(z1, z1)
    # size of the rounding in z2^T D_x z2dot: |z2| times the forces that cancel in D_x z2dot
    forces = (ca.norm_1(Gx) + ca.norm_1(Dx @ alpha1dot) + ca.norm_1(Cx @ alpha1) + ca.norm_1(Krd)
              + ca.norm_1(rho) + ca.norm_1(Kp @ z2))
    e["T_scale"] = ca.norm_1(z2) * forces
    return LyapunovModel(diagram, fs, mode, sign, w_star, e, consts)
