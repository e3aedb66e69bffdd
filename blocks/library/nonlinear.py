"""Static nonlinearities: Saturation, DeadZone, Quantizer, Abs, Sign, CoulombViscousFriction, Clamp.

All are element-wise, symbolic-capable and have direct feedthrough. Without ``shape`` and with
scalar arguments they take their shape from their wiring at ``build()`` (:mod:`blocks.shapes`).
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError, ParameterError
from ._common import (broadcast_values, element_indices, elementwise, finish_elementwise, floor, infer_later, pick,
                      reject_unknown)

__all__ = ["Saturation", "DeadZone", "Quantizer", "Abs", "Sign", "CoulombViscousFriction", "Clamp"]


class Saturation(Block):
    """Element-wise clipping ``y = min(max(u, lower), upper)``.

    For every element ``i`` and every finite limit the block declares a non-terminal
    witness event, ``upper[i]`` with guard ``u[i] - upper[i]`` and ``lower[i]`` with guard
    ``u[i] - lower[i]`` (both directions, no reset; a scalar block names them ``upper``
    and ``lower``). They let event-locating solvers stop exactly at the corners where
    ``y`` stops or starts following ``u``, instead of stepping across the kink.

    Parameters
    ----------
    lower, upper : array_like or None, default None
        Limits (unit of ``u``), broadcast to ``shape``; ``None`` means no limit on that
        side (one-sided saturation). ``lower <= upper`` element-wise. Declared as
        parameters ``lower`` and ``upper``.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: the broadcast shape of the limits, or for scalar
        limits the shape of what the block is wired to (resolved at ``build()``).
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough from ``u``
    Sample time: continuous (its corner events).
    """

    def __init__(self, lower: Any = None, upper: Any = None, *, shape: Any = None, name: str | None = None,
                 **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        limits = {k: v for k, v in (("lower", lower), ("upper", upper)) if v is not None}
        if not limits:
            raise DeclarationError(f"Saturation '{self.name}': lower and upper are both None; give at least one "
                                   "limit (or leave the block out)", block=self.name, parameter="lower")
        shp, vals = broadcast_values(self, limits, shape)
        for k, v in vals.items():
            self.declare_parameter(k, v, doc=f"{k} limit")
        self.check_parameters(vals)
        self._has_lower, self._has_upper = "lower" in vals, "upper" in vals
        self._scalar = shp == ()
        self.declare_input("u", shp)
        self.declare_output("y", shp, self.calc_y)
        for label, idx in element_indices(shp):
            for side in vals:
                self.declare_event(f"{side}{label}", partial(self._guard, side, idx), direction=0)
        infer_later(self, Saturation, shape is not None or any(np.ndim(v) for v in limits.values()),
                    {"lower": lower, "upper": upper})

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """Refuse ``lower > upper`` in any element.

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values: ``lower`` and/or ``upper``, of the port's shape (or scalars).

        Raises
        ------
        ParameterError
            naming ``lower`` and the first element where it exceeds ``upper``.
        """
        if "lower" in p and "upper" in p:
            lo, hi = np.asarray(p["lower"]), np.asarray(p["upper"])
            bad = np.argwhere(np.atleast_1d(lo > hi))
            if bad.size:
                at = tuple(int(i) for i in bad[0]) if lo.ndim else ()
                raise ParameterError(f"Saturation '{self.name}': lower must be <= upper, but lower{list(at) or ''} = "
                                     f"{np.atleast_1d(lo)[tuple(bad[0])]} > upper = {np.atleast_1d(hi)[tuple(bad[0])]}",
                                     block=self.name, parameter="lower")

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, p, y = ctx.xp, ctx.p, ctx.u["u"]
        if self._scalar and not xp.symbolic:
            # builtin max/min on floats are ~10x cheaper than the numpy ufuncs (and keep NaN: max(nan, a) is nan)
            if self._has_lower:
                y = max(y, p["lower"])
            if self._has_upper:
                y = min(y, p["upper"])
            return y
        if self._has_lower:
            y = xp.maximum(y, p["lower"])
        if self._has_upper:
            y = xp.minimum(y, p["upper"])
        return y

    def _guard(self, side: str, index: Any, ctx: LocalContext) -> Any:
        return pick(ctx.u["u"], index) - pick(ctx.p[side], index)


def _lower_le_upper(block: Block, p: dict[str, np.ndarray], lo: str = "lower", hi: str = "upper") -> None:
    if lo in p and hi in p and np.any(np.asarray(p[lo]) > np.asarray(p[hi])):
        raise ParameterError(f"{type(block).__name__} '{block.name}': {lo} must be <= {hi} element-wise, got "
                             f"{lo} = {p[lo]!r}, {hi} = {p[hi]!r}", block=block.name, parameter=lo)


class DeadZone(Block):
    """A dead band: ``y = 0`` on ``[lower, upper]``, ``y = u - upper`` above it, ``y = u - lower`` below.

    Equation (element-wise): ``y = u - min(max(u, lower), upper)`` (Simulink's Dead Zone).

    Parameters
    ----------
    lower, upper : array_like, default -1.0, 1.0
        Edges of the dead band (unit of ``u``), ``lower <= upper``.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: the broadcast shape of the edges, or for scalar
        edges the shape of what the block is wired to (resolved at ``build()``).
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough. Sample time: inherited (memoryless).
    """

    def __init__(self, lower: Any = -1.0, upper: Any = 1.0, *, shape: Any = None, name: str | None = None,
                 **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        _, vals = elementwise(self, DeadZone, shape, {"lower": lower, "upper": upper},
                              {"lower": lower, "upper": upper}, docs={"lower": "lower edge", "upper": "upper edge"})
        self.check_parameters(vals)
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """Refuse ``lower > upper``.

        Parameters
        ----------
        p : dict of str to ndarray
            Parameter values.
        """
        _lower_le_upper(self, p)

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u, p = ctx.xp, ctx.u["u"], ctx.p
        return u - xp.minimum(xp.maximum(u, p["lower"]), p["upper"])


class Quantizer(Block):
    """Round to a multiple of ``interval``: ``y = interval * floor(u / interval + 1/2)``.

    Half-way values round up (``0.5 interval -> interval``, ``-0.5 interval -> 0``).

    Parameters
    ----------
    interval : array_like, default 1.0
        Quantization step (unit of ``u``), > 0.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default from ``interval``, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, interval: Any = 1.0, *, shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        if np.any(np.asarray(interval, dtype=float) <= 0):
            raise ParameterError(f"Quantizer '{self.name}': interval must be > 0, got {interval!r}",
                                 block=self.name, parameter="interval")
        elementwise(self, Quantizer, shape, {"interval": interval}, {"interval": interval})
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def calc_y(self, ctx: LocalContext) -> Any:
        q = ctx.p["interval"]
        return q * floor(ctx.xp, ctx.u["u"] / q + 0.5)


class Abs(Block):
    """Absolute value ``y = |u|`` element-wise.

    Parameters
    ----------
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: from the wiring (a scalar if nothing fixes it).
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, *, shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        elementwise(self, Abs, shape, {}, {})
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.xp.abs(ctx.u["u"])


class Sign(Block):
    """Sign ``y = sign(u)`` element-wise: -1, 0 or +1.

    Parameters
    ----------
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, *, shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        elementwise(self, Sign, shape, {}, {})
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.xp.sign(ctx.u["u"])


class CoulombViscousFriction(Block):
    """Friction force of a velocity: ``y = coulomb * sign(u) + viscous * u``.

    Parameters
    ----------
    coulomb : array_like, default 1.0
        Coulomb (dry) friction level [N or N m], >= 0.
    viscous : array_like, default 0.0
        Viscous coefficient [N s/m or N m s/rad], >= 0.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default from the coefficients, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, velocity, ``shape``
    y : output, friction force, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, coulomb: Any = 1.0, viscous: Any = 0.0, *, shape: Any = None, name: str | None = None,
                 **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        for k, v in (("coulomb", coulomb), ("viscous", viscous)):
            if np.any(np.asarray(v, dtype=float) < 0):
                raise ParameterError(f"CoulombViscousFriction '{self.name}': {k} must be >= 0, got {v!r}",
                                     block=self.name, parameter=k)
        elementwise(self, CoulombViscousFriction, shape, {"coulomb": coulomb, "viscous": viscous},
                    {"coulomb": coulomb, "viscous": viscous})
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def calc_y(self, ctx: LocalContext) -> Any:
        u, p = ctx.u["u"], ctx.p
        return p["coulomb"] * ctx.xp.sign(u) + p["viscous"] * u


class Clamp(Block):
    """Clipping between limits that are signals: ``y = min(max(u, lower), upper)``.

    :class:`Saturation` has fixed (parameter) limits; here they are inputs. With
    ``lower > upper`` the result is ``upper`` (the ``min`` is applied last).

    Parameters
    ----------
    shape : int or tuple of int, optional
        Shape of ``u``, ``lower``, ``upper`` and ``y``; default: from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    u, lower, upper : inputs, ``shape``
    y : output, ``shape``; direct feedthrough from all three. Sample time: inherited.
    """

    def __init__(self, *, shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        elementwise(self, Clamp, shape, {}, {}, inputs=("u", "lower", "upper"))
        self.declare_output("y", self.input_ports["u"].shape, self.calc_y)
        finish_elementwise(self)

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u = ctx.xp, ctx.u
        return xp.minimum(xp.maximum(u["u"], u["lower"]), u["upper"])
