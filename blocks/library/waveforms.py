"""Test-signal sources: Ramp, Pulse, Square, Chirp (functions of time, symbolic, no inputs).

With scalar arguments and no ``shape`` they take the shape of what they feed (resolved at
``build()``). Edges of ``Pulse`` and ``Square`` fall at exact multiples of the period (a
time within 1e-9 periods below an edge counts as the edge, so rounding of ``t / period``
does not move it). The edges (and the kink of ``Ramp``) are known switch times
(:meth:`~blocks.Block.declare_switch_times`): every solver lands on each of them, and every
stage of a step sees the level of the step's start, so an integrator of the output is exact
with a fixed step and at the tolerance with an adaptive one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..block import LocalContext
from ..checks import in_range, nonnegative, positive
from ._common import floor
from .feedthrough import Param, SourceBlock

__all__ = ["Ramp", "Pulse", "Square", "Chirp", "Sawtooth"]

_EDGE = 1e-9


def _phase(xp: Any, t: Any, period: Any, delay: Any) -> Any:
    """Fraction of the period elapsed since the last edge, in [0, 1)."""
    s = (t - delay) / period
    return s - floor(xp, s + _EDGE)


def _next_edge(t: float, period: float, delay: float, duty: float) -> float:
    """The first edge of a pulse train (rising at ``delay + k period``, falling ``duty`` periods later,
    ``k >= 0``) strictly after ``t`` [s]; each edge computed from its integer ``k``, never accumulated."""
    if t < delay:
        return delay
    k = math.floor((t - delay) / period)
    best = math.inf
    for j in (k - 1, k, k + 1):
        for frac in ((0.0, duty) if duty < 1.0 else (0.0,)):
            e = delay + (j + frac) * period
            if j >= 0 and t < e < best:
                best = e
    if best == math.inf:  # rounding of k: the next period's rise
        best = delay + (k + 2) * period
    return best


class Ramp(SourceBlock):
    """``y = initial + slope * max(0, t - start_time)``.

    A witness event ``start`` (guard ``t - start_time``) lets event-locating solvers land on the kink.

    Parameters
    ----------
    slope : array_like, default 1.0
        Rate [unit of y per s].
    start_time : float, default 0.0
        Time the ramp starts [s].
    initial : array_like, default 0.0
        Output before the start.
    shape, name
        Shape of ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: y : output, ``shape``; no inputs; Sample time: continuous (no inputs).
    """

    def __init__(self, slope: Any = 1.0, start_time: float = 0.0, initial: Any = 0.0, *, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "start_time": Param(start_time, "start [s]", scalar=True), "slope": Param(slope, "rate [1/s]"),
            "initial": Param(initial, "output before the start")})
        self.declare_event("start", self.guard, direction=1)
        self.declare_switch_times(self.next_switch)

    def guard(self, ctx: LocalContext) -> Any:
        """``t - start_time``."""
        return ctx.t - ctx.p["start_time"]

    def next_switch(self, ctx: LocalContext) -> float:
        """``start_time`` while it lies ahead of ``ctx.t``, then ``inf`` [s]."""
        st = float(ctx.p["start_time"])
        return st if st > ctx.t else math.inf

    def calc(self, ctx: LocalContext) -> Any:
        p, xp = ctx.p, ctx.xp
        if xp.symbolic:
            return p["initial"] + p["slope"] * xp.where(ctx.t_mode >= p["start_time"], ctx.t - p["start_time"], 0.0)
        # the piece of the step's start: a step ending at start_time integrates the flat piece
        return p["initial"] + p["slope"] * ((ctx.t - p["start_time"]) if ctx.t_mode >= p["start_time"] else 0.0)


class Pulse(SourceBlock):
    """A pulse train: ``amplitude`` for a fraction ``duty`` of each period, else 0, from ``delay`` on.

    Equation: with ``phi = frac((t - delay) / period)``,
    ``y = amplitude`` if ``t >= delay`` and ``phi < duty``, else ``0``.

    Parameters
    ----------
    amplitude : array_like, default 1.0
        Pulse height.
    period : float, default 1.0
        Period [s], > 0.
    duty : float, default 0.5
        Fraction of the period the pulse is high, in (0, 1].
    delay : float, default 0.0
        Time of the first rising edge [s].
    shape, name
        Shape of ``y``; default from ``amplitude``, or from the wiring; and the block's name.

    Ports: y : output, ``shape``; no inputs; Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, period: float = 1.0, duty: float = 0.5, delay: float = 0.0, *,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "period": Param(period, "period [s]", positive, scalar=True),
            "duty": Param(duty, "fraction of the period high", in_range(0, 1, low_open=True), scalar=True),
            "delay": Param(delay, "first rising edge [s]", scalar=True), "amplitude": Param(amplitude, "height")})
        self.declare_switch_times(self.next_switch)

    def calc(self, ctx: LocalContext) -> Any:
        xp, p, t = ctx.xp, ctx.p, ctx.t_mode  # the level of the step's start
        phi = _phase(xp, t, p["period"], p["delay"])
        on = xp.where(t >= p["delay"] - _EDGE * p["period"], xp.where(phi < p["duty"] - _EDGE, 1.0, 0.0), 0.0)
        return p["amplitude"] * on

    def next_switch(self, ctx: LocalContext) -> float:
        """The first rising or falling edge strictly after ``ctx.t`` [s]."""
        p = ctx.p
        return _next_edge(float(ctx.t), float(p["period"]), float(p["delay"]), float(p["duty"]))


