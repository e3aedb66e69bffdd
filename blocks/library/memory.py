"""Nonlinearities with memory, refreshed at a period: RateLimiter, Backlash, Relay (hysteresis).

Each keeps the value it needs to remember (the last output, the relay's on/off state) in
its discrete state, refreshed by a periodic update every ``period`` seconds (the first at
``t = 0``). Between refreshes the output is computed at every evaluation from that memory
and the present input, so it is continuous in time like Simulink's continuous versions
and exact under the conditions stated per block; no reset maps are involved, so the
blocks run on the interpreted, fused and batch paths alike. Sample time: continuous
outputs with a periodic update (a hybrid block).
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..checks import negative, nonnegative, ordered, positive
from ._common import declare_shaped, element_indices, pick, scalar, shape_is_open
from .feedthrough import Param

__all__ = ["RateLimiter", "RateLimiterDynamic", "Backlash", "Relay"]


# initial states as module-level functions (not lambdas): the blocks pickle
def _rate_limiter_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([[0.0], np.ravel(p["initial"])])


def _backlash_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    return np.ravel(p["initial"])


def _size(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape)) if shape else 1


def _flat(xp: Any, v: Any, shape: tuple[int, ...]) -> Any:
    if xp.symbolic:
        return v if len(shape) < 2 else xp.reshape(v, (_size(shape),))
    return np.reshape(np.asarray(v, dtype=float), (_size(shape),))


def _unflat(xp: Any, v: Any, shape: tuple[int, ...]) -> Any:
    if len(shape) == 0:
        return v[0]
    if len(shape) == 1 or xp.symbolic and len(shape) == 1:
        return v
    return xp.reshape(v, shape)


class RateLimiter(Block):
    """Limit how fast the output moves: ``falling <= dy/dt <= rising``.

    With ``t_k`` the last refresh and ``y_k`` the output then,

        y(t) = y_k + min(max(u(t) - y_k, falling (t - t_k)), rising (t - t_k)),

    and ``y_{k+1} = y(t_{k+1})``. A step of the input becomes a ramp of slope ``rising``
    (or ``falling``) exactly, starting from the last refresh at or before the step (for a
    step at a refresh instant ``t_s``: ``y(t_s) = y_k + rising * period``, as Simulink's
    ``y(i) = y(i-1) + clip(u(i) - y(i-1), falling dt, rising dt)`` with ``dt = period``); an
    input that moves slower than the limits passes unchanged. The memory is refreshed
    every ``period`` seconds, so an input that turns faster than the limits within one
    period is limited relative to the last refresh (an error of at most one period of slope).

    Parameters
    ----------
    rising : array_like, default 1.0
        Largest rate [unit of u per s], > 0.
    falling : array_like, default -rising
        Smallest rate [unit of u per s], < 0.
    period : float, default 1e-3
        Refresh period of the memory [s]; use the solver step (or a multiple of it).
    initial : array_like, default 0.0
        Output at ``t = 0`` (the ramp starts from it).
    shape, name
        Shape of ``u`` and ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough; Sample time: continuous; the
    memory is refreshed every ``period``.
    """

    def __init__(self, rising: Any = 1.0, falling: Any = None, *, period: float = 1e-3, initial: Any = 0.0,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        falling = -np.asarray(rising, dtype=float) if falling is None else falling
        self._declare(period, shape, {"rising": Param(rising, "largest rate [1/s]", positive),
                                      "falling": Param(falling, "smallest rate [1/s]", negative),
                                      "initial": Param(initial, "output at t = 0")}, ("u",))

    def _declare(self, period: float, shape: Any, values: dict[str, Param], inputs: tuple[str, ...]) -> None:
        self.period = scalar(self, "period", period, positive)
        shp = self._shape = declare_shaped(self, shape, values, inputs)
        self.declare_discrete_state((1 + _size(shp),), initial=_rate_limiter_initial)
        self.declare_periodic_update(self.period, self.update)
        self.declare_output("y", shp, self.calc_y)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def _limits(self, ctx: LocalContext) -> tuple[Any, Any]:
        return ctx.p["falling"], ctx.p["rising"]

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, z = ctx.xp, ctx.z
        y_k = _unflat(xp, z[1:], self._shape)
        h = ctx.t - z[0]
        lo, up = self._limits(ctx)
        return y_k + xp.minimum(xp.maximum(ctx.u["u"] - y_k, lo * h), up * h)

    def update(self, ctx: LocalContext) -> Any:
        xp = ctx.xp
        return xp.concat([xp.stack([ctx.t]) if xp.symbolic else np.array([ctx.t]),
                          _flat(xp, self.calc_y(ctx), self._shape)])


class Backlash(Block):
    """Play between a driving and a driven part: ``y`` moves only when ``u`` pushes it.

    Equation (Simulink's Backlash): with ``y_k`` the output at the last refresh,

        y(t) = min(max(y_k, u(t) - width/2), u(t) + width/2),

    so ``y`` stays while ``|u - y| < width/2`` and follows ``u`` at distance ``width/2``
    once engaged. Exact for any input that does not reverse direction within one period;
    where it turns between two refreshes the held value is the extreme at a refresh, at
    most ``period^2 max|u''| / 8`` from the true extreme.

    Parameters
    ----------
    width : array_like, default 1.0
        Dead band width (unit of ``u``), >= 0.
    period : float, default 1e-3
        Refresh period of the memory [s].
    initial : array_like, default 0.0
        Output at ``t = 0``.
    shape, name
        Shape of ``u`` and ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough; Sample time: continuous; the
    memory is refreshed every ``period``.
    """

    def __init__(self, width: Any = 1.0, *, period: float = 1e-3, initial: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.period = scalar(self, "period", period, positive)
        values = {"width": Param(width, "dead band width", nonnegative), "initial": Param(initial, "output at t = 0")}
        shp = declare_shaped(self, shape, values)
        self._shape = shp
        self.declare_discrete_state((_size(shp),), initial=_backlash_initial)
        self.declare_periodic_update(self.period, self.update)
        self.declare_output("y", shp, self.calc_y)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u, half = ctx.xp, ctx.u["u"], 0.5 * ctx.p["width"]
        return xp.minimum(xp.maximum(_unflat(xp, ctx.z, self._shape), u - half), u + half)

    def update(self, ctx: LocalContext) -> Any:
        return _flat(ctx.xp, self.calc_y(ctx), self._shape)


class Relay(Block):
    """A relay with hysteresis: on above ``on_threshold``, off below ``off_threshold``.

    Equation: with ``s`` the state remembered at the last refresh (1 on, 0 off),

        on(t) = u(t) >= on_threshold  or  (s = 1 and u(t) > off_threshold),
        y = on_value if on(t) else off_value.

    The output switches at the exact instants the input crosses a threshold (witness
    events ``on`` and ``off`` let event-locating solvers stop there), provided the input
    does not travel from one threshold to the other within one refresh period. Between
    refreshes the memory is that of the last refresh, so in a feedback loop whose output
    drives the input back across the band (a thermostat) choose ``period`` well below the
    time the loop takes to cross the band: with a longer one the relay acts as a plain
    comparator near a threshold and chatters (an adaptive solver then crawls, a fixed-step
    one misses switchings).

    Parameters
    ----------
    on_threshold : float, default 0.5
        Switch-on level (unit of ``u``).
    off_threshold : float, default -0.5
        Switch-off level, <= ``on_threshold``.
    on_value, off_value : float, default 1.0, 0.0
        Output when on and off.
    period : float, default 1e-3
        Refresh period of the on/off memory [s].
    initially_on : bool, default False
        State at ``t = 0``.
    shape, name
        Shape of ``u`` and ``y`` (each element its own relay); default from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough; Sample time: continuous; the
    on/off memory is refreshed every ``period``.
    """

    def __init__(self, on_threshold: Any = 0.5, off_threshold: Any = -0.5, on_value: Any = 1.0,
                 off_value: Any = 0.0, *, period: float = 1e-3, initially_on: bool = False, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.period = scalar(self, "period", period, positive)
        values = {"on_threshold": Param(on_threshold, "switch-on level"),
                  "off_threshold": Param(off_threshold, "switch-off level", ordered("off_threshold", "on_threshold")),
                  "on_value": Param(on_value, "output when on"), "off_value": Param(off_value, "output when off")}
        shp = declare_shaped(self, shape, values)
        self._shape = shp
        on0 = 1.0 if initially_on else 0.0
        self.declare_discrete_state((_size(shp),), initial=on0)
        self.declare_periodic_update(self.period, self.update)
        self.declare_output("y", shp, self.calc_y)
        for label, idx in element_indices(shp):
            self.declare_event(f"on{label}", partial(self._guard, "on_threshold", idx), direction=1)
            self.declare_event(f"off{label}", partial(self._guard, "off_threshold", idx), direction=-1)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def _on(self, ctx: LocalContext) -> Any:
        xp, u, p = ctx.xp, ctx.u["u"], ctx.p
        s = _unflat(xp, ctx.z, self._shape)
        if not xp.symbolic and self._shape == ():
            return bool(u >= p["on_threshold"] or (s > 0.5 and u > p["off_threshold"]))
        above = xp.where(u >= p["on_threshold"], 1.0, 0.0)
        held = xp.where(u > p["off_threshold"], s, 0.0)
        return xp.maximum(above, held)

    def calc_y(self, ctx: LocalContext) -> Any:
        on, p = self._on(ctx), ctx.p
        if isinstance(on, bool):
            return p["on_value"] if on else p["off_value"]
        return p["off_value"] + (p["on_value"] - p["off_value"]) * on

    def update(self, ctx: LocalContext) -> Any:
        on = self._on(ctx)
        if isinstance(on, bool):
            return np.array([1.0 if on else 0.0])
        return _flat(ctx.xp, on, self._shape)

    def _guard(self, which: str, index: Any, ctx: LocalContext) -> Any:
        return pick(ctx.u["u"], index) - pick(ctx.p[which], index)


class RateLimiterDynamic(RateLimiter):
    """:class:`RateLimiter` with its limits as signals (Simulink's Rate Limiter Dynamic): ``lo <= dy/dt <= up``.

    ``y(t) = y_k + min(max(u(t) - y_k, lo(t) (t - t_k)), up(t) (t - t_k))`` with ``y_k`` the output
    at the last refresh ``t_k``; the memory is refreshed every ``period``. ``up`` should be >= 0 and
    ``lo`` <= 0 (otherwise the output is pushed away from ``u`` at that rate).

    Parameters
    ----------
    period : float, default 1e-3
        Refresh period of the memory [s].
    initial : array_like, default 0.0
        Output at ``t = 0``.
    shape, name
        Shape of ``u``, ``up``, ``lo`` and ``y``: ``shape``, that of ``initial``, or the wiring's; the
        block's name.

    Ports: ``u``, ``up`` (largest rate [1/s]), ``lo`` (smallest rate [1/s]) and ``y`` of ``shape``; direct
    feedthrough from all three. Sample time: continuous, the memory refreshed every ``period``.
    """

    def __init__(self, *, period: float = 1e-3, initial: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        Block.__init__(self, name)
        self._declare(period, shape, {"initial": Param(initial, "output at t = 0")}, ("u", "up", "lo"))

    def _limits(self, ctx: LocalContext) -> tuple[Any, Any]:
        return ctx.u["lo"], ctx.u["up"]
