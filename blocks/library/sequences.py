"""Periodic sequences: RepeatingSequence (piecewise linear in time) and RepeatingSequenceStair (one value per hit).

``RepeatingSequence`` is continuous: ``y(t)`` interpolates the table at ``t mod T`` (its corners and
the return to the first value at each period are no events; give an adaptive solver a
``max_step``). ``RepeatingSequenceStair`` is discrete: at hit ``k`` it outputs ``values[k mod n]`` and
holds it until the next hit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..checks import positive
from ..errors import ParameterError
from . import _interp
from ._common import floor, numeric, scalar, vector_argument
from .discrete import declare_rate

__all__ = ["RepeatingSequence", "RepeatingSequenceStair"]


class RepeatingSequence(Block):
    """``y(t) = interp(times, values, t mod T)`` with period ``T = times[-1]`` (Simulink's Repeating Sequence).

    Parameters
    ----------
    times : array_like, shape (n,)
        Strictly increasing times of one period [s], starting at 0 (Simulink's default ``[0, 2]``).
    values : array_like, shape (n,)
        Output at those times (default ``[0, 2]``: a sawtooth of slope 1); a declared parameter.
    name : str, optional
        Block name.

    Ports: ``y`` scalar, no inputs. Sample time: continuous.
    """

    def __init__(self, times: Any = (0.0, 2.0), values: Any = (0.0, 2.0), *, name: str | None = None) -> None:
        super().__init__(name)
        t, v = numeric(self, "times", times), numeric(self, "values", values)
        if t.ndim != 1 or t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ParameterError(f"RepeatingSequence '{self.name}': times must start at 0 and increase strictly, "
                                 f"with at least two entries, got {t.tolist()}", block=self.name, parameter="times")
        if v.shape != t.shape:
            raise ParameterError(f"RepeatingSequence '{self.name}': values must have one entry per time, shape "
                                 f"{t.shape}, got {v.shape}", block=self.name, parameter="values")
        self.times = t
        self.declare_parameter("values", v, doc="output at the times of one period")
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, T = ctx.xp, float(self.times[-1])
        s = ctx.t - T * floor(xp, ctx.t / T)
        return _interp.linear(xp, self.times, ctx.p["values"], s, clip=True)


class RepeatingSequenceStair(Block):
    """``y[k] = values[k mod n]`` at the hits ``t_k = offset + k period`` (Simulink's Repeating Sequence Stair).

    Parameters
    ----------
    values : array_like, shape (n,)
        The values of one cycle (Simulink's default ``[3, 1, 4, 2, 1]``); a declared parameter.
    period : float, default 1.0
        Sample period [s], > 0.
    offset : float, default 0.0
        Time of the first hit [s].
    name : str, optional
        Block name.

    Ports: ``y`` scalar, held between hits; no inputs. Sample time: discrete ``(period, offset)``.
    """

    def __init__(self, values: Any = (3.0, 1.0, 4.0, 2.0, 1.0), *, period: float = 1.0, offset: float = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        v = vector_argument(self, "values", values)
        declare_rate(self, scalar(self, "period", period, positive), offset)
        self._n = v.size
        self.declare_parameter("values", v, doc="the values of one cycle")
        self.declare_discrete_state((), initial=0.0)                  # the position in the cycle
        self.declare_output("y", (), self.calc_y, feedthrough=(), initial=self._first)
        self.declare_update(self.update)

    @staticmethod
    def _first(p: dict[str, np.ndarray]) -> np.ndarray:
        return p["values"][0]

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, v, k = ctx.xp, ctx.p["values"], ctx.z
        y = v[0]
        for j in range(1, self._n):
            y = xp.where(k > j - 0.5, v[j], y)
        return y

    def update(self, ctx: LocalContext) -> Any:
        """The next position, 0 after the last."""
        nxt = ctx.z + 1.0
        return ctx.xp.where(nxt > self._n - 0.5, 0.0 * nxt, nxt)
