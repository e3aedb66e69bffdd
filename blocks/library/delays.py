"""Time delays with a history buffer: TransportDelay (fixed) and VariableTransportDelay (an input).

The history is the block's discrete state: every ``period`` seconds (a periodic update,
the first at ``t = 0``) the present input is pushed into a shift register of past samples,
together with the time of that sample. The output is read from the register at every
evaluation, interpolated linearly between samples, so it is continuous in time; no input
reaches the output at the same instant (no direct feedthrough from ``u``), and a delay
breaks algebraic loops as in Simulink.

Exactness: when the delay is a multiple of ``period`` and the solver's fixed step is
``period`` (or a multiple of it), the output at every step is exactly the input one delay
earlier. Between samples (the inner stages of RK4, adaptive steps) it is the linear
interpolation of the two nearest samples: an error of at most ``period^2 / 8 max|u''|``
(a jump of the input is spread over one period). Before ``t = delay`` the output is
``initial`` (the history before ``t = 0``) and from ``t = delay`` on the delayed input, so
a jump at ``t = 0`` (a step reference, a controller's first output) arrives exactly.
``TransportDelay``'s ``t = delay`` is a known switch time (:meth:`~blocks.Block.declare_switch_times`):
every stage of the step ending there still sees ``initial``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import ParameterError
from ..checks import positive
from ._common import declare_shaped, scalar, shape_is_open
from .feedthrough import Param

__all__ = ["TransportDelay", "VariableTransportDelay"]

_TOL = 1e-9


def _size(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape)) if shape else 1


class _HistoryBuffer(Block):
    """Shared by the two delays: ``z = [t_last, u_newest, u_older, ...]`` (each sample flattened)."""

    def _declare_buffer(self, shp: tuple[int, ...], samples: int) -> None:
        self._shape, self._n, self._samples = shp, _size(shp), samples
        self.declare_discrete_state((1 + self._n * samples,), initial=self._initial_buffer)
        self.declare_periodic_update(self.period, self.update)

    def _initial_buffer(self, p: dict[str, np.ndarray]) -> np.ndarray:
        # a method, not a closure: the block pickles
        return np.concatenate([[-self.period], np.tile(np.ravel(p["initial"]), self._samples)])

    def _sample(self, ctx: LocalContext, k: int) -> Any:
        """Sample ``k`` back from the newest, in the port's shape."""
        n, shp = self._n, self._shape
        v = ctx.z[1 + k * n: 1 + (k + 1) * n]
        if shp == ():
            return v[0]
        return v if len(shp) == 1 else ctx.xp.reshape(v, shp)

    def update(self, ctx: LocalContext) -> Any:
        xp, z, n = ctx.xp, ctx.z, self._n
        u = ctx.u["u"]
        keep = z[1:1 + n * (self._samples - 1)]
        if xp.symbolic:
            flat = u if len(self._shape) < 2 else xp.reshape(u, (n,))
            return xp.concat([xp.stack([ctx.t]), flat, keep])
        return np.concatenate([[ctx.t], np.ravel(u), keep])


