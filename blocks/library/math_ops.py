"""Memoryless arithmetic blocks: Gain, Sum, Product (all with direct feedthrough)."""

from __future__ import annotations

import operator
from typing import Any

from ..block import Block, LocalContext
from ..errors import DeclarationError, ParameterError
from ._common import block_shape, numeric, shape_is_open, variadic_names

__all__ = ["Gain", "Sum", "Product"]


class Gain(Block):
    """A matrix (or scalar) gain ``y = K @ u``.

    Parameters
    ----------
    K : array_like
        A matrix of shape ``(m, n)``: ``u`` has shape ``(n,)`` and ``y`` shape ``(m,)``.
        Or a scalar: ``y = K * u`` element-wise, with ``u`` and ``y`` of shape ``shape``.
        A 1-D ``K`` is refused as ambiguous (write ``K.reshape(1, -1)`` for a row gain or
        ``np.diag(K)`` for an element-wise one). Declared as parameter ``K``.
    shape, name
        Shape of ``u`` and ``y`` for a scalar ``K``; if not given, taken from what the block is
        wired to at ``build()`` (:mod:`blocks.shapes`; a scalar if nothing fixes it). For a
        matrix ``K`` it follows from ``K``, and if given must equal ``(n,)``; and the block's name.

    Ports: u : input, ``(n,)`` (matrix ``K``) or ``shape`` (scalar ``K``); y : output, ``(m,)`` (matrix ``K``)
    or ``shape`` (scalar ``K``); direct feedthrough from ``u``; Sample time: inherited (discrete after a hold,
    continuous after a plant).
    """

    def __init__(self, K: Any, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        k = numeric(self, "K", K)
        if k.ndim == 1 or k.ndim > 2:
            fix = ("pass K.reshape(1, -1) for a row gain (y of shape (1,)) or np.diag(K) for an element-wise gain"
                   if k.ndim == 1 else "give a scalar or a matrix")
            raise ParameterError(f"Gain '{self.name}': a {k.ndim}-D K of shape {k.shape} is ambiguous; {fix}",
                                 block=self.name, parameter="K")
        u_shape = y_shape = block_shape(self, () if shape is None else shape)
        if k.ndim == 2:
            u_shape, y_shape = (k.shape[1],), (k.shape[0],)
            if shape is not None and block_shape(self, shape) != u_shape:
                raise ParameterError(f"Gain '{self.name}': K of shape {k.shape} takes u of shape {u_shape}, "
                                     f"but shape={block_shape(self, shape)} was given; drop shape=",
                                     block=self.name, parameter="K")
        self.declare_parameter("K", k, doc="gain matrix, y = K @ u")
        self.declare_input("u", u_shape)
        self.declare_output("y", y_shape, self.calc_matrix_y if k.ndim else self.calc_scalar_y)
        if shape_is_open(shape, {"K": k}):
            self.declare_inferred_shape()

    def calc_matrix_y(self, ctx: LocalContext) -> Any:
        return ctx.p["K"] @ ctx.u["u"]

    def calc_scalar_y(self, ctx: LocalContext) -> Any:
        return ctx.p["K"] * ctx.u["u"]


def _operator_string(block: Block, text: Any, allowed: str, what: str) -> str:
    if not isinstance(text, str) or not text or any(c not in allowed for c in text):
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be a non-empty string of "
                               f"{' and '.join(repr(c) for c in allowed)} (one per input), got {text!r}",
                               block=block.name, parameter=what)
    return text


class Sum(Block):
    """A signed sum ``y = s0 * u0 + s1 * u1 + ...`` with ``s_i`` from ``signs``.

    Parameters
    ----------
    signs : str, default "++"
        One ``'+'`` or ``'-'`` per input, e.g. ``"+-"`` for ``y = u0 - u1``.
    shape, name
        Common shape of every input and of ``y``; if not given, taken from the wiring at
        ``build()`` (:mod:`blocks.shapes`; a scalar if nothing fixes it); and the block's name.

    Ports: u0, u1, ... : inputs, ``shape`` (a single input is named ``u``); y : output, ``shape``; direct
    feedthrough from every input; Sample time: inherited (discrete after a hold, continuous after a plant).
    """

    _direct, _inverse, _first_inverse = operator.add, operator.sub, operator.neg

    def __init__(self, signs: str = "++", shape: Any = None, *, name: str | None = None) -> None:
        super().__init__(name)
        self._terms = _declare_chain(self, _operator_string(self, signs, "+-", "signs"), "+", shape)

    def calc_y(self, ctx: LocalContext) -> Any:
        u = ctx.u
        first, direct = self._terms[0]
        y = u[first] if direct else self._first_inverse(u[first])
        for n, direct in self._terms[1:]:
            y = self._direct(y, u[n]) if direct else self._inverse(y, u[n])
        return y


class Product(Sum):
    """An element-wise product and quotient, e.g. ``ops="**/"`` gives ``y = u0 * u1 / u2``.

    A leading ``'/'`` means a reciprocal: ``ops="/"`` gives ``y = 1 / u``. A division by
    zero raises: the simulation stops with an error that names this block and the time,
    the result so far attached as ``err.result`` (a ``BlockRuntimeError`` for Python's
    ``ZeroDivisionError`` on a plain float, a ``NonFiniteError`` for numpy's ``inf``).

    Parameters
    ----------
    ops : str, default "**"
        One ``'*'`` or ``'/'`` per input.
    shape, name
        As for :class:`Sum`.

    Ports: ``u0, u1, ...`` (``u`` for one input) and ``y``, all of ``shape``; ``y`` has direct feedthrough from
    every input. Sample time: inherited.
    """

    _direct, _inverse = operator.mul, operator.truediv

    def __init__(self, ops: str = "**", shape: Any = None, *, name: str | None = None) -> None:
        Block.__init__(self, name)
        self._terms = _declare_chain(self, _operator_string(self, ops, "*/", "ops"), "*", shape)

    @staticmethod
    def _first_inverse(u: Any) -> Any:
        return 1.0 / u


def _declare_chain(block: Block, ops: str, positive: str, shape: Any) -> list[tuple[str, bool]]:
    """Declare inputs ``u0, u1, ...`` and output ``y`` of one shape; ``(port, op is positive)`` per input."""
    shp = block_shape(block, () if shape is None else shape)
    names = variadic_names("u", len(ops))
    for n in names:
        block.declare_input(n, shp)
    block.declare_output("y", shp, block.calc_y)
    if shape is None:
        block.declare_inferred_shape()
    return [(n, o == positive) for n, o in zip(names, ops)]