class Square(SourceBlock):
    """A square wave ``y = bias + amplitude`` for the first half of each period, ``bias - amplitude`` after.

    Equal to ``bias + amplitude * sign(sin(2 pi frequency t))`` away from the edges (Simulink's
    Signal Generator, square).

    Parameters
    ----------
    amplitude : array_like, default 1.0
        Half the peak-to-peak value.
    frequency : float, default 1.0
        Frequency [Hz], > 0.
    bias : array_like, default 0.0
        Offset.
    shape, name
        Shape of ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: ``y`` of ``shape``, no inputs. Sample time: continuous; the edges are no events, so give an adaptive
    solver a ``max_step`` below half a period.
    """

    def __init__(self, amplitude: Any = 1.0, frequency: float = 1.0, bias: Any = 0.0, *, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "frequency": Param(frequency, "[Hz]", positive, scalar=True), "amplitude": Param(amplitude, "half height"),
            "bias": Param(bias, "offset")})
        self.declare_switch_times(self.next_switch)

    def calc(self, ctx: LocalContext) -> Any:
        xp, p = ctx.xp, ctx.p
        phi = _phase(xp, ctx.t_mode, 1.0 / p["frequency"], 0.0)  # the level of the step's start
        return p["bias"] + p["amplitude"] * xp.where(phi < 0.5 - _EDGE, 1.0, -1.0)

    def next_switch(self, ctx: LocalContext) -> float:
        """The first edge (every half period from ``t = 0``) strictly after ``ctx.t`` [s]."""
        return _next_edge(float(ctx.t), 1.0 / float(ctx.p["frequency"]), 0.0, 0.5)


class Chirp(SourceBlock):
    """A linear frequency sweep ``y = amplitude * cos(2 pi (f0 t + (f1 - f0) t^2 / (2 t1)) + phase)``.

    The instantaneous frequency ``f0 + (f1 - f0) t / t1`` [Hz] is ``f0`` at ``t = 0`` and ``f1``
    at ``t = t1`` (and keeps growing after): scipy's ``signal.chirp(t, f0, t1, f1, "linear",
    phi=degrees(phase))``.

    Parameters
    ----------
    amplitude : array_like, default 1.0
        Amplitude.
    f0 : float, default 0.1
        Start frequency [Hz].
    f1 : float, default 10.0
        Frequency at ``t1`` [Hz].
    t1 : float, default 10.0
        Time at which ``f1`` is reached [s], > 0.
    phase : float, default 0.0
        Phase [rad].
    shape, name
        Shape of ``y``; default from ``amplitude``, or from the wiring; and the block's name.

    Ports: y : output, ``shape``; no inputs; Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, f0: float = 0.1, f1: float = 10.0, t1: float = 10.0,
                 phase: float = 0.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "f0": Param(f0, "start frequency [Hz]", nonnegative, scalar=True),
            "f1": Param(f1, "frequency at t1 [Hz]", nonnegative, scalar=True),
            "t1": Param(t1, "time f1 is reached [s]", positive, scalar=True),
            "phase": Param(phase, "[rad]", scalar=True), "amplitude": Param(amplitude, "amplitude")})

    def calc(self, ctx: LocalContext) -> Any:
        p, t = ctx.p, ctx.t
        arg = 2.0 * np.pi * (p["f0"] * t + (p["f1"] - p["f0"]) * t * t / (2.0 * p["t1"])) + p["phase"]
        return p["amplitude"] * ctx.xp.cos(arg)


class Sawtooth(Square):
    """A sawtooth rising from ``bias - amplitude`` to ``bias + amplitude`` over each period, then falling back at once.

    Equation: ``y = bias + amplitude (2 frac(frequency t) - 1)``, scipy's ``signal.sawtooth(2 pi
    frequency t)`` scaled (Simulink's Signal Generator, sawtooth). The constructor is :class:`Square`'s:
    ``Sawtooth(amplitude=1.0, frequency=1.0 [Hz], bias=0.0, *, shape=None, name=None)``. Sample time:
    continuous; the fall at each ``t = k / frequency`` is no event (a time within 1e-9 periods below it
    counts as the fall).
    """

    def calc(self, ctx: LocalContext) -> Any:
        p = ctx.p
        return p["bias"] + p["amplitude"] * (2.0 * _phase(ctx.xp, ctx.t, 1.0 / p["frequency"], 0.0) - 1.0)
