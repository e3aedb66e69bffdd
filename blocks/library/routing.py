"""Signal routing: Mux (concatenate inputs into one vector) and Demux (split a vector).

Matrices are flattened and rebuilt in row-major (numpy) order on both backends, so
``Demux`` undoes ``Mux`` for the same list of shapes.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Sequence

import numpy as np

from ..block import Block, LocalContext
from ._common import shapes_argument, variadic_names

__all__ = ["Mux", "Demux"]


def _size(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape)) if shape else 1


class Mux(Block):
    """Concatenate the inputs, flattened, into one vector ``y = [u0; u1; ...]``.

    Parameters
    ----------
    shapes : int or sequence of shapes
        One shape per input (an int ``n`` means ``(n,)``, ``()`` a scalar); an int ``k``
        alone means ``k`` scalar inputs.
    name : str, optional
        Block name.

    Ports: u0, u1, ... : inputs, ``shapes[i]`` (a single input is named ``u``); y : output, ``(sum of input
    sizes,)``; direct feedthrough from every input; Sample time: inherited.
    """

    def __init__(self, shapes: int | Sequence[Any], *, name: str | None = None) -> None:
        super().__init__(name)
        shps = shapes_argument(self, shapes, "shapes")
        names = variadic_names("u", len(shps))
        for n, s in zip(names, shps):
            self.declare_input(n, s)
        # (name, shape); vectors pass unchanged, scalars and matrices are flattened
        self._parts = list(zip(names, shps))
        self._all_vectors = all(len(s) == 1 for s in shps)
        self.declare_output("y", (sum(_size(s) for s in shps),), self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        u, xp = ctx.u, ctx.xp
        if xp.symbolic:
            # a CasADi column vertcats as is; xp.reshape flattens a matrix row-major on both backends
            return xp.concat([u[n] if len(s) < 2 else xp.reshape(u[n], (_size(s),)) for n, s in self._parts])
        if self._all_vectors:
            return np.concatenate([u[n] for n, _ in self._parts])
        return np.concatenate([np.ravel(u[n]) for n, _ in self._parts])


class Demux(Block):
    """Split a vector into consecutive pieces ``y0, y1, ...`` of the given shapes.

    Parameters
    ----------
    sizes : int or sequence of shapes
        One shape per output (an int ``n`` means a vector ``(n,)``, ``()`` a scalar,
        ``(r, c)`` a matrix filled row-major); an int ``k`` alone means ``k`` scalars.
    name : str, optional
        Block name.

    Ports: u : input, ``(sum of output sizes,)``; y0, y1, ... : outputs, ``sizes[i]`` (a single output is
    named ``y``); direct feedthrough; Sample time: inherited.
    """

    def __init__(self, sizes: int | Sequence[Any], *, name: str | None = None) -> None:
        super().__init__(name)
        shps = shapes_argument(self, sizes, "sizes")
        self.declare_input("u", (sum(_size(s) for s in shps),))
        start = 0
        for n, s in zip(variadic_names("y", len(shps)), shps):
            stop = start + _size(s)
            self.declare_output(n, s, partial(self._piece, start, stop, s))
            start = stop

    def _piece(self, start: int, stop: int, shape: tuple[int, ...], ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        if len(shape) == 0:
            return u[start]
        if len(shape) == 1:
            return u[start:stop]
        return ctx.xp.reshape(u[start:stop], shape)
