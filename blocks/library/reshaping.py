"""Blocks that change a signal's shape, not its values: Reshape, Transpose; and the Terminator sink.

Memoryless, direct feedthrough, sample time inherited, symbolic. Elements are read in row-major
(C, numpy) order on every path.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError
from ._common import block_shape, declare_shaped

__all__ = ["Reshape", "Squeeze", "Transpose", "MatrixMultiply", "Terminator"]


class Reshape(Block):
    """``y = reshape(u, out_shape)`` in row-major order (numpy's ``reshape``; Simulink's Reshape).

    Parameters
    ----------
    out_shape : int or tuple of int
        Shape of ``y``: ``()`` for a one-element input, ``(n,)`` a vector, ``(m, n)`` a matrix.
    shape, name
        Shape of ``u`` (the wiring's when not given, ``(size of out_shape,)`` before it is known);
        the block's name.

    Ports: ``u`` of ``shape``, ``y`` of ``out_shape`` (the same number of elements); direct feedthrough.
    Sample time: inherited.
    """

    def __init__(self, out_shape: Any, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        self.out_shape = block_shape(self, out_shape, "out_shape")
        n = int(np.prod(self.out_shape))
        shp = declare_shaped(self, (n,) if shape is None else shape, {})
        if int(np.prod(shp)) != n:
            raise DeclarationError(f"Reshape '{self.name}': u of shape {shp} has {int(np.prod(shp))} elements, "
                                   f"out_shape {self.out_shape} has {n}", block=self.name, port="u")
        self.declare_output("y", self.out_shape, self.calc_y)
        if shape is None:
            self.declare_inferred_shape(("u",), default=(n,))

    def calc_y(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        if self.out_shape == ():
            return u if ctx.xp.symbolic else np.reshape(u, ())
        return ctx.xp.reshape(u, self.out_shape)


class Squeeze(Reshape):
    """Drop the dimensions of length 1: ``(1, n)`` and ``(n, 1)`` become ``(n,)``, ``(1,)`` and ``(1, 1)`` a scalar.

    Parameters
    ----------
    shape : int or tuple of int
        Shape of ``u``.
    name : str, optional
        Block name.

    Ports: ``u`` of ``shape``; ``y`` of ``shape`` without its 1s; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, shape: Any, *, name: str | None = None) -> None:
        Block.__init__(self, name)
        shp = block_shape(self, shape)
        super().__init__(tuple(d for d in shp if d != 1), shape=shp, name=self.name)


class MatrixMultiply(Block):
    """The matrix product ``y = u0 @ u1`` (Simulink's Product in "Matrix(*)" mode).

    Parameters
    ----------
    left, right : tuple of int
        Shapes of ``u0`` ``(m, k)`` and ``u1`` ``(k, n)`` or ``(k,)`` (a vector: ``y`` is ``(m,)``).
    name : str, optional
        Block name.

    Ports: ``u0`` of ``left``, ``u1`` of ``right``, ``y`` of ``(m, n)`` or ``(m,)``; direct feedthrough.
    Sample time: inherited.
    """

    def __init__(self, left: Any, right: Any, *, name: str | None = None) -> None:
        super().__init__(name)
        a, b = block_shape(self, left, "left"), block_shape(self, right, "right")
        if len(a) != 2 or len(b) not in (1, 2) or a[1] != b[0]:
            raise DeclarationError(f"MatrixMultiply '{self.name}': left {a} and right {b} do not multiply; left must "
                                   f"be (m, k) and right (k, n) or (k,)", block=self.name, port="u1")
        self.declare_input("u0", a)
        self.declare_input("u1", b)
        self.declare_output("y", (a[0],) + b[1:], self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.u["u0"] @ ctx.u["u1"]


class Transpose(Block):
    """``y = u^T`` of a matrix ``u`` (Simulink's Math Function "transpose"); a vector ``(n,)`` becomes a row ``(1, n)``.

    Parameters
    ----------
    shape : int or tuple of int
        Shape of ``u``: ``(m, n)`` or ``(n,)``.
    name : str, optional
        Block name.

    Ports: ``u`` of ``shape``; ``y`` of ``(n, m)`` (``(1, n)`` for a vector); direct feedthrough.
    Sample time: inherited.
    """

    def __init__(self, shape: Any, *, name: str | None = None) -> None:
        super().__init__(name)
        shp = block_shape(self, shape)
        if len(shp) == 0:
            raise DeclarationError(f"Transpose '{self.name}': shape must be a vector or a matrix, got ()",
                                   block=self.name, port="u")
        self.declare_input("u", shp)
        self.declare_output("y", (1, shp[0]) if len(shp) == 1 else (shp[1], shp[0]), self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        if ctx.xp.symbolic:
            import casadi as ca
            return ca.transpose(u)
        return u.reshape(1, -1) if u.ndim == 1 else u.T


class Terminator(Block):
    """A sink that ends a signal nobody reads (Simulink's Terminator): no output, nothing computed.

    An unconnected output is fine in this library; the Terminator says in the diagram that it is on
    purpose, and its input is recorded like any other signal's source.

    Parameters
    ----------
    shape, name
        Shape of ``u`` (the wiring's when not given); the block's name.

    Ports: ``u`` of ``shape``, no outputs. Sample time: inherited.
    """

    def __init__(self, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        declare_shaped(self, shape, {})
        if shape is None:
            self.declare_inferred_shape()
