"""Static nonlinearities: Saturation, DeadZone, Quantizer, Abs, Sign, CoulombViscousFriction, Clamp.

All are element-wise, symbolic-capable and have direct feedthrough. Without ``shape`` and with
scalar arguments they take their shape from their wiring at ``build()`` (:mod:`blocks.shapes`).
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..checks import nonnegative, ordered, positive
from ..errors import DeclarationError
from ._common import clip, declare_shaped, element_indices, floor, limit_parameters, pick, shape_is_open
from .feedthrough import FeedthroughBlock, Param

__all__ = ["DeadZoneDynamic", "Saturation", "DeadZone", "Quantizer", "Abs", "Sign", "CoulombViscousFriction", "Clamp"]


class Saturation(Block):
    """Element-wise clipping ``y = min(max(u, lower), upper)``.

    For every element ``i`` and every finite limit the block declares a non-terminal
    witness event, ``upper[i]`` with guard ``u[i] - upper[i]`` and ``lower[i]`` with guard
    ``u[i] - lower[i]`` (both directions, no reset; a scalar block names them ``upper``
    and ``lower``; an exported FMU names their indicators ``upper_guard``, ``lower_guard``).

    At its switches (the corners where ``y`` stops or starts following ``u``): adaptive and
    stiff solvers stop at each located crossing of a corner and restart there, so no step
    integrates across the kink; fixed-step solvers evaluate the clipping at every stage and
    step across the corner (its time is recorded from the located crossing).

    Parameters
    ----------
    lower, upper : array_like or None, default None
        Limits (unit of ``u``), broadcast to ``shape``; ``None`` means no limit on that
        side (one-sided saturation). ``lower <= upper`` element-wise. Declared as
        parameters ``lower`` and ``upper``.
    shape, name
        Shape of ``u`` and ``y``; default: the broadcast shape of the limits, or for scalar
        limits the shape of what the block is wired to (resolved at ``build()``); and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough from ``u``; Sample time: continuous
    (its corner events).
    """

    def __init__(self, lower: Any = None, upper: Any = None, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        limits = limit_parameters(lower, upper)
        if not limits:
            raise DeclarationError(f"Saturation '{self.name}': lower and upper are both None; give at least one "
                                   "limit (or leave the block out)", block=self.name, parameter="lower")
        shp = declare_shaped(self, shape, limits)
        self._has_lower, self._has_upper = "lower" in limits, "upper" in limits
        self._scalar = shp == ()
        self.declare_output("y", shp, self.calc_y)
        for label, idx in element_indices(shp):
            for side in limits:
                self.declare_event(f"{side}{label}", partial(self._guard, side, idx), direction=0)
        if shape_is_open(shape, limits):
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, p, y = ctx.xp, ctx.p, ctx.u["u"]
        if self._scalar and not xp.symbolic:
            # builtin max/min on floats are ~10x cheaper than the numpy ufuncs (and keep NaN: max(nan, a) is nan)
            if self._has_lower:
                y = max(y, p["lower"])
            if self._has_upper:
                y = min(y, p["upper"])
            return y
        return clip(xp, y, p, self._has_lower, self._has_upper)

    def _guard(self, side: str, index: Any, ctx: LocalContext) -> Any:
        return pick(ctx.u["u"], index) - pick(ctx.p[side], index)


class DeadZone(FeedthroughBlock):
    """A dead band: ``y = 0`` on ``[lower, upper]``, ``y = u - upper`` above it, ``y = u - lower`` below.

    Equation (element-wise): ``y = u - min(max(u, lower), upper)`` (Simulink's Dead Zone).

    At its switches (the edges of the band) it declares no events: every solver evaluates it
    at every stage and steps across an edge (continuous output, a kink in ``y``).

    Parameters
    ----------
    lower, upper : array_like, default -1.0, 1.0
        Edges of the dead band (unit of ``u``), ``lower <= upper``.
    shape, name
        Shape of ``u`` and ``y``; default: the broadcast shape of the edges, or for scalar
        edges the shape of what the block is wired to (resolved at ``build()``); and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough. Sample time: inherited
    (memoryless).
    """

    def __init__(self, lower: Any = -1.0, upper: Any = 1.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "lower": Param(lower, "lower edge"), "upper": Param(upper, "upper edge", ordered("lower", "upper"))})

    def calc(self, ctx: LocalContext) -> Any:
        xp, u, p = ctx.xp, ctx.u["u"], ctx.p
        return u - xp.minimum(xp.maximum(u, p["lower"]), p["upper"])


class Quantizer(FeedthroughBlock):
    """Round to a multiple of ``interval``: ``y = interval * floor(u / interval + 1/2)``.

    Half-way values round up (``0.5 interval -> interval``, ``-0.5 interval -> 0``).

    Parameters
    ----------
    interval : array_like, default 1.0
        Quantization step (unit of ``u``), > 0.
    shape, name
        Shape of ``u`` and ``y``; default from ``interval``, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, interval: Any = 1.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={"interval": Param(interval, "step", positive)})

    def calc(self, ctx: LocalContext) -> Any:
        q = ctx.p["interval"]
        return q * floor(ctx.xp, ctx.u["u"] / q + 0.5)


