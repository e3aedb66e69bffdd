"""The standard block library.

Sources (:mod:`.sources`): :class:`Constant`, :class:`Step`, :class:`Sine`, :class:`Clock`,
:class:`FromFunction`. Arithmetic (:mod:`.math_ops`): :class:`Gain`, :class:`Sum`,
:class:`Product`; a user callable (:mod:`.user_function`): :class:`Function`. Linear
dynamics (:mod:`.linear`): :class:`Integrator`, :class:`StateSpace`,
:class:`TransferFunction`. Nonlinear (:mod:`.nonlinear`): :class:`Saturation`. Sampled
(:mod:`.discrete`): :class:`ZeroOrderHold`, :class:`UnitDelay` (and the discrete
:class:`DiscreteStateSpace`, :class:`DiscreteTransferFunction` in :mod:`.linear`). Routing (:mod:`.routing`): :class:`Mux`,
:class:`Demux`.

Conventions
-----------
* Single-input/single-output blocks name their ports ``u`` and ``y``; variadic blocks
  (Sum, Product, Mux, Function) have inputs ``u0, u1, ...`` (``u`` when there is only
  one) and Demux outputs ``y0, y1, ...``.
* Every numeric argument that could be varied is a declared parameter (it lives in the
  context and can be swept); structural choices (shapes, signs, sample times) are fixed
  at construction.
* Every block is symbolic-capable (CasADi) except :class:`FromFunction` and
  :class:`Function` wrapping a callable without an ``xp`` parameter.
* Bad arguments raise :class:`~blocks.errors.ParameterError` (a wrong value) or
  :class:`~blocks.errors.DeclarationError` (a wrong structure, an unknown keyword)
  naming the block and the argument.
"""

from .discrete import UnitDelay, ZeroOrderHold
from .linear import DiscreteStateSpace, DiscreteTransferFunction, Integrator, StateSpace, TransferFunction
from .math_ops import Gain, Product, Sum
from .nonlinear import Saturation
from .routing import Demux, Mux
from .sources import Clock, Constant, FromFunction, Sine, Step
from .user_function import Function

__all__ = [
    "Constant", "Step", "Sine", "Clock", "FromFunction",
    "Gain", "Sum", "Product", "Function",
    "Integrator", "StateSpace", "TransferFunction",
    "Saturation", "ZeroOrderHold", "Mux", "Demux",
    "UnitDelay", "DiscreteStateSpace", "DiscreteTransferFunction",
]
