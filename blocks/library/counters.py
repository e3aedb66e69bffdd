"""Discrete sources of time and counts: Counter (free-running or limited) and DigitalClock.

Both are discrete: at each hit ``t_k = offset + k period`` they output a value and hold it until the
next hit. The outputs are whole numbers or sample times held between hits, so ``linearize`` sees
no dependence on any input.
"""

from __future__ import annotations

from typing import Any

from ..block import Block, LocalContext
from ..checks import at_least, positive
from ..errors import ParameterError
from ._common import scalar
from .discrete import declare_rate

__all__ = ["Counter", "DigitalClock"]


class Counter(Block):
    """Count the hits: ``y[k] = (initial + k) mod (limit + 1)``, or ``initial + k`` without a limit.

    Simulink's Counter Free-Running (``limit=None``; Simulink wraps at ``2^bits - 1``) and Counter
    Limited (``limit``: counts ``0, 1, ..., limit, 0, 1, ...``). The count is held between hits; it
    wraps to 0 at the hit after the one where it reached ``limit``.

    Parameters
    ----------
    period : float
        Sample period [s], > 0.
    limit : int, optional
        The largest count, >= 1; default none (counts up without bound; exact up to 2^53).
    initial : int, default 0
        The count at the first hit, ``0 <= initial <= limit``.
    offset : float, default 0.0
        Time of the first hit [s].
    name : str, optional
        Block name.

    Ports: ``y`` scalar, a whole number; no inputs. Sample time: discrete ``(period, offset)``.
    """

    def __init__(self, period: float, *, limit: int | None = None, initial: int = 0, offset: float = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        declare_rate(self, scalar(self, "period", period, positive), offset)
        self.limit = None if limit is None else int(scalar(self, "limit", limit, at_least(1)))
        start = scalar(self, "initial", initial, at_least(0))
        if start != int(start) or (self.limit is not None and start > self.limit):
            raise ParameterError(f"Counter '{self.name}': initial must be a whole number in [0, limit], got "
                                 f"{initial!r}", block=self.name, parameter="initial")
        self.declare_discrete_state((), initial=float(start))
        self.declare_output("y", (), self.calc_y, feedthrough=(), initial=float(start))
        self.declare_update(self.update)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.z

    def update(self, ctx: LocalContext) -> Any:
        """The next count (0 after ``limit``)."""
        nxt = ctx.z + 1.0
        if self.limit is None:
            return nxt
        return ctx.xp.where(nxt > self.limit, 0.0 * nxt, nxt)


class DigitalClock(Block):
    """The time of the latest hit, held: ``y(t) = t_k`` for ``t_k <= t < t_{k+1}`` (Simulink's Digital Clock).

    Parameters
    ----------
    period : float
        Sample period [s], > 0.
    offset : float, default 0.0
        Time of the first hit [s].
    name : str, optional
        Block name.

    Ports: ``y`` scalar [s]; no inputs. Sample time: discrete ``(period, offset)``; before the first hit
    ``y = 0``.
    """

    def __init__(self, period: float, *, offset: float = 0.0, name: str | None = None) -> None:
        super().__init__(name)
        declare_rate(self, scalar(self, "period", period, positive), offset)
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.t

