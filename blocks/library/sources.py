"""Source blocks: outputs that depend on time and parameters only (no inputs).

All sources have a single output port ``y`` and no direct feedthrough.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError
from ._common import (accepts_keyword, block_shape, broadcast_values, check_call_signature, declare_shaped,
                      fix_result_shape, lift, numeric, shape_is_open)
from .discrete import declare_rate
from .feedthrough import Param, SourceBlock

__all__ = ["Constant", "Step", "Sine", "DiscreteSine", "Clock", "FromFunction"]


class Constant(Block):
    """A constant output ``y = value``.

    Parameters
    ----------
    value : array_like
        The output value (any unit); its shape (scalar, vector or matrix) is the
        shape of ``y``. Declared as parameter ``value``, so it can be swept.
    shape, name
        Shape of ``y`` (``value`` broadcast to it). A scalar ``value`` without ``shape``
        takes the shape of what it is wired to at ``build()`` (:mod:`blocks.shapes`); and the block's name.

    Ports: y : output, shape of ``value``; Sample time: constant (``inf``): computed once; a block fed only by
    constants is constant too.
    """

    def __init__(self, value: Any, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        arr = numeric(self, "value", value)
        if shape is not None:
            _, vals = broadcast_values(self, {"value": arr}, shape)
            arr = vals["value"]
        shape_ = block_shape(self, arr.shape, "value shape")
        self.declare_parameter("value", arr, doc="output value")
        self.declare_sample_time("constant")  # a Gain after it stays constant; after a hold, discrete
        self.declare_output("y", shape_, self.calc_y, feedthrough=())
        if shape_is_open(shape, {"value": arr}):
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        return lift(ctx.xp, ctx.p["value"])


class Step(Block):
    """A step: ``y = initial`` for ``t < step_time`` and ``y = final`` for ``t >= step_time``.

    At its switch: the output is right-continuous (``final`` at ``t = step_time``), and
    ``step_time`` is a known switch time (:meth:`~blocks.Block.declare_switch_times`): every
    solver lands on it without searching (a fixed-step solver ends a step there, a grid time
    within the hit tolerance of it is it; an adaptive one restarts there), and every stage of
    a step sees the value of the step's start, so an integrator of the output is exact. The
    witness event ``step`` (guard ``t - step_time``, rising) records the time in
    ``res.events``.

    Parameters
    ----------
    step_time : float
        Time of the step [s].
    initial, final : array_like
        Output before and after the step (any unit); broadcast to one shape.
    shape, name
        Shape of ``y``; default: the broadcast shape of ``initial`` and ``final``, or for
        scalars the shape of what the block is wired to (resolved at ``build()``); and the block's name.

    Ports: y : output, ``shape``; Sample time: continuous (no inputs).
    """

    def __init__(self, step_time: float = 1.0, initial: Any = 0.0, final: Any = 1.0, *,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        values = {"step_time": Param(step_time, "time of the step [s]", scalar=True),
                  "initial": Param(initial, "output before the step"), "final": Param(final, "output from the step on")}
        self.declare_output("y", declare_shaped(self, shape, values, ()), self.calc_y, feedthrough=())
        self.declare_event("step", self.step_guard, direction=1)
        self.declare_switch_times(self.next_switch)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        p, xp = ctx.p, ctx.xp
        if xp.symbolic:
            return xp.where(ctx.t_mode >= p["step_time"], lift(xp, p["final"]), lift(xp, p["initial"]))
        # numeric time is a float: a plain branch is several times cheaper than np.where
        return p["final"] if ctx.t_mode >= p["step_time"] else p["initial"]

    def step_guard(self, ctx: LocalContext) -> Any:
        """``t - step_time``."""
        return ctx.t - ctx.p["step_time"]

    def next_switch(self, ctx: LocalContext) -> float:
        """``step_time`` while it lies ahead of ``ctx.t``, then ``inf`` [s]."""
        st = float(ctx.p["step_time"])
        return st if st > ctx.t else np.inf


class Sine(SourceBlock):
    """A sinusoid ``y = amplitude * sin(frequency * t + phase) + bias``.

    Parameters
    ----------
    amplitude : array_like
        Amplitude (unit of ``y``).
    frequency : array_like
        Angular frequency [rad/s] (not Hz).
    phase : array_like
        Phase [rad].
    bias : array_like
        Offset added to the sinusoid (unit of ``y``).
    shape, name
        Shape of ``y``; default: the broadcast shape of the four arguments, or for scalars
        the shape of what the block is wired to (resolved at ``build()``); and the block's name.

    Ports: y : output, ``shape``; Sample time: continuous (no inputs).
    """

    def __init__(self, amplitude: Any = 1.0, frequency: Any = 1.0, phase: Any = 0.0, bias: Any = 0.0, *,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={
            "amplitude": Param(amplitude, "amplitude"), "frequency": Param(frequency, "angular frequency [rad/s]"),
            "phase": Param(phase, "phase [rad]"), "bias": Param(bias, "offset")})

    def calc(self, ctx: LocalContext) -> Any:
        p = ctx.p
        return p["amplitude"] * ctx.xp.sin(p["frequency"] * ctx.t + p["phase"]) + p["bias"]


class DiscreteSine(Sine):
    """A sampled sinusoid ``y[k] = amplitude sin(frequency t_k + phase) + bias`` at ``t_k = offset + k period``, held.

    Simulink's Sine Wave with a sample time (time-based: the sine of the hit's time); its sample-based
    mode with ``N`` samples per period is ``frequency = 2 pi / (N period)``.

    Parameters
    ----------
    amplitude, frequency, phase, bias : array_like
        As for :class:`Sine` (frequency in rad/s).
    period : float
        Sample period [s], > 0.
    offset : float, default 0.0
        Time of the first hit [s].
    shape, name
        Shape of ``y``; the block's name.

    Ports: ``y`` of ``shape``, no inputs, held between hits. Sample time: discrete ``(period, offset)``.
    """

    def __init__(self, amplitude: Any = 1.0, frequency: Any = 1.0, phase: Any = 0.0, bias: Any = 0.0, *,
                 period: float, offset: float = 0.0, shape: Any = None, name: str | None = None) -> None:
        super().__init__(amplitude, frequency, phase, bias, shape=shape, name=name)
        declare_rate(self, period, offset)


class Clock(Block):
    """The simulation time as a signal, ``y = t`` [s].

    Parameters
    ----------
    name : str, optional
        Block name.

    Ports: y : output, scalar, [s]; Sample time: continuous (no inputs).
    """

    def __init__(self, *, name: str | None = None) -> None:
        super().__init__(name)
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.t


class FromFunction(Block):
    """A signal given by a Python function of time, ``y = fn(t, **params)``.

    Symbolic capability: the block is symbolic-capable (``symbolic = True``) when ``fn``
    has a parameter explicitly named ``xp``; it is then called as ``fn(t, xp=xp)`` with the
    array namespace (:mod:`blocks.backend`) and must write its math with ``xp`` (``xp.sin``,
    ``xp.stack``, ...), so it also builds CasADi expressions of a symbolic ``t``. Without an
    ``xp`` parameter the block is numeric-only and the symbolic paths (fusion,
    linearization, export) refuse it. ``symbolic=`` overrides the detection, e.g.
    ``symbolic=True`` for a function that uses only arithmetic operators on ``t``.

    Parameters
    ----------
    fn : callable
        ``fn(t, [xp=...], **params) -> array_like`` of shape ``shape``; ``t`` in [s].
        It should be a pure function of its arguments: solvers call it at trial times
        and out of order.
    shape : int or tuple of int, default ()
        Shape of ``y``. A numeric result of the same size is reshaped; another size is a
        :class:`~blocks.errors.DeclarationError`.
    params : mapping of str to array_like, optional
        Extra parameters passed to ``fn`` as keyword arguments; declared as block
        parameters, so they live in the context and can be swept.
    symbolic : bool, optional
        Override the ``xp`` detection described above.
    name : str, optional
        Block name.

    Ports: y : output, ``shape``; Sample time: continuous (no inputs).
    """

    def __init__(self, fn: Callable[..., Any], shape: Any = (), *, params: Mapping[str, Any] | None = None,
                 symbolic: bool | None = None, name: str | None = None) -> None:
        super().__init__(name)
        if not callable(fn):
            raise DeclarationError(f"FromFunction '{self.name}': fn must be callable, got {fn!r}", block=self.name)
        self._fn = fn
        self._shape = block_shape(self, shape)
        self._param_names = tuple(params or {})
        for pname in self._param_names:
            self.declare_parameter(pname, numeric(self, pname, params[pname]))  # type: ignore[index]
        self._pass_xp = accepts_keyword(fn, "xp")
        keywords = list(self._param_names) + (["xp"] if self._pass_xp else [])
        check_call_signature(self, fn, 1, keywords, "t")
        self.symbolic = self._pass_xp if symbolic is None else bool(symbolic)
        self.declare_output("y", self._shape, self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        kw = {n: ctx.p[n] for n in self._param_names}
        if self._pass_xp:
            kw["xp"] = ctx.xp
        value = self._fn(ctx.t, **kw)
        if type(value) is np.ndarray and value.shape == self._shape:
            return value
        return fix_result_shape(self, lift(ctx.xp, value), self._shape, "fn")
