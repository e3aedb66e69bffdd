"""Blocks that reduce a signal to a scalar: DotProduct, SumOfElements, ProductOfElements.

Memoryless, direct feedthrough, sample time inherited, symbolic. The inputs take their shape from
``shape=`` or the wiring; the output ``y`` is a scalar.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ._common import declare_shaped

__all__ = ["DotProduct", "SumOfElements", "ProductOfElements"]


class _Reduction(Block):
    inputs: tuple[str, ...] = ("u",)

    def __init__(self, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        declare_shaped(self, shape, {}, self.inputs)
        self.declare_output("y", (), self.calc_y)
        if shape is None:
            self.declare_inferred_shape(self.inputs)

    def calc_y(self, ctx: LocalContext) -> Any:
        raise NotImplementedError


class DotProduct(_Reduction):
    """``y = sum_i u0[i] u1[i]``, a scalar (Simulink's Dot Product, real signals).

    Parameters
    ----------
    shape, name
        Shape of ``u0`` and ``u1`` (the wiring's when not given; a matrix is summed over every
        element); the block's name.

    Ports: ``u0``, ``u1`` of ``shape``; ``y`` scalar with direct feedthrough. Sample time: inherited.
    """

    inputs = ("u0", "u1")

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.xp.sum(ctx.u["u0"] * ctx.u["u1"])


class SumOfElements(_Reduction):
    """``y = sum_i u[i]``, a scalar (Simulink's Sum of Elements); a scalar ``u`` passes through.

    Parameters
    ----------
    shape, name
        Shape of ``u`` (the wiring's when not given); the block's name.

    Ports: ``u`` of ``shape``, ``y`` scalar; direct feedthrough. Sample time: inherited.
    """

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.xp.sum(ctx.u["u"])


class ProductOfElements(_Reduction):
    """``y = prod_i u[i]``, a scalar (Simulink's Product of Elements).

    Parameters
    ----------
    shape, name
        Shape of ``u`` (the wiring's when not given); the block's name.

    Ports: ``u`` of ``shape``, ``y`` scalar, direct feedthrough; sample time inherited.
    """

    def calc_y(self, ctx: LocalContext) -> Any:
        u, shape = ctx.u["u"], self.input_ports["u"].shape
        if shape == ():
            return u
        n = int(np.prod(shape))
        flat = ctx.xp.reshape(u, (n,))
        y = flat[0]
        for i in range(1, n):
            y = y * flat[i]
        return y
