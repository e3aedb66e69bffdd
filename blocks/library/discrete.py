"""Sampled blocks: ZeroOrderHold and UnitDelay.

Both are discrete blocks in the sense of :class:`blocks.SampleTime`: their outputs are
computed only at their hits ``t_k = offset + k * period`` and held in between. The
discrete-time :class:`~blocks.library.StateSpace` (and ``TransferFunction``,
``DiscreteStateSpace``, ``DiscreteTransferFunction``) built from a system with
``dt > 0`` lives in :mod:`blocks.library.linear`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext, SampleTime
from ..errors import ParameterError, plain
from ._common import broadcast_values

__all__ = ["ZeroOrderHold", "UnitDelay", "Memory"]


class ZeroOrderHold(Block):
    """Sample ``u`` every ``period`` seconds and hold it: ``y(t) = u(t_k)`` for ``t_k <= t < t_{k+1}``.

    The samples are at ``t_k = offset + k * period``, the first at ``t = offset`` (default
    ``t = 0``). As in Simulink, ``y`` has direct feedthrough at a hit: the blocks after the
    hold that run at its rate (a discrete controller) see ``u(t_k)`` at ``t_k``, with no
    extra delay. So a hold does not break an algebraic loop of blocks with feedthrough; a
    :class:`UnitDelay` does. Before the first sample (``t < offset``) the output is
    ``initial``.

    Fast to slow, a hold at the slow period reads a faster discrete signal at its own
    hits (Simulink's Rate Transition block in its "ensure data integrity" mode).

    Parameters
    ----------
    period : float
        Sample period [s], > 0.
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: the shape of ``initial`` (scalar).
    offset : float, default 0.0
        Time of the first sample [s], ``0 <= offset < period``.
    initial : array_like, default 0.0
        Output before the first sample; declared as parameter ``initial``.
    name : str, optional
        Block name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough from ``u`` at the hits; Sample
    time: discrete, ``(period, offset)``.
    """

    def __init__(self, period: float, shape: Any = None, offset: float = 0.0, *, initial: Any = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.period = _time(self, "period", period, strict=True)
        self.offset = _time(self, "offset", offset, strict=False)
        _check_offset(self)
        shp, vals = broadcast_values(self, {"initial": initial}, shape)
        self.declare_parameter("initial", vals["initial"], doc="output before the first sample")
        self.declare_input("u", shp)
        self.declare_sample_time(SampleTime.discrete(self.period, self.offset))
        self.declare_output("y", shp, self.calc_y, feedthrough=("u",), initial=_held_initial)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.u["u"]


class UnitDelay(Block):
    """A one-sample delay: ``y[k] = u[k-1]``, ``y[0] = x0`` (Simulink's Unit Delay, ``1/z``).

    Its output is its state, so it has no direct feedthrough: it breaks algebraic loops
    and delays by one sample on purpose. At hit ``t_k`` the output is the input of hit
    ``t_{k-1}``; the update then stores ``u(t_k)``.

    Slow to fast, a delay at the slow period between a slow and a fast block makes the
    transfer deterministic (Simulink's Rate Transition block in its "deterministic" mode).

    Parameters
    ----------
    period : float, optional
        Sample period [s], > 0. Default: inherited from the block driving ``u`` (it must be
        discrete: a delay of a continuous signal needs a period).
    shape : int or tuple of int, optional
        Shape of ``u`` and ``y``; default: the shape of ``x0`` (scalar).
    offset : float, default 0.0
        Time of the first hit [s], ``0 <= offset < period`` (with a period only).
    x0 : array_like, default 0.0
        Output at the first hit (the initial state); declared as parameter ``x0``.
    name : str, optional
        Block name.

    Ports: u : input, ``shape``; y : output, ``shape``; no direct feedthrough; Sample time: inherited by
    default, discrete ``(period, offset)`` when a period is given.
    """

    def __init__(self, period: float | None = None, shape: Any = None, offset: float = 0.0, *,
                 x0: Any = 0.0, name: str | None = None) -> None:
        super().__init__(name)
        declare_rate(self, period, offset)
        shp, vals = broadcast_values(self, {"x0": x0}, shape)
        self.declare_parameter("x0", vals["x0"], doc="initial state: the output at the first hit")
        self.declare_input("u", shp)
        self.declare_discrete_state(shp, initial=_delay_initial)
        self.declare_output("y", shp, self.calc_y, feedthrough=(), initial=_delay_initial)
        self.declare_update(self.update)

    def update(self, ctx: LocalContext) -> Any:
        """The next state: this hit's input."""
        return ctx.u["u"]

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.z


def declare_rate(block: Block, period: float | None, offset: float = 0.0) -> None:
    """Set ``block.period``, ``block.offset`` and declare the sample time: discrete ``(period, offset)``, or
    inherited without a period (an offset then is an error)."""
    block.offset = _time(block, "offset", offset, strict=False)
    if period is None:
        if block.offset:
            raise ParameterError(f"{type(block).__name__} '{block.name}': an offset needs a period", block=block.name,
                                 parameter="offset")
        block.period = None
        block.declare_sample_time(SampleTime.inherited())
    else:
        block.period = _time(block, "period", period, strict=True)
        _check_offset(block)
        block.declare_sample_time(SampleTime.discrete(block.period, block.offset))


def _held_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    return p["initial"]


def _delay_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    return p["x0"]


def _check_offset(block: Block) -> None:
    if block.offset >= block.period:
        raise ParameterError(f"{type(block).__name__} '{block.name}': offset must be < period "
                             f"({block.period:g} s), got {block.offset:g} s", block=block.name, parameter="offset")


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


class Memory(UnitDelay):
    """The input of the previous hit, ``y[k] = u[k-1]``, at the rate of what feeds it (Simulink's Memory, discrete).

    Simulink's Memory holds its input over one *solver step*; in a discrete part of a diagram that is
    one sample, :class:`UnitDelay` with an inherited sample time, which this block is. A continuous
    input has no previous sample here (the engine's steps are not signals): the build then asks for
    a period, as ``UnitDelay`` does; put a :class:`ZeroOrderHold` before it.

    Parameters
    ----------
    x0 : array_like, default 0.0
        Output at the first hit.
    shape, name
        Shape of ``u`` and ``y`` (default that of ``x0``); the block's name.

    Ports: ``u``, ``y`` of ``shape``; no direct feedthrough. Sample time: inherited (discrete).
    """

    def __init__(self, x0: Any = 0.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(None, shape, x0=x0, name=name)
