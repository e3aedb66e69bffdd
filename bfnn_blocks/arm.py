"""The planar two-link arm of Table I as a block (plant of eq. (1))."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from blocks import Block, LocalContext, finite, nonnegative, positive
from blocks.errors import ParameterError

from . import matrix2x2 as m2
from . import arm_model
from .arm_model import TABLE_I


__all__ = ["TwoLinkArm", "PAPER_Q0"]

PAPER_Q0 = (0.58 * math.pi, -0.58 * math.pi)
"""Initial joint angles of Section IV [rad]."""


class TwoLinkArm(Block):
    r"""Two-link arm in a vertical plane, driven in Cartesian or joint space.

    State ``[q1, q2, qdot1, qdot2]`` (4,) [rad, rad/s]. Joint-space dynamics
    ``D qddot + C qdot + G = tau`` (see :mod:`bfnn_blocks.arm_model`). With
    ``input="cartesian"`` (default) the joint torque is
    ``tau = J^T (tau_x - f_e)``, which is eq. (1)
    ``D_x xddot + C_x xdot + G_x = tau_x - tau_e`` mapped to joint space; with
    ``input="joint"`` it is ``tau = tau_q - J^T f_e``.

    Parameters
    ----------
    m1, m2 : float
        Link masses [kg] (Table I: 10).
    l1, l2 : float
        Link lengths [m] (1); the centre of mass is at ``l/2``.
    I1, I2 : float
        Link inertias about their centres of mass [kg m^2] (0.83).
    g : float
        Gravity acceleration along -y [m/s^2] (9.8).
    q0 : (2,) array_like
        Initial joint angles [rad] (Section IV: ``[0.58 pi, -0.58 pi]``).
    qdot0 : (2,) array_like
        Initial joint velocities [rad/s] (0).
    input : {"cartesian", "joint"}
        Which force enters: ``tau_x`` (Cartesian force [N], input port
        ``tau_x``) or the joint torque [N m] (input port ``tau_q``).
    name : str, optional
        Block name.

    Ports
    -----
    inputs: ``tau_x`` (2,) [N] or ``tau_q`` (2,) [N m]; ``f_e`` (2,) [N] the
    contact force the environment receives (default 0: free space).
    outputs (no feedthrough): ``q`` (2,) [rad], ``qdot`` (2,) [rad/s],
    ``x`` (2,) [m], ``xdot`` (2,) [m/s].
    """

    def __init__(self, *, m1: float = TABLE_I["m1"], m2: float = TABLE_I["m2"], l1: float = TABLE_I["l1"],
                 l2: float = TABLE_I["l2"], I1: float = TABLE_I["I1"], I2: float = TABLE_I["I2"],
                 g: float = TABLE_I["g"], q0: Sequence[float] = PAPER_Q0, qdot0: Sequence[float] = (0.0, 0.0),
                 input: str = "cartesian", name: str | None = None) -> None:
        super().__init__(name)
        if input not in ("cartesian", "joint"):
            raise ParameterError(f"block '{self.name}': input must be 'cartesian' or 'joint', got {input!r}",
                                 block=self.name, parameter="input")
        self.input_kind = input
        for pname, value, check, doc in (
                ("m1", m1, positive, "mass of link 1 [kg]"), ("m2", m2, positive, "mass of link 2 [kg]"),
                ("l1", l1, positive, "length of link 1 [m]"), ("l2", l2, positive, "length of link 2 [m]"),
                ("I1", I1, positive, "inertia of link 1 about its centre of mass [kg m^2]"),
                ("I2", I2, positive, "inertia of link 2 about its centre of mass [kg m^2]"),
                ("g", g, nonnegative, "gravity acceleration along -y [m/s^2]")):
            self.declare_parameter(pname, value, check=check, doc=doc)
        self.declare_parameter("q0", q0, shape=(2,), check=finite, doc="initial joint angles [rad]")
        self.declare_parameter("qdot0", qdot0, shape=(2,), check=finite, doc="initial joint velocities [rad/s]")
        self.declare_state(4, initial=self._initial_state)
        self._force_port = "tau_x" if input == "cartesian" else "tau_q"
        self.declare_input(self._force_port, 2)
        self.declare_input("f_e", 2, default=np.zeros(2))
        # the model terms (trigonometry, D, C, G, J, x, xdot) shared by the outputs and the derivatives
        self.declare_cache("terms", self.model_terms)
        self.declare_output("q", 2, self.calc_q, feedthrough=())
        self.declare_output("qdot", 2, self.calc_qdot, feedthrough=())
        self.declare_output("x", 2, self.calc_x, feedthrough=())
        self.declare_output("xdot", 2, self.calc_xdot, feedthrough=())
        self.check_parameters({k: s.default for k, s in self.parameters.items()})

    @staticmethod
    def _initial_state(p: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([p["q0"], p["qdot0"]])

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """A Cartesian-driven arm must not start at a kinematic singularity (det J = l1 l2 sin q2).

        Parameters
        ----------
        p : dict of str to ndarray
            The arm's parameter values by name; ``q0`` (2,) [rad] is the one checked.

        Raises
        ------
        ParameterError
            naming ``q0`` when ``|sin q0[1]| < 1e-6`` and the arm takes Cartesian forces.
        """
        if self.input_kind == "cartesian" and abs(math.sin(float(p["q0"][1]))) < 1e-6:
            raise ParameterError(
                f"block '{self.name}': parameter 'q0' puts the arm at a kinematic singularity "
                f"(q2 = {float(p['q0'][1]):.6g} rad, det J = 0); choose q0[1] away from 0 and pi",
                block=self.name, parameter="q0")

    @staticmethod
    def model_terms(ctx: LocalContext) -> tuple[arm_model.ArmTerms, tuple]:
        """Cache ``terms``: ``(ArmTerms at the state, the state as a 4-tuple of scalars)``."""
        x = ctx.x
        s = (x[0], x[1], x[2], x[3]) if ctx.xp.symbolic else tuple(x.tolist())
        return arm_model.arm_terms(ctx.xp, s[0:2], s[2:4], ctx.p, scalars=True), s

    def _terms(self, ctx: LocalContext) -> tuple[arm_model.ArmTerms, tuple]:
        # a direct call outside an engine evaluation has no cache: compute, never store
        return ctx.cache.get("terms") or self.model_terms(ctx)

    def calc_q(self, ctx: LocalContext) -> Any:
        return ctx.x[0:2]

    def calc_qdot(self, ctx: LocalContext) -> Any:
        return ctx.x[2:4]

    def calc_x(self, ctx: LocalContext) -> Any:
        """Forward kinematics ``[l1 cos q1 + l2 cos(q1+q2), l1 sin q1 + l2 sin(q1+q2)]``."""
        return m2.to_vec(ctx.xp, self._terms(ctx)[0].x)

    def calc_xdot(self, ctx: LocalContext) -> Any:
        """``xdot = J qdot``."""
        return m2.to_vec(ctx.xp, self._terms(ctx)[0].xdot)

    def derivatives(self, ctx: LocalContext) -> Any:
        """``[qdot, D^-1 (tau - C qdot - G)]`` with ``tau = J^T (tau_x - f_e)`` or ``tau_q - J^T f_e``.

        Written out on scalars (the arithmetic of :func:`arm_model.solve_dynamics`
        and :func:`matrix2x2.mtv`): it runs four times per RK4 step.
        """
        xp = ctx.xp
        t, s = self._terms(ctx)
        f0, f1 = m2.vec(xp, ctx.u["f_e"])
        j = t.J
        if self.input_kind == "cartesian":
            u0, u1 = m2.vec(xp, ctx.u["tau_x"])
            e0, e1 = u0 - f0, u1 - f1
            tau0, tau1 = j[0] * e0 + j[2] * e1, j[1] * e0 + j[3] * e1
        else:
            u0, u1 = m2.vec(xp, ctx.u["tau_q"])
            tau0, tau1 = u0 - (j[0] * f0 + j[2] * f1), u1 - (j[1] * f0 + j[3] * f1)
        w0, w1 = s[2], s[3]
        c, g, d = t.C, t.G, t.D
        r0 = (tau0 - (c[0] * w0 + c[1] * w1)) - g[0]
        r1 = (tau1 - (c[2] * w0 + c[3] * w1)) - g[1]
        det = d[0] * d[3] - d[1] * d[2]
        i0, i1, i2, i3 = d[3] / det, -d[1] / det, -d[2] / det, d[0] / det
        return xp.stack([w0, w1, i0 * r0 + i1 * r1, i2 * r0 + i3 * r1])
