"""Errors of the co-simulation master (:func:`fmu.cosimulate`)."""

from __future__ import annotations

from typing import Any, Sequence

from blocks.errors import AlgebraicLoopError

from ..errors import FMUError

__all__ = ["CosimError", "CosimLoopError", "CosimStepError"]


class CosimError(FMUError):
    """A diagram or a setting the co-simulation master cannot run (names the block, port or keyword)."""


class CosimLoopError(CosimError, AlgebraicLoopError):
    """An algebraic loop through outputs with direct feedthrough at a communication point.

    Raised when loops are not to be solved (``algebraic_loops="error"``) or when the fixed-point
    iteration does not converge.

    Parameters
    ----------
    message : str
        What happened and how to fix it.
    loop : sequence of str
        The ports of the loop in signal order (``"A.y", "B.u", "B.y", "A.u", "A.y"``).
    block : str, optional
        A block of the loop.
    residual : float, optional
        The last change of the loop outputs when the iteration gave up (relative to ``1 + |y|``).
    time : float, optional
        Communication point [s] where it gave up.
    """

    def __init__(self, message: str, *, loop: Sequence[str], block: str | None = None,
                 residual: float | None = None, time: float | None = None) -> None:
        AlgebraicLoopError.__init__(self, message, loop=loop, block=block)
        self.residual = residual
        self.time = time


class CosimStepError(CosimError):
    """Step-size control could not meet its tolerance with a step above ``h_min``.

    Parameters
    ----------
    message : str
        What happened and how to fix it.
    time : float
        Communication point [s] the step started from.
    result : blocks.Result, optional
        What was computed up to ``time``.
    """

    def __init__(self, message: str, *, time: float, result: Any = None) -> None:
        super().__init__(message)
        self.time = time
        self.result = result