class TransportDelay(_HistoryBuffer):
    """``y(t) = u(t - delay)``, with ``y = initial`` for ``t < delay``.

    See the module notes for the buffer, its exactness on the fixed-step grid and the
    interpolation between samples.

    Parameters
    ----------
    delay : float
        Delay [s], >= ``period``. Structural (it sizes the buffer), not a parameter.
    period : float, optional
        Sample period of the history [s]; default ``min(1e-3, delay)`` (the default fixed
        step). Give the solver's step for an exact delay on its grid.
    initial : array_like, default 0.0
        Output before ``t = delay`` (the history before ``t = 0``); a declared parameter.
    shape, name
        Shape of ``u`` and ``y``; default from ``initial``, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; no direct feedthrough. Sample time: continuous output,
    history; sampled every ``period`` (a hybrid block).
    """

    def __init__(self, delay: float, *, period: float | None = None, initial: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.delay = scalar(self, "delay", delay, positive)
        self.period = min(1e-3, self.delay) if period is None else scalar(self, "period", period, positive)
        ratio = self.delay / self.period
        m = int(np.floor(ratio + _TOL))
        if m < 1:
            raise ParameterError(f"TransportDelay '{self.name}': delay ({self.delay} s) must be >= period "
                                 f"({self.period} s); give a smaller period", block=self.name, parameter="delay")
        frac = ratio - m
        self._m, self._f = m, (0.0 if abs(frac) < _TOL else frac)
        values = {"initial": Param(initial, "output before t = delay")}
        shp = declare_shaped(self, shape, values)
        self._declare_buffer(shp, m + 2)
        self.declare_output("y", shp, self.calc_y, feedthrough=())
        self.declare_switch_times(self.next_switch)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def next_switch(self, ctx: LocalContext) -> float:
        """``delay`` while it lies ahead of ``ctx.t`` [s]: where the output turns from ``initial`` to the history."""
        return self.delay if self.delay > ctx.t else np.inf

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, m, f = ctx.xp, self._m, self._f
        # the piece (initial or history) of the step's start: a jump of the input at t = 0 arrives at t = delay
        if not xp.symbolic and ctx.t_mode < self.delay - _TOL * self.period:
            return ctx.p["initial"]
        theta = (ctx.t - ctx.z[0]) / self.period
        newer, mid = self._sample(ctx, m - 1), self._sample(ctx, m)
        late = (theta - f) * newer + (1.0 + f - theta) * mid
        if f == 0.0:
            out = late
        else:
            early = (1.0 - f + theta) * mid + (f - theta) * self._sample(ctx, m + 1)
            if not xp.symbolic:
                return early if theta <= f else late
            out = xp.where(theta <= f, early, late)
        if not xp.symbolic:
            return out
        return xp.where(ctx.t_mode < self.delay - _TOL * self.period, ctx.p["initial"], out)


class VariableTransportDelay(_HistoryBuffer):
    """``y(t) = u(t - tau(t))`` with the delay ``tau`` an input, clipped to ``[period, max_delay]``.

    The buffer holds ``max_delay / period + 2`` samples; the output interpolates linearly
    between the two samples around ``t - tau`` (see the module notes). ``y`` depends on
    ``tau`` at the same instant but not on ``u`` (delays of at least one period).

    Parameters
    ----------
    max_delay : float
        Largest delay [s] the buffer holds, >= ``period``.
    period : float, default 1e-3
        Sample period of the history [s].
    initial : array_like, default 0.0
        History before ``t = 0``; a declared parameter.
    shape, name
        Shape of ``u`` and ``y``; default from ``initial``, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; tau : input, delay [s], scalar; y : output, ``shape``; direct feedthrough
    from ``tau`` only; Sample time: continuous; the history buffer is refreshed every ``period``.
    """

    def __init__(self, max_delay: float, *, period: float = 1e-3, initial: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.max_delay = scalar(self, "max_delay", max_delay, positive)
        self.period = scalar(self, "period", period, positive)
        if self.max_delay < self.period * (1 - _TOL):
            raise ParameterError(f"VariableTransportDelay '{self.name}': max_delay ({self.max_delay} s) must be >= "
                                 f"period ({self.period} s)", block=self.name, parameter="max_delay")
        self._kmax = int(np.ceil(self.max_delay / self.period - _TOL))
        values = {"initial": Param(initial, "history before t = 0")}
        shp = declare_shaped(self, shape, values)
        self.declare_input("tau", ())
        self._declare_buffer(shp, self._kmax + 2)
        self.declare_output("y", shp, self.calc_y, feedthrough=("tau",))
        if shape_is_open(shape, values):
            self.declare_inferred_shape(("u", "y"))

    def calc_y(self, ctx: LocalContext) -> Any:
        xp = ctx.xp
        tau = xp.minimum(xp.maximum(ctx.u["tau"], self.period), self.max_delay)
        # samples back from the newest (which was taken at z[0]); in [0, kmax + 1]
        j = (tau - (ctx.t - ctx.z[0])) / self.period
        j = xp.minimum(xp.maximum(j, 0.0), float(self._kmax + 1) - _TOL)
        if not xp.symbolic:
            if ctx.t - tau < -_TOL * self.period:
                return ctx.p["initial"]
            i0 = int(np.floor(j))
            w = j - i0
            return (1.0 - w) * self._sample(ctx, i0) + w * self._sample(ctx, i0 + 1)
        out = 0.0
        for k in range(self._kmax + 2):
            out = out + self._sample(ctx, k) * xp.maximum(0.0, 1.0 - xp.abs(j - k))
        return xp.where(ctx.t - tau < -_TOL * self.period, ctx.p["initial"], out)
