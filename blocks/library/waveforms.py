"""Test-signal sources: Ramp, Pulse, Square, Chirp (functions of time, symbolic, no inputs).

With scalar arguments and no ``shape`` they take the shape of what they feed (resolved at
``build()``). Edges of ``Pulse`` and ``Square`` fall at exact multiples of the period (a
time within 1e-9 periods below an edge counts as the edge, so rounding of ``t / period``
does not move it); adaptive solvers should be given a ``max_step`` below the pulse width.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import ParameterError
from ._common import broadcast_values, floor, infer_later, reject_unknown, scalar

__all__ = ["Ramp", "Pulse", "Square", "Chirp"]

_EDGE = 1e-9


def _source(block: Block, cls: type, shape: Any, values: dict[str, Any], args: dict[str, Any],
            docs: dict[str, str]) -> None:
    shp, vals = broadcast_values(block, values, shape)
    for k, v in vals.items():
        block.declare_parameter(k, v, doc=docs.get(k, ""))
    block.declare_output("y", shp, block.calc_y, feedthrough=())
    infer_later(block, cls, shape is not None or any(np.ndim(v) for v in values.values()), args)


def _phase(xp: Any, t: Any, period: Any, delay: Any) -> Any:
    """Fraction of the period elapsed since the last edge, in [0, 1)."""
    s = (t - delay) / period
    return s - floor(xp, s + _EDGE)


class Ramp(Block):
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
    shape : int or tuple of int, optional
        Shape of ``y``; default from the arguments, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    y : output, ``shape``; no inputs
    Sample time: continuous (no inputs).
    """

    def __init__(self, slope: Any = 1.0, start_time: float = 0.0, initial: Any = 0.0, *, shape: Any = None,
                 name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        self.declare_parameter("start_time", scalar(self, "start_time", start_time), doc="start [s]")
        _source(self, Ramp, shape, {"slope": slope, "initial": initial},
                {"slope": slope, "start_time": start_time, "initial": initial},
                {"slope": "rate [1/s]", "initial": "output before the start"})
        self.declare_event("start", self.guard, direction=1)

    def guard(self, ctx: LocalContext) -> Any:
        """``t - start_time``."""
        return ctx.t - ctx.p["start_time"]

    def calc_y(self, ctx: LocalContext) -> Any:
        p = ctx.p
        return p["initial"] + p["slope"] * ctx.xp.maximum(ctx.t - p["start_time"], 0.0)


class Pulse(Block):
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
    shape : int or tuple of int, optional
        Shape of ``y``; default from ``amplitude``, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    y : output, ``shape``; no inputs
    Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, period: float = 1.0, duty: float = 0.5, delay: float = 0.0, *,
                 shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        period_ = scalar(self, "period", period, positive=True)
        duty_ = scalar(self, "duty", duty)
        if not 0 < duty_ <= 1:
            raise ParameterError(f"Pulse '{self.name}': duty must be in (0, 1], got {duty!r}", block=self.name,
                                 parameter="duty")
        self.declare_parameter("period", period_, doc="period [s]")
        self.declare_parameter("duty", duty_, doc="fraction of the period high")
        self.declare_parameter("delay", scalar(self, "delay", delay), doc="first rising edge [s]")
        _source(self, Pulse, shape, {"amplitude": amplitude},
                {"amplitude": amplitude, "period": period, "duty": duty, "delay": delay}, {"amplitude": "height"})

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, p = ctx.xp, ctx.p
        phi = _phase(xp, ctx.t, p["period"], p["delay"])
        on = xp.where(ctx.t >= p["delay"] - _EDGE * p["period"], xp.where(phi < p["duty"], 1.0, 0.0), 0.0)
        return p["amplitude"] * on


class Square(Block):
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
    shape : int or tuple of int, optional
        Shape of ``y``; default from the arguments, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    y : output, ``shape``; no inputs
    Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, frequency: float = 1.0, bias: Any = 0.0, *, shape: Any = None,
                 name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        self.declare_parameter("frequency", scalar(self, "frequency", frequency, positive=True), doc="[Hz]")
        _source(self, Square, shape, {"amplitude": amplitude, "bias": bias},
                {"amplitude": amplitude, "frequency": frequency, "bias": bias}, {})

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, p = ctx.xp, ctx.p
        phi = _phase(xp, ctx.t, 1.0 / p["frequency"], 0.0)
        return p["bias"] + p["amplitude"] * xp.where(phi < 0.5, 1.0, -1.0)


class Chirp(Block):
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
    shape : int or tuple of int, optional
        Shape of ``y``; default from ``amplitude``, or from the wiring.
    name : str, optional
        Block name.

    Ports
    -----
    y : output, ``shape``; no inputs
    Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, f0: float = 0.1, f1: float = 10.0, t1: float = 10.0,
                 phase: float = 0.0, *, shape: Any = None, name: str | None = None, **unknown: Any) -> None:
        super().__init__(name)
        reject_unknown(self, unknown)
        for k, v in (("f0", f0), ("f1", f1)):
            self.declare_parameter(k, scalar(self, k, v, nonnegative=True), doc="[Hz]")
        self.declare_parameter("t1", scalar(self, "t1", t1, positive=True), doc="[s]")
        self.declare_parameter("phase", scalar(self, "phase", phase), doc="[rad]")
        _source(self, Chirp, shape, {"amplitude": amplitude},
                {"amplitude": amplitude, "f0": f0, "f1": f1, "t1": t1, "phase": phase}, {})

    def calc_y(self, ctx: LocalContext) -> Any:
        p, t = ctx.p, ctx.t
        arg = 2.0 * np.pi * (p["f0"] * t + (p["f1"] - p["f0"]) * t * t / (2.0 * p["t1"])) + p["phase"]
        return p["amplitude"] * ctx.xp.cos(arg)
