"""Sampled blocks: ZeroOrderHold.

The discrete-time :class:`~blocks.library.StateSpace` (and ``TransferFunction``) built
from a system with ``dt > 0`` lives in :mod:`blocks.library.linear`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import ParameterError, plain
from ._common import broadcast_values, reject_unknown

__all__ = ["ZeroOrderHold"]


class ZeroOrderHold(Block):
    """Sample ``u`` every ``period`` seconds and hold it: ``y(t) = u(t_k)`` for ``t_k <= t < t_{k+1}``.

    The samples are at ``t_k = offset + k * period``, the first at ``t = offset`` (default
    ``t = 0``). The held value is the block's discrete state, so ``y`` has no direct
    feedthrough from ``u`` (a ZOH breaks algebraic loops). Before the first sample
    (``t < offset``) the output is ``initial``.

    Parameters
    ----------
    period : float
        Sample period [s], > 0.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: the shape of ``initial`` (scalar).
    offset : float, default 0.0
        Time of the first sample [s], >= 0.
    initial : array_like, default 0.0
        Output before the first sample; declared as parameter ``initial``.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``shape``
    y : output, ``shape``; no direct feedthrough
    """

    def __init__(self, period: float, shape: Any = None, offset: float = 0.0, *, initial: Any = 0.0,
                 name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        self.period = _time(self, "period", period, strict=True)
        self.offset = _time(self, "offset", offset, strict=False)
        shp, vals = broadcast_values(self, {"initial": initial}, shape)
        self.declare_parameter("initial", vals["initial"], doc="output before the first sample")
        self.declare_input("u", shp)
        self.declare_discrete_state(shp, initial=_held_initial)
        self.declare_periodic_update(self.period, self.update, offset=self.offset)
        self.declare_output("y", shp, self.calc_y, feedthrough=())

    def update(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        # a fresh array: the simulator may reuse the input buffer after the update
        return u if ctx.xp.symbolic else np.array(u, dtype=float)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.z


def _held_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    return p["initial"]


def _time(block: Block, what: str, value: Any, strict: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{type(block).__name__} '{block.name}': {what} must be a number of seconds, "
                             f"got {value!r}", block=block.name, parameter=what) from None
    if not np.isfinite(v) or v < 0 or (strict and v == 0):
        raise ParameterError(f"{type(block).__name__} '{block.name}': {what} must be "
                             f"{'> 0' if strict else '>= 0'} and finite [s], got {plain(value)}",
                             block=block.name, parameter=what)
    return v
