"""Routing by index: MultiportSwitch, ManualSwitch, Selector, Assignment.

Memoryless, direct feedthrough, sample time inherited, symbolic (a switch computes every branch and
selects with ``xp.where``; its Jacobian is the selected branch's). A switch's output jumps where the
control crosses a boundary; no event is declared (sample the control, or give an adaptive solver a
``max_step``).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..block import Block, LocalContext
from ..checks import in_range
from ..errors import DeclarationError
from ._common import Param, block_shape, declare_shaped, floor

__all__ = ["MultiportSwitch", "ManualSwitch", "Selector", "Assignment"]


class MultiportSwitch(Block):
    """Pass the data input chosen by the control: ``y = u[k]`` for ``k = floor(c)`` (Simulink's Multiport Switch).

    One-based, as Simulink's default: control ``c`` in ``[1, 2)`` passes ``u1``, in ``[2, 3)`` ``u2``, and
    so on. A control below 1 passes ``u1`` and one at or above ``n_data`` passes the last input
    (Simulink stops with an error there; here the ends are held, say so if you rely on it).

    Parameters
    ----------
    n_data : int, default 2
        Number of data inputs, >= 1.
    shape, name
        Shape of the data inputs and of ``y`` (the wiring's when not given); the block's name.

    Ports: ``c`` scalar (the control), ``u1 ... u<n_data>`` and ``y`` of ``shape``; direct feedthrough from
    all. Sample time: inherited.
    """

    def __init__(self, n_data: int = 2, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        if not isinstance(n_data, (int, np.integer)) or isinstance(n_data, bool) or n_data < 1:
            raise DeclarationError(f"MultiportSwitch '{self.name}': n_data must be an int >= 1, got {n_data!r}",
                                   block=self.name, parameter="n_data")
        self.declare_input("c", ())
        self._data = [f"u{i}" for i in range(1, int(n_data) + 1)]
        self.declare_output("y", declare_shaped(self, shape, {}, self._data), self.calc_y)
        if shape is None:
            self.declare_inferred_shape(self._data + ["y"])

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u = ctx.xp, ctx.u
        k = floor(xp, u["c"])
        y = u[self._data[-1]]
        for i in range(len(self._data) - 1, 0, -1):       # from the last port down: y = u_i where k <= i
            y = xp.where(k <= i, u[self._data[i - 1]], y)
        return y


class ManualSwitch(Block):
    """``y = u0`` or ``y = u1`` by the parameter ``position`` (Simulink's Manual Switch, set before a run).

    ``position`` is a declared parameter, so a sweep or a context flips it without rebuilding.

    Parameters
    ----------
    position : int, default 0
        0 passes ``u0``, 1 passes ``u1``.
    shape, name
        Shape of ``u0``, ``u1`` and ``y`` (the wiring's when not given); the block's name.

    Ports: ``u0``, ``u1``, ``y`` of ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, position: int = 0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        shp = declare_shaped(self, shape, {"position": Param(position, "0: u0, 1: u1", in_range(0, 1), scalar=True)},
                             ("u0", "u1"))
        self.declare_output("y", shp, self.calc_y)
        if shape is None:
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.xp.where(ctx.p["position"] > 0.5, ctx.u["u1"], ctx.u["u0"])


def _indices(block: Block, indices: Any, size: int, what: str) -> list[int]:
    if isinstance(indices, (int, np.integer)):
        indices = [indices]
    try:
        out = [int(i) for i in indices]
    except (TypeError, ValueError):
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be a sequence of ints, got "
                               f"{indices!r}", block=block.name, parameter=what) from None
    bad = [i for i in out if not 0 <= i < size]
    if not out or bad:
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be non-empty, each in "
                               f"[0, {size - 1}] (zero-based), got {out}", block=block.name, parameter=what)
    return out


class Selector(Block):
    """``y = u[indices]``: elements of a vector, in the order given (Simulink's Selector, zero-based here).

    Parameters
    ----------
    indices : sequence of int
        Zero-based positions in ``u`` (repeats allowed).
    size : int
        Length of ``u``.
    name : str, optional
        Block name.

    Ports: ``u`` of ``(size,)``, ``y`` of ``(len(indices),)``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, indices: Sequence[int], size: int, *, name: str | None = None) -> None:
        super().__init__(name)
        n = block_shape(self, size, "size")
        self.indices = _indices(self, indices, int(np.prod(n)), "indices")
        self.declare_input("u", n)
        self.declare_output("y", (len(self.indices),), self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        return ctx.xp.stack([u[i] for i in self.indices])


class Assignment(Block):
    """``y = u0`` with ``y[indices[j]] = u1[j]`` (Simulink's Assignment, zero-based here).

    Parameters
    ----------
    indices : sequence of int
        Zero-based distinct positions of ``y`` written from ``u1``.
    size : int
        Length of ``u0`` and ``y``.
    name : str, optional
        Block name.

    Ports: ``u0``, ``y`` of ``(size,)``; ``u1`` of ``(len(indices),)``; direct feedthrough from both.
    Sample time: inherited.
    """

    def __init__(self, indices: Sequence[int], size: int, *, name: str | None = None) -> None:
        super().__init__(name)
        n = int(np.prod(block_shape(self, size, "size")))
        self.indices = _indices(self, indices, n, "indices")
        if len(set(self.indices)) != len(self.indices):
            raise DeclarationError(f"Assignment '{self.name}': indices must be distinct, got {self.indices}",
                                   block=self.name, parameter="indices")
        self._source = {i: j for j, i in enumerate(self.indices)}
        self.declare_input("u0", (n,))
        self.declare_input("u1", (len(self.indices),))
        self.declare_output("y", (n,), self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        u0, u1 = ctx.u["u0"], ctx.u["u1"]
        n = self.input_ports["u0"].shape[0]
        return ctx.xp.stack([u1[self._source[i]] if i in self._source else u0[i] for i in range(n)])
