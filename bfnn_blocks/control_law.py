r"""The adaptive impedance control law (21)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from blocks import Block, LocalContext, nonnegative, positive, positive_definite, reject_unknown
from blocks.errors import ParameterError

from . import matrix2x2 as m2
from . import arm_model
from .backend_arrays import scalar_ns
from .arm_model import TABLE_I
from .checks import diagonal_positive

__all__ = ["ControlLaw"]


class ControlLaw(Block):
    r"""Cartesian control force (21).

    ``tau_x = -rho + D_hat alpha1dot + C_hat alpha1 + G_hat - Kp z2 - Kr sgn(z2) + tau_e``

    Parameters
    ----------
    Kp : (2, 2) array_like
        Symmetric positive-definite feedback gain [N s/m] (paper: diag(80, 80)).
    Kr : (2, 2) array_like
        Diagonal positive robust gain [N] (paper: diag(20, 20)); diagonal so
        that ``z2^T Kr sgn(z2) >= 0`` as the proof of (25)-(27) needs.
    eps : float
        Boundary-layer width [m/s] of ``sign="tanh"`` (default 0.01).
    sign : {"sgn", "tanh"}
        ``"sgn"``: the literal ``sgn(z2)`` of (21) (0 at 0); ``"tanh"``: ``tanh(z2/eps)``.
    model : {"bfnn", "true"}
        ``"bfnn"``: the estimates ``D_hat, C_hat, G_hat`` are inputs (from the
        estimators); ``"true"``: the exact ``D_x, C_x, G_x`` of eqs. (2)-(4)
        are computed from inputs ``q, qdot`` with the link parameters
        ``m1 .. g`` (parameters of this block, Table I defaults).
    name : str, optional
    **link : float
        ``m1, m2, l1, l2, I1, I2, g`` of the model used with ``model="true"``
        (see :class:`~bfnn_blocks.arm.TwoLinkArm`); any other keyword is a
        :class:`~blocks.errors.DeclarationError`.

    Ports
    -----
    inputs ``rho`` [m], ``z2`` [m/s], ``alpha1`` [m/s], ``alpha1dot`` [m/s^2],
    ``tau_e`` [N] (the measured contact force), each (2,); with ``model="bfnn"``
    ``D_hat`` (2, 2), ``C_hat`` (2, 2), ``G_hat`` (2,); with ``model="true"``
    ``q``, ``qdot`` (2,). Output ``tau_x`` (2,) [N], direct feedthrough.
    """

    def __init__(self, *, Kp: Any = np.diag([80.0, 80.0]), Kr: Any = np.diag([20.0, 20.0]), eps: float = 0.01,
                 sign: str = "sgn", model: str = "bfnn", name: str | None = None, **link: float) -> None:
        super().__init__(name)
        if sign not in ("sgn", "tanh"):
            raise ParameterError(f"block '{self.name}': sign must be 'sgn' or 'tanh', got {sign!r}",
                                 block=self.name, parameter="sign")
        if model not in ("bfnn", "true"):
            raise ParameterError(f"block '{self.name}': model must be 'bfnn' or 'true', got {model!r}",
                                 block=self.name, parameter="model")
        reject_unknown(self, {k: v for k, v in link.items() if k not in TABLE_I})
        if link and model != "true":
            bad = sorted(link)[0]
            raise ParameterError(f"block '{self.name}': '{bad}' is a link parameter, used only with model='true'",
                                 block=self.name, parameter=bad)
        self.sign = sign
        self.model = model
        self.declare_parameter("Kp", Kp, shape=(2, 2), check=positive_definite, doc="feedback gain [N s/m]")
        self.declare_parameter("Kr", Kr, shape=(2, 2), check=diagonal_positive, doc="robust gain [N]")
        self.declare_parameter("eps", eps, check=positive, doc="tanh boundary layer [m/s]")
        for port in ("rho", "z2", "alpha1", "alpha1dot", "tau_e"):
            self.declare_input(port, 2)
        if model == "bfnn":
            self.declare_input("D_hat", (2, 2))
            self.declare_input("C_hat", (2, 2))
            self.declare_input("G_hat", 2)
        else:
            for pname, default in TABLE_I.items():
                check = nonnegative if pname == "g" else positive
                self.declare_parameter(pname, link.get(pname, default), check=check)
            self.declare_input("q", 2)
            self.declare_input("qdot", 2)
        self.declare_output("tau_x", 2, self.calc_tau_x)

    def switching(self, ctx: LocalContext) -> tuple:
        """``sgn(z2)`` or ``tanh(z2/eps)`` (a 2-tuple)."""
        S = scalar_ns(ctx.xp)
        z2 = m2.vec(ctx.xp, ctx.u["z2"])
        if self.sign == "sgn":
            return (S.sign(z2[0]), S.sign(z2[1]))
        eps = ctx.p["eps"]
        return (S.tanh(z2[0] / eps), S.tanh(z2[1] / eps))

    def model_terms(self, ctx: LocalContext) -> tuple[tuple, tuple, tuple]:
        """``(D, C, G)`` as tuples: the estimates, or the exact (2)-(4) with ``model="true"``."""
        xp = ctx.xp
        if self.model == "bfnn":
            return m2.mat(xp, ctx.u["D_hat"]), m2.mat(xp, ctx.u["C_hat"]), m2.vec(xp, ctx.u["G_hat"])
        return arm_model.cartesian_terms(arm_model.arm_terms(xp, ctx.u["q"], ctx.u["qdot"], ctx.p))

    def calc_tau_x(self, ctx: LocalContext) -> Any:
        xp, u, p = ctx.xp, ctx.u, ctx.p
        if not xp.symbolic and self.model == "bfnn":
            try:
                return self._tau_x_numeric(u, p)
            except AttributeError:  # inputs given as lists or tuples (a direct call): the general path
                pass
        d, c, g = self.model_terms(ctx)
        z2 = m2.vec(xp, u["z2"])
        ff = m2.vadd(m2.vadd(m2.mv(d, m2.vec(xp, u["alpha1dot"])), m2.mv(c, m2.vec(xp, u["alpha1"]))), g)
        fb = m2.vadd(m2.mv(m2.mat(xp, p["Kp"]), z2), m2.mv(m2.mat(xp, p["Kr"]), self.switching(ctx)))
        tau = m2.vadd(m2.vsub(m2.vsub(ff, m2.vec(xp, u["rho"])), fb), m2.vec(xp, u["tau_e"]))
        return m2.to_vec(xp, tau)

    def _tau_x_numeric(self, u: dict, p: dict) -> np.ndarray:
        """(21) on floats in the BFNN mode, for numpy array inputs.

        The arithmetic of the general path term by term (identical values)
        without the tuple helpers: this runs four times per RK4 step.
        """
        d0, d1, d2, d3 = u["D_hat"].ravel().tolist()
        c0, c1, c2, c3 = u["C_hat"].ravel().tolist()
        g0, g1 = u["G_hat"].tolist()
        a0, a1 = u["alpha1dot"].tolist()
        b0, b1 = u["alpha1"].tolist()
        z0, z1 = u["z2"].tolist()
        r0, r1 = u["rho"].tolist()
        e0, e1 = u["tau_e"].tolist()
        k0, k1, k2, k3 = p["Kp"].ravel().tolist()
        s0, s1, s2, s3 = p["Kr"].ravel().tolist()
        if self.sign == "sgn":
            w0 = 1.0 if z0 > 0 else (-1.0 if z0 < 0 else 0.0)
            w1 = 1.0 if z1 > 0 else (-1.0 if z1 < 0 else 0.0)
        else:
            eps = p["eps"]
            w0, w1 = math.tanh(z0 / eps), math.tanh(z1 / eps)
        f0 = (d0 * a0 + d1 * a1) + (c0 * b0 + c1 * b1) + g0
        f1 = (d2 * a0 + d3 * a1) + (c2 * b0 + c3 * b1) + g1
        h0 = (k0 * z0 + k1 * z1) + (s0 * w0 + s1 * w1)
        h1 = (k2 * z0 + k3 * z1) + (s2 * w0 + s3 * w1)
        return np.array([((f0 - r0) - h0) + e0, ((f1 - r1) - h1) + e1])