class Abs(FeedthroughBlock):
    """Absolute value ``y = |u|`` element-wise; ports, shape and sample time as :class:`~blocks.library.feedthrough.FeedthroughBlock`.

    Parameters
    ----------
    shape, name
        As for :class:`~blocks.library.feedthrough.FeedthroughBlock` (shape from the wiring when not given).
    """

    def calc(self, ctx: LocalContext) -> Any:
        return ctx.xp.abs(ctx.u["u"])


class Sign(FeedthroughBlock):
    """Sign ``y = sign(u)`` element-wise, -1, 0 or +1; ports, shape and sample time as :class:`~blocks.library.feedthrough.FeedthroughBlock`.

    ``sign(0) = 0``, as numpy's and CasADi's; the output jumps at 0 (``linearize`` gives slope 0 off it).

    Parameters
    ----------
    shape, name
        As for :class:`~blocks.library.feedthrough.FeedthroughBlock`.
    """

    def calc(self, ctx: LocalContext) -> Any:
        return ctx.xp.sign(ctx.u["u"])


class CoulombViscousFriction(FeedthroughBlock):
    """Friction force of a velocity: ``y = coulomb * sign(u) + viscous * u``.

    Parameters
    ----------
    coulomb : array_like, default 1.0
        Coulomb (dry) friction level [N or N m], >= 0.
    viscous : array_like, default 0.0
        Viscous coefficient [N s/m or N m s/rad], >= 0.
    shape, name
        As for :class:`~blocks.library.feedthrough.FeedthroughBlock`: ``u`` (a velocity) and ``y`` (a force) of ``shape``.
    """

    def __init__(self, coulomb: Any = 1.0, viscous: Any = 0.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "coulomb": Param(coulomb, "dry friction level", nonnegative),
            "viscous": Param(viscous, "viscous coefficient", nonnegative)})

    def calc(self, ctx: LocalContext) -> Any:
        u, p = ctx.u["u"], ctx.p
        return p["coulomb"] * ctx.xp.sign(u) + p["viscous"] * u


class Clamp(FeedthroughBlock):
    """Clipping between limits that are signals: ``y = min(max(u, lower), upper)``.

    :class:`Saturation` has fixed (parameter) limits; here they are inputs ``lower`` and
    ``upper`` of the shape of ``u``. With ``lower > upper`` the result is ``upper`` (the ``min``
    is applied last).

    Parameters
    ----------
    shape, name
        As for :class:`~blocks.library.feedthrough.FeedthroughBlock`.
    """

    inputs = ("u", "lower", "upper")

    def calc(self, ctx: LocalContext) -> Any:
        xp, u = ctx.xp, ctx.u
        return xp.minimum(xp.maximum(u["u"], u["lower"]), u["upper"])


class DeadZoneDynamic(Clamp):
    """A dead band whose edges are signals (Simulink's Dead Zone Dynamic): ``y = u - min(max(u, lower), upper)``.

    :class:`DeadZone` with the edges as inputs ``lower`` and ``upper`` of the shape of ``u`` (``y = 0``
    between them, ``u - upper`` above, ``u - lower`` below).

    Parameters
    ----------
    shape, name
        As for :class:`Clamp`.
    """

    def calc(self, ctx: LocalContext) -> Any:
        return ctx.u["u"] - super().calc(ctx)
