"""Static nonlinearities: Saturation."""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError, ParameterError
from ._common import broadcast_values, element_indices, pick, reject_unknown

__all__ = ["Saturation"]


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
        Shape of ``u`` and ``y``; default: the broadcast shape of the limits.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; direct feedthrough from ``u``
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

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """Refuse ``lower > upper`` in any element."""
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
