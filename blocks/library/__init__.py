"""The standard block library.

Sources (:mod:`.sources`, :mod:`.waveforms`, :mod:`.noise`): :class:`Constant`, :class:`Step`,
:class:`Sine`, :class:`Clock`, :class:`FromFunction`, :class:`Ramp`, :class:`Pulse`,
:class:`Square`, :class:`Chirp`, :class:`RandomSource`, :class:`WhiteNoise`,
:class:`BandLimitedWhiteNoise`. Arithmetic (:mod:`.math_ops`, :mod:`.math_function`):
:class:`Gain`, :class:`Sum`, :class:`Product`, :class:`MathFunction`; a user callable
(:mod:`.user_function`): :class:`Function`. Linear dynamics (:mod:`.linear`):
:class:`Integrator`, :class:`StateSpace`, :class:`TransferFunction`. Control
(:mod:`.control`): :class:`PID`, :class:`LeadLag`, :class:`FirstOrderLowPass`,
:class:`Derivative`, :class:`StateFeedback`, :class:`LQR`. Delays (:mod:`.delays`):
:class:`TransportDelay`, :class:`VariableTransportDelay`. Nonlinear (:mod:`.nonlinear`,
:mod:`.memory`, :mod:`.selection`): :class:`Saturation`, :class:`DeadZone`,
:class:`Quantizer`, :class:`Abs`, :class:`Sign`, :class:`CoulombViscousFriction`,
:class:`Clamp`, :class:`RateLimiter`, :class:`Backlash`, :class:`Relay`, :class:`Switch`,
:class:`MinMax`. Tables and data (:mod:`.tables`): :class:`LookupTable1D`,
:class:`LookupTable2D`, :class:`FromData`. Sampled (:mod:`.discrete`): :class:`ZeroOrderHold`,
:class:`UnitDelay` (and the discrete :class:`DiscreteStateSpace`, :class:`DiscreteTransferFunction` in
:mod:`.linear`), :class:`DiscretePID`, :class:`DiscreteIntegrator`, :class:`KalmanFilter`
(:mod:`.discrete_control`). Routing (:mod:`.routing`): :class:`Mux`, :class:`Demux`.

Conventions
-----------
* Single-input/single-output blocks name their ports ``u`` and ``y``; variadic blocks
  (Sum, Product, Mux, Function) have inputs ``u0, u1, ...`` (``u`` when there is only
  one) and Demux outputs ``y0, y1, ...``.
* A block built without ``shape`` whose numeric arguments are scalars takes its shape from
  what it is wired to, resolved at ``build()`` (:mod:`blocks.shapes`); ``shape, name`` in a
  docstring mean this ``shape`` and the block's name.
* A memoryless block is a :class:`~blocks.library.feedthrough.FeedthroughBlock` (a source a
  :class:`~blocks.library.feedthrough.SourceBlock`): one
  ``calc``, its parameters declared with their checks (:mod:`blocks.checks`), its ports, shape
  and sample time from the base.
* Every numeric argument that could be varied is a declared parameter (it lives in the
  context and can be swept); structural choices (shapes, signs, sample times) are fixed
  at construction.
* Every block is symbolic-capable (CasADi) except :class:`FromFunction` and
  :class:`Function` wrapping a callable without an ``xp`` parameter.
* Bad arguments raise :class:`~blocks.errors.ParameterError` (a wrong value) or
  :class:`~blocks.errors.DeclarationError` (a wrong structure, an unknown keyword: the
  :class:`~blocks.Block` base checks every constructor's keywords) naming the block and the argument.
"""

