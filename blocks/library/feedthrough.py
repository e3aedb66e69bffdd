"""The base of the library's memoryless blocks: an output that is a pure function of the inputs.

A :class:`FeedthroughBlock` subclass writes one method, ``calc(ctx)``, and names its inputs in the
class attribute ``inputs``; the base declares the parameters (broadcast to one shape, each with its
check), the inputs and the output ``y`` of that shape with direct feedthrough from every input, and
the inferred shape (from the wiring at ``build()``) when neither ``shape=`` nor a parameter fixes it.
The sample time is inherited: the block computes at the rate of what feeds it. With ``inputs = ()``
the output is a function of time and the parameters, a source (sample time continuous).

Collimator's ``FeedthroughBlock`` and Drake's ``VectorSystem`` with only an output are the same idea.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..block import Block, LocalContext
from ._common import Param, declare_shaped, shape_is_open

__all__ = ["FeedthroughBlock", "SourceBlock", "Param"]


class FeedthroughBlock(Block):
    """A block whose output ``y`` is a pure function of its inputs and parameters: ``y = calc(ctx)``.

    Subclasses set ``inputs`` (default ``("u",)``) and implement :meth:`calc`; one with parameters
    has a constructor that passes them on as :class:`Param` entries::

        class Bias(FeedthroughBlock):
            def __init__(self, bias=0.0, *, shape=None, name=None):
                super().__init__(shape=shape, name=name, _parameters={"bias": Param(bias, "added")})

            def calc(self, ctx):
                return ctx.u["u"] + ctx.p["bias"]

    Parameters
    ----------
    shape, name
        Shape of every input and of ``y``; default: the broadcast shape of the parameters, or for
        scalar parameters the shape of what the block is wired to (resolved at ``build()``, a
        scalar if nothing fixes it); and the block's name.
    _parameters : mapping of str to Param, optional
        The subclass's parameters, declared in this order (a relation after what it reads).

    Ports: inputs : the names in ``inputs``, each ``shape``; y : output, ``shape``; direct feedthrough from
    every input; Sample time: inherited (continuous for a block without inputs).
    """

    inputs: tuple[str, ...] = ("u",)

    def __init__(self, *, shape: Any = None, name: str | None = None,
                 _parameters: Mapping[str, Param] | None = None) -> None:
        super().__init__(name)
        parameters = dict(_parameters or {})
        self.declare_output("y", declare_shaped(self, shape, parameters, self.inputs), self.calc)
        if shape_is_open(shape, parameters):
            self.declare_inferred_shape()

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of ``y`` (and of every input)."""
        return self.output_ports["y"].shape

    def calc(self, ctx: LocalContext) -> Any:
        """The output ``y`` from ``ctx.u`` (and ``ctx.p``, ``ctx.t``), on both backends (``ctx.xp``)."""
        raise NotImplementedError(f"{type(self).__name__} is a FeedthroughBlock without a calc()")


class SourceBlock(FeedthroughBlock):
    """A block without inputs whose output ``y`` is a function of time and its parameters: ``y = calc(ctx)``.

    As :class:`FeedthroughBlock` with ``inputs = ()``; its sample time is continuous.

    Parameters
    ----------
    shape, name
        Shape of ``y``; default: the broadcast shape of the parameters, or for scalar parameters
        the shape of what the block feeds (resolved at ``build()``); and the block's name.
    _parameters : mapping of str to Param, optional
        The subclass's parameters.
    """

    inputs = ()
