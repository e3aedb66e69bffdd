"""Desired end-effector trajectories: the circle of eq. (33) and a fixed set point."""

from __future__ import annotations

from typing import Any, Sequence

from blocks import Block, LocalContext, finite, nonnegative

from .backend_arrays import scalar_ns

__all__ = ["DesiredTrajectory", "FixedTarget"]


class DesiredTrajectory(Block):
    r"""Circle of eq. (33): ``x_d = [c_1 - r cos(omega t), c_2 + r sin(omega t)]``.

    Parameters
    ----------
    center : (2,) array_like
        Circle centre [m] (paper: [1, 1]).
    radius : float
        Radius r [m] (paper: 0.3).
    omega : float
        Angular rate [rad/s] (paper: 1).
    name : str, optional

    Ports
    -----
    outputs ``x_d`` [m], ``xdot_d`` [m/s], ``xddot_d`` [m/s^2], each (2,), functions of time only.
    """

    def __init__(self, *, center: Sequence[float] = (1.0, 1.0), radius: float = 0.3, omega: float = 1.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.declare_parameter("center", center, shape=(2,), check=finite, doc="circle centre [m]")
        self.declare_parameter("radius", radius, check=nonnegative, doc="circle radius [m]")
        self.declare_parameter("omega", omega, check=finite, doc="angular rate [rad/s]")
        self.declare_cache("phase", self.phase)   # cos and sin of omega t, shared by the three outputs
        self.declare_output("x_d", 2, self.calc_x_d, feedthrough=())
        self.declare_output("xdot_d", 2, self.calc_xdot_d, feedthrough=())
        self.declare_output("xddot_d", 2, self.calc_xddot_d, feedthrough=())

    @staticmethod
    def phase(ctx: LocalContext) -> tuple:
        """Cache ``phase``: ``(cos(omega t), sin(omega t))``."""
        S = scalar_ns(ctx.xp)
        wt = ctx.p["omega"] * ctx.t
        return S.cos(wt), S.sin(wt)

    def _phase(self, ctx: LocalContext) -> tuple:
        # a direct call outside an engine evaluation has no cache: compute, never store
        return ctx.cache.get("phase") or self.phase(ctx)

    def calc_x_d(self, ctx: LocalContext) -> Any:
        p = ctx.p
        c, s = self._phase(ctx)
        return ctx.xp.stack([p["center"][0] - p["radius"] * c, p["center"][1] + p["radius"] * s])

    def calc_xdot_d(self, ctx: LocalContext) -> Any:
        p = ctx.p
        c, s = self._phase(ctx)
        rw = p["radius"] * p["omega"]
        return ctx.xp.stack([rw * s, rw * c])

    def calc_xddot_d(self, ctx: LocalContext) -> Any:
        p = ctx.p
        c, s = self._phase(ctx)
        rw2 = p["radius"] * p["omega"] * p["omega"]
        return ctx.xp.stack([rw2 * c, -rw2 * s])


class FixedTarget(Block):
    """A constant desired position with zero velocity and acceleration (a set point).

    Parameters
    ----------
    point : (2,) array_like
        The set point [m].
    name : str, optional

    Ports
    -----
    outputs ``x_d`` (2,) [m], ``xdot_d`` (2,) [m/s] = 0, ``xddot_d`` (2,) [m/s^2] = 0.
    """

    def __init__(self, *, point: Sequence[float] = (1.0, 1.0), name: str | None = None) -> None:
        super().__init__(name)
        self.declare_parameter("point", point, shape=(2,), check=finite, doc="set point [m]")
        self.declare_output("x_d", 2, self.calc_x_d, feedthrough=())
        self.declare_output("xdot_d", 2, self.calc_zero, feedthrough=())
        self.declare_output("xddot_d", 2, self.calc_zero, feedthrough=())

    def calc_x_d(self, ctx: LocalContext) -> Any:
        return ctx.xp.stack([ctx.p["point"][0], ctx.p["point"][1]])

    def calc_zero(self, ctx: LocalContext) -> Any:
        return ctx.xp.zeros((2,))