from .control import LQR, PID, DiscreteLQR, Derivative, FirstOrderLowPass, LeadLag, StateFeedback
from .counters import Counter, DigitalClock
from .delays import TransportDelay, VariableTransportDelay
from .discrete_control import DiscreteIntegrator, DiscretePID, KalmanFilter
from .discrete import Memory, UnitDelay, ZeroOrderHold
from .discrete_filters import Delay, Difference, DiscreteDerivative, DiscreteFIR, TappedDelay
from .elementwise import Bias, Polynomial, ReciprocalSqrt, Rounding, SignedSqrt, UnaryMinus, WrapToZero
from .logic import (CombinatorialLogic, CompareToConstant, CompareToZero, DetectChange, DetectDecrease, DetectFallNegative,
                    DetectIncrease, DetectRisePositive, IntervalTest, LogicalOperator, RelationalOperator)
from .linear import SecondOrderIntegrator, DiscreteStateSpace, DiscreteTransferFunction, Integrator, StateSpace, TransferFunction
from .math_function import MathFunction
from .math_ops import Gain, Product, Sum
from .memory import Backlash, RateLimiter, RateLimiterDynamic, Relay
from .noise import BandLimitedWhiteNoise, RandomSource, WhiteNoise
from .reductions import DotProduct, ProductOfElements, SumOfElements
from .reshaping import MatrixMultiply, Reshape, Squeeze, Terminator, Transpose
from .nonlinear import DeadZoneDynamic, Abs, Clamp, CoulombViscousFriction, DeadZone, Quantizer, Saturation, Sign
from .routing import Demux, Mux
from .selection import MinMax, Switch
from .sequences import RepeatingSequence, RepeatingSequenceStair
from .sources import Clock, Constant, DiscreteSine, FromFunction, Sine, Step
from .switching import Assignment, ManualSwitch, MultiportSwitch, Selector
from .tables import FromData, LookupTable1D, LookupTable2D
from .user_function import Function
from .zero_pole import DiscreteZeroPole, ZeroPole
from .waveforms import Chirp, Pulse, Ramp, Sawtooth, Square

__all__ = [
    "Constant", "Step", "Sine", "Clock", "FromFunction", "Ramp", "Pulse", "Square", "Chirp",
    "RandomSource", "WhiteNoise", "BandLimitedWhiteNoise",
    "Gain", "Sum", "Product", "Function", "MathFunction",
    "Integrator", "StateSpace", "TransferFunction",
    "PID", "LeadLag", "FirstOrderLowPass", "Derivative", "StateFeedback", "LQR",
    "TransportDelay", "VariableTransportDelay",
    "Saturation", "DeadZone", "Quantizer", "Abs", "Sign", "CoulombViscousFriction", "Clamp",
    "RateLimiter", "Backlash", "Relay", "Switch", "MinMax",
    "LookupTable1D", "LookupTable2D", "FromData",
    "ZeroOrderHold", "Mux", "Demux",
    "UnitDelay", "DiscreteStateSpace", "DiscreteTransferFunction",
    "DiscretePID", "DiscreteIntegrator", "KalmanFilter",
    "Bias", "UnaryMinus", "Polynomial", "Rounding", "SignedSqrt", "ReciprocalSqrt", "WrapToZero",
    "DotProduct", "SumOfElements", "ProductOfElements", "Reshape", "Transpose", "Terminator",
    "Delay", "TappedDelay", "Difference", "DiscreteDerivative", "DiscreteFIR", "Counter", "DigitalClock",
    "Sawtooth", "RepeatingSequence", "RepeatingSequenceStair",
    "MultiportSwitch", "ManualSwitch", "Selector", "Assignment",
    "RelationalOperator", "LogicalOperator", "CompareToConstant", "CompareToZero", "IntervalTest",
    "DetectIncrease", "DetectDecrease", "DetectChange", "DetectRisePositive", "DetectFallNegative",
    "ZeroPole", "DiscreteZeroPole", "DiscreteLQR",
    "RateLimiterDynamic", "DeadZoneDynamic", "Squeeze", "MatrixMultiply", "DiscreteSine", "CombinatorialLogic",
    "SecondOrderIntegrator", "Memory",
]
