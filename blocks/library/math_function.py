"""MathFunction: a named elementary function of one or two inputs (sin, exp, log, sqrt, pow, atan2, ...)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import LocalContext
from ..errors import DeclarationError
from ._common import fmod, suggest
from .feedthrough import FeedthroughBlock

__all__ = ["MathFunction", "MATH_FUNCTIONS"]


def _unary(name: str):
    return lambda xp, a: getattr(xp, name)(a)


# name -> (number of inputs, f(xp, *u)); every entry is written on the xp namespace
MATH_FUNCTIONS: dict[str, tuple[int, Any]] = {
    "sin": (1, _unary("sin")), "cos": (1, _unary("cos")), "tan": (1, _unary("tan")),
    "asin": (1, _unary("arcsin")), "acos": (1, _unary("arccos")),
    "atan": (1, lambda xp, a: xp.arctan2(a, 1.0)),
    "sinh": (1, lambda xp, a: (xp.exp(a) - xp.exp(-a)) / 2), "cosh": (1, lambda xp, a: (xp.exp(a) + xp.exp(-a)) / 2),
    "tanh": (1, _unary("tanh")), "exp": (1, _unary("exp")), "log": (1, _unary("log")),
    "log10": (1, lambda xp, a: xp.log(a) / np.log(10.0)), "sqrt": (1, _unary("sqrt")),
    "square": (1, lambda xp, a: a * a), "reciprocal": (1, lambda xp, a: 1.0 / a),
    "pow": (2, lambda xp, a, b: a ** b), "atan2": (2, lambda xp, a, b: xp.arctan2(a, b)),
    "hypot": (2, lambda xp, a, b: xp.sqrt(a * a + b * b)), "mod": (2, lambda xp, a, b: fmod(xp, a, b)),
}


class MathFunction(FeedthroughBlock):
    """``y = f(u)`` or ``y = f(u0, u1)`` element-wise for a named elementary function.

    Functions of one input: ``sin cos tan asin acos atan sinh cosh tanh exp log log10 sqrt
    square reciprocal``; of two: ``pow`` (``u0 ** u1``), ``atan2`` (``atan2(u0, u1)`` [rad]),
    ``hypot``, ``mod`` (C's ``fmod``: the sign of ``u0``). Outside a function's domain the
    result is NaN or inf as in numpy, which the simulator reports as a non-finite output.

    Parameters
    ----------
    function : str
        One of the names above (:data:`MATH_FUNCTIONS`).
    shape, name
        Shape of the inputs and of ``y``; default: from the wiring (a scalar if nothing fixes it); and the block's name.

    Ports: u (one input) or u0, u1 (two inputs) : inputs, ``shape``; y : output, ``shape``; direct
    feedthrough. Sample time: inherited.
    """

    def __init__(self, function: str, *, shape: Any = None, name: str | None = None) -> None:
        if function not in MATH_FUNCTIONS:
            raise DeclarationError(f"MathFunction '{name}': unknown function {function!r}."
                                   + suggest(str(function), MATH_FUNCTIONS)
                                   + f" Known: {', '.join(MATH_FUNCTIONS)}", block=name, parameter="function")
        self.function = function
        n = MATH_FUNCTIONS[function][0]  # the function is looked up by name when called: the block pickles
        self.inputs = ("u",) if n == 1 else ("u0", "u1")
        super().__init__(shape=shape, name=name)

    def calc(self, ctx: LocalContext) -> Any:
        u = ctx.u
        return MATH_FUNCTIONS[self.function][1](ctx.xp, *(u[n] for n in self.inputs))
