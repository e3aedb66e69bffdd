"""Element-wise math of one input: Bias, UnaryMinus, Polynomial, Rounding, SignedSqrt, ReciprocalSqrt, WrapToZero.

Every block here is a :class:`~blocks.library.FeedthroughBlock`: ``y = f(u)`` element-wise with direct
feedthrough, the sample time of what feeds it, the shape of ``u`` (from ``shape=``, a parameter, or
the wiring), symbolic on every path. Where ``f`` jumps (Rounding, WrapToZero) the output is
piecewise constant between the jumps and ``linearize`` gives the slope of the piece the operating
point is in; the blocks declare no events (a fixed-step solver samples them, an adaptive one should
be given a ``max_step`` when the jump matters).
"""

from __future__ import annotations

from typing import Any

from ..block import LocalContext
from ..errors import DeclarationError
from ._common import Param, floor, vector_argument
from .feedthrough import FeedthroughBlock

__all__ = ["Bias", "UnaryMinus", "Polynomial", "Rounding", "SignedSqrt", "ReciprocalSqrt", "WrapToZero",
           "ROUNDING_FUNCTIONS"]


class Bias(FeedthroughBlock):
    """``y = u + bias`` (Simulink's Bias).

    Parameters
    ----------
    bias : array_like, default 0.0
        Added to ``u`` (unit of ``u``), broadcast to the block's shape.
    shape, name
        Shape of ``u`` and ``y``: ``shape``, or that of ``bias``, or the wiring's; the block's name.
    """

    def __init__(self, bias: Any = 0.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={"bias": Param(bias, "added to u")})

    def calc(self, ctx: LocalContext) -> Any:
        return ctx.u["u"] + ctx.p["bias"]


class UnaryMinus(FeedthroughBlock):
    """``y = -u`` (Simulink's Unary Minus).

    Parameters
    ----------
    shape, name
        Shape of ``u`` and ``y`` (the wiring's when not given); the block's name.
    """

    def calc(self, ctx: LocalContext) -> Any:
        return -ctx.u["u"]


class Polynomial(FeedthroughBlock):
    """``y = sum_i c[i] u^(n-i)`` for ``i = 0..n`` element-wise (Simulink's Polynomial, numpy's ``polyval``).

    Evaluated by Horner's rule, as ``numpy.polyval``.

    Parameters
    ----------
    coefficients : array_like, shape (n + 1,)
        The coefficients, highest power first; a declared parameter (so sweepable).
    shape, name
        Shape of ``u`` and ``y`` (the wiring's when not given); the block's name.
    """

    def __init__(self, coefficients: Any, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name)
        self.declare_parameter("coefficients", vector_argument(self, "coefficients", coefficients),
                               doc="polynomial coefficients, highest power first")

    def calc(self, ctx: LocalContext) -> Any:
        c, u = ctx.p["coefficients"], ctx.u["u"]
        y = c[0] + 0.0 * u
        for i in range(1, self.parameters["coefficients"].shape[0]):
            y = y * u + c[i]
        return y


def _fix(xp: Any, u: Any) -> Any:
    return xp.sign(u) * floor(xp, xp.abs(u))


def _round(xp: Any, u: Any) -> Any:
    return xp.sign(u) * floor(xp, xp.abs(u) + 0.5)


def _ceil(xp: Any, u: Any) -> Any:
    return -floor(xp, -u)


#: name -> f(xp, u) of :class:`Rounding`
ROUNDING_FUNCTIONS = {"floor": floor, "ceil": _ceil, "round": _round, "fix": _fix}


class Rounding(FeedthroughBlock):
    """Round to a whole number element-wise: ``floor``, ``ceil``, ``round`` or ``fix`` (Simulink's Rounding Function).

    ``round`` rounds half away from zero (MATLAB's and Simulink's ``round``: ``round(2.5) = 3``,
    ``round(-2.5) = -3``; numpy's ``round`` rounds half to even); ``fix`` rounds toward zero.
    The output jumps at whole (``floor``, ``ceil``, ``fix``) or half-whole (``round``) inputs
    and is flat in between, so its derivative is 0 where it exists.

    Parameters
    ----------
    function : {"floor", "ceil", "round", "fix"}, default "floor"
        Which rounding.
    shape, name
        Shape of ``u`` and ``y`` (the wiring's when not given); the block's name.
    """

    def __init__(self, function: str = "floor", *, shape: Any = None, name: str | None = None) -> None:
        if function not in ROUNDING_FUNCTIONS:
            raise DeclarationError(f"Rounding '{name}': function must be one of {', '.join(ROUNDING_FUNCTIONS)}, "
                                   f"got {function!r}", block=name, parameter="function")
        self.function = function
        super().__init__(shape=shape, name=name)

    def calc(self, ctx: LocalContext) -> Any:
        return ROUNDING_FUNCTIONS[self.function](ctx.xp, ctx.u["u"])


class SignedSqrt(FeedthroughBlock):
    """``y = sign(u) sqrt(|u|)`` element-wise (Simulink's Sqrt with "signedSqrt").

    Its slope ``1 / (2 sqrt(|u|))`` is infinite at ``u = 0``; ``linearize`` there returns inf.

    Parameters
    ----------
    shape, name
        Shape of ``u`` and ``y`` (the wiring's when not given); the block's name.
    """

    def calc(self, ctx: LocalContext) -> Any:
        u, xp = ctx.u["u"], ctx.xp
        return xp.sign(u) * xp.sqrt(xp.abs(u))


class ReciprocalSqrt(FeedthroughBlock):
    """``y = 1 / sqrt(u)`` element-wise (Simulink's Sqrt with "rSqrt"); ``u <= 0`` gives inf or NaN.

    A non-finite output stops the run with an error naming the block (the simulator's rule for
    every block).

    Parameters
    ----------
    shape, name
        Shape of ``u`` and ``y`` (the wiring's when not given); the block's name.
    """

    def calc(self, ctx: LocalContext) -> Any:
        return 1.0 / ctx.xp.sqrt(ctx.u["u"])


class WrapToZero(FeedthroughBlock):
    """``y = 0`` where ``u > threshold``, else ``y = u`` (Simulink's Wrap To Zero).

    The output jumps at ``u = threshold`` (from ``threshold`` to 0 as ``u`` rises through it).

    Parameters
    ----------
    threshold : array_like, default 255.0
        The level above which the output is 0 (Simulink's default).
    shape, name
        Shape of ``u`` and ``y``: ``shape``, that of ``threshold``, or the wiring's; the block's name.
    """

    def __init__(self, threshold: Any = 255.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(shape=shape, name=name, _parameters={"threshold": Param(threshold, "wrap level")})

    def calc(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        return ctx.xp.where(u > ctx.p["threshold"], 0.0 * u, u)

