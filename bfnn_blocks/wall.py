"""The wall of Section IV: a unilateral spring along x (eq. (32))."""

from __future__ import annotations

from typing import Any

from blocks import Block, LocalContext, finite, nonnegative

from .backend_arrays import scalar_ns

__all__ = ["Wall"]


class Wall(Block):
    r"""Frictionless wall at ``x = x_w``: ``f = [k_w max(0, x_1 - x_w), 0]`` (eq. (32)).

    The paper writes eq. (32) without the ``max``; the force acts only while
    the end effector is beyond the wall (a wall cannot pull). The paper gives
    no stiffness; the default is 1000 N/m.

    Parameters
    ----------
    k_w : float
        Wall stiffness [N/m] (default 1000).
    x_w : float
        Wall position along x [m] (Section IV: 1.1).
    name : str, optional

    Ports
    -----
    input ``x`` (2,) [m] end-effector position; output ``f`` (2,) [N] the
    contact force ``f_e`` (``tau_e`` of eq. (1)) that the end effector presses
    on the wall, as a force sensor measures it; the wall pushes back with
    ``-f``, which the arm feels as the joint torque ``-J^T f``. Direct
    feedthrough from ``x``.

    Events
    ------
    ``contact``: non-terminal witness, guard ``x_1 - x_w``, both directions, so
    a variable-step solver places a step at the start and end of each contact.
    """

    def __init__(self, *, k_w: float = 1000.0, x_w: float = 1.1, name: str | None = None) -> None:
        super().__init__(name)
        self.declare_parameter("k_w", k_w, check=nonnegative, doc="wall stiffness [N/m]")
        self.declare_parameter("x_w", x_w, check=finite, doc="wall position along x [m]")
        self.declare_input("x", 2)
        self.declare_output("f", 2, self.calc_f, feedthrough=("x",))
        self.declare_event("contact", self.contact_guard, direction=0)

    def calc_f(self, ctx: LocalContext) -> Any:
        xp = ctx.xp
        pen = scalar_ns(xp).maximum(ctx.u["x"][0] - ctx.p["x_w"], 0.0)
        return xp.stack([ctx.p["k_w"] * pen, 0.0 * pen])

    def contact_guard(self, ctx: LocalContext) -> Any:
        return ctx.u["x"][0] - ctx.p["x_w"]
