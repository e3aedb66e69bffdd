"""Discrete blocks with a memory of past inputs: Delay (N samples), TappedDelay, Difference,
DiscreteDerivative, DiscreteFIR.

Sample time: discrete ``(period, offset)`` when a period is given, else inherited from what feeds
the block (which must then be discrete). At a hit ``t_k`` the output is computed from the stored
samples (and, with direct feedthrough, from ``u(t_k)``); after every output of the instant the
update stores ``u(t_k)``. Between hits the output is held. Nothing switches: the blocks are linear,
and ``blocks.linearize`` gives their transfer functions in ``z`` exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..checks import all_of, at_least, integer
from ..errors import DeclarationError
from ._common import Param, declare_shaped, numeric, parameter_value, scalar, vector_argument
from .discrete import declare_rate

__all__ = ["Delay", "TappedDelay", "Difference", "DiscreteDerivative", "DiscreteFIR"]


def _length(block: Block, what: str, value: Any) -> int:
    return int(scalar(block, what, value, all_of(at_least(1), integer)))


class Delay(Block):
    """An N-sample delay ``y[k] = u[k - n]`` (Simulink's Delay, ``z^-n``); ``y[k] = x0`` for ``k < n``.

    Parameters
    ----------
    n : int, default 1
        Delay length in samples, >= 1.
    period, offset : float, optional
        Sample period [s], default inherited from the block driving ``u``; time of the first hit [s] (default
        0, with a period only).
    x0 : array_like, default 0.0
        Output of the first ``n`` hits (a scalar or one value per element of ``u``).
    shape, name
        Shape of ``u`` and ``y``, a scalar or a vector (``shape``, that of ``x0`` or the wiring's); the
        block's name.

    Ports: ``u``, ``y`` of ``shape``; no direct feedthrough (it breaks algebraic loops).
    """

    def __init__(self, n: int = 1, *, period: float | None = None, offset: float = 0.0, x0: Any = 0.0,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        self.n = _length(self, "n", n)
        declare_rate(self, period, offset)
        values = {"x0": Param(x0, "output of the first n hits")}
        shp = declare_shaped(self, shape, values)
        if len(shp) > 1:
            raise DeclarationError(f"Delay '{self.name}': u must be a scalar or a vector, got shape {shp}",
                                   block=self.name, port="u")
        self._size = int(np.prod(shp)) if shp else 1
        self.declare_discrete_state((self.n * self._size,), initial=self._initial_line)
        self.declare_output("y", shp, self.calc_y, feedthrough=(), initial=parameter_value("x0"))
        self.declare_update(self.update)
        if shape is None and np.ndim(x0) == 0:
            self.declare_inferred_shape()

    def _initial_line(self, p: dict[str, np.ndarray]) -> np.ndarray:
        return np.tile(np.ravel(np.broadcast_to(p["x0"], self.input_ports["u"].shape)), self.n)

    def calc_y(self, ctx: LocalContext) -> Any:
        """The oldest stored sample."""
        oldest = ctx.z[:self._size]
        return oldest[0] if self.input_ports["u"].shape == () else oldest

    def update(self, ctx: LocalContext) -> Any:
        """Shift the line by one and store this hit's input."""
        u = ctx.u["u"]
        if self.input_ports["u"].shape == ():
            u = ctx.xp.stack([u]) if ctx.xp.symbolic else np.array([u], dtype=float)
        if self.n == 1:
            return u
        return ctx.xp.concat([ctx.z[self._size:], u])


class TappedDelay(Block):
    """The last ``n`` samples of a scalar ``u``: ``y[k] = [u[k-n], ..., u[k-2], u[k-1]]`` (Simulink's Tapped Delay).

    Oldest first, as Simulink's default ("Order output vector starting with: Oldest"); ``x0`` before
    the line fills.

    Parameters
    ----------
    n : int
        Number of taps, >= 1.
    period, offset : float, optional
        Sample period [s] (default inherited) and time of the first hit [s] (0; with a period only).
    x0 : float, default 0.0
        The initial content of every tap.
    name : str, optional
        Block name.

    Ports: ``u`` scalar; ``y`` of shape ``(n,)``, no direct feedthrough.
    """

    def __init__(self, n: int, *, period: float | None = None, offset: float = 0.0, x0: float = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.n = _length(self, "n", n)
        declare_rate(self, period, offset)
        self.declare_parameter("x0", scalar(self, "x0", x0), doc="initial content of every tap")
        self.declare_input("u", ())
        self.declare_discrete_state((self.n,), initial=self._initial_line)
        self.declare_output("y", (self.n,), self.calc_y, feedthrough=(), initial=self._initial_line)
        self.declare_update(self.update)

    def _initial_line(self, p: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(self.n, float(p["x0"]))

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.z

    def update(self, ctx: LocalContext) -> Any:
        """Drop the oldest tap, append this hit's input."""
        u = ctx.u["u"]
        new = ctx.xp.stack([u]) if ctx.xp.symbolic else np.array([u], dtype=float)
        return new if self.n == 1 else ctx.xp.concat([ctx.z[1:], new])


class Difference(Block):
    """``y[k] = u[k] - u[k-1]`` (Simulink's Difference, ``1 - z^-1``); ``u[-1] = x0``.

    Parameters
    ----------
    period, offset : float, optional
        Sample period [s] (default inherited) and time of the first hit [s] (0; with a period only).
    x0 : array_like, default 0.0
        The input before the first hit.
    shape, name
        Shape of ``u`` and ``y`` (``shape``, that of ``x0`` or the wiring's); the block's name.

    Ports: ``u``, ``y`` of ``shape``; direct feedthrough.
    """

    def __init__(self, *, period: float | None = None, offset: float = 0.0, x0: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        declare_rate(self, period, offset)
        values = {"x0": Param(x0, "input before the first hit")}
        shp = declare_shaped(self, shape, values)
        self.declare_discrete_state(shp, initial=parameter_value("x0"))
        self.declare_output("y", shp, self.calc_y, feedthrough=("u",))
        self.declare_update(self.update)
        if shape is None and np.ndim(x0) == 0:
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.u["u"] - ctx.z

    def update(self, ctx: LocalContext) -> Any:
        """Store this hit's input."""
        return ctx.u["u"]


class DiscreteDerivative(Difference):
    """``y[k] = K (u[k] - u[k-1]) / T`` (Simulink's Discrete Derivative, ``K (z - 1) / (T z)``).

    Parameters
    ----------
    K : array_like, default 1.0
        Gain (unit of ``y`` per unit of ``u`` per second).
    period : float
        Sample period ``T`` [s], > 0 (the difference is divided by it).
    offset : float, default 0.0
        Time of the first hit [s].
    x0 : array_like, default 0.0
        The input before the first hit (Simulink's "initial condition for previous weighted input"
        divided by ``K / T``).
    shape, name
        Shape of ``u`` and ``y``; the block's name.

    Ports: ``u``, ``y`` of ``shape``; direct feedthrough. Sample time: discrete ``(period, offset)``.
    """

    def __init__(self, K: Any = 1.0, *, period: float, offset: float = 0.0, x0: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(period=period, offset=offset, x0=x0, shape=shape, name=name)
        self.declare_parameter("K", numeric(self, "K", K) * np.ones(self.input_ports["u"].shape), doc="gain")

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.p["K"] * (ctx.u["u"] - ctx.z) / self.period


class DiscreteFIR(Block):
    """A finite impulse response filter ``y[k] = sum_i b[i] u[k-i]`` for ``i = 0..m`` (Simulink's Discrete FIR Filter).

    ``scipy.signal.lfilter(b, [1.0], u)`` computes the same sequence (from a zero initial state).

    Parameters
    ----------
    coefficients : array_like, shape (m + 1,)
        The numerator ``b``, the coefficient of ``u[k]`` first; a declared parameter.
    period, offset : float, optional
        Sample period [s] (default inherited) and time of the first hit [s] (0; with a period only).
    name : str, optional
        Block name.

    Ports: ``u``, ``y`` scalars; direct feedthrough from ``u`` (through ``b[0]``).
    """

    def __init__(self, coefficients: Any, *, period: float | None = None, offset: float = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        b = vector_argument(self, "coefficients", coefficients)
        declare_rate(self, period, offset)
        self._m = b.size - 1
        self.declare_parameter("coefficients", b, doc="numerator b, the coefficient of u[k] first")
        self.declare_input("u", ())
        self.declare_discrete_state((max(self._m, 1),), initial=0.0)
        self.declare_output("y", (), self.calc_y, feedthrough=("u",))
        self.declare_update(self.update)

    def calc_y(self, ctx: LocalContext) -> Any:
        """``b[0] u[k]`` plus the stored ``u[k-1], ..., u[k-m]`` (newest first in the state) weighted."""
        b, y = ctx.p["coefficients"], ctx.p["coefficients"][0] * ctx.u["u"]
        for i in range(self._m):
            y = y + b[i + 1] * ctx.z[i]
        return y

    def update(self, ctx: LocalContext) -> Any:
        """Store ``u[k]`` as the newest past sample."""
        u = ctx.u["u"]
        new = ctx.xp.stack([u]) if ctx.xp.symbolic else np.array([u], dtype=float)
        if self._m <= 1:
            return new if self._m == 1 else ctx.z
        return ctx.xp.concat([new, ctx.z[:self._m - 1]])

