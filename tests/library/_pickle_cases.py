"""One small instance of every class of ``blocks.library`` (module-level, so a fresh process can rebuild the
callables the user-function blocks wrap), and the diagram that drives it from sine sources."""

from __future__ import annotations

import numpy as np

import blocks
from blocks import library as L


def wave(t, xp):
    """A source function of time (symbolic-capable: it takes ``xp``)."""
    return xp.sin(3.0 * t) + 0.5


def square_plus(u0, u1, xp):
    """A user function of two inputs."""
    return u0 * u0 + u1


def _ss():
    import control as ct
    return ct.ss([[-1.0, 0.5], [0.0, -2.0]], [[1.0], [0.5]], [[1.0, 0.0]], [[0.0]])


def _dss():
    import control as ct
    return ct.ss([[0.9, 0.1], [0.0, 0.8]], [[0.0], [0.1]], [[1.0, 0.0]], [[0.0]], 0.01)


CASES = {
    "Constant": lambda: L.Constant(1.5), "Step": lambda: L.Step(0.2), "Sine": lambda: L.Sine(2.0, 1.5),
    "Clock": lambda: L.Clock(), "FromFunction": lambda: L.FromFunction(wave), "Ramp": lambda: L.Ramp(2.0),
    "Pulse": lambda: L.Pulse(1.0, 0.2), "Square": lambda: L.Square(1.0, 3.0), "Chirp": lambda: L.Chirp(1.0, 0.5, 5.0, 1.0),
    "RandomSource": lambda: L.RandomSource("uniform", period=0.02), "WhiteNoise": lambda: L.WhiteNoise(0.5, period=0.02),
    "BandLimitedWhiteNoise": lambda: L.BandLimitedWhiteNoise(0.01, period=0.02),
    "Gain": lambda: L.Gain(2.5), "Sum": lambda: L.Sum("+-"), "Product": lambda: L.Product("*/"),
    "Function": lambda: L.Function(square_plus, 2), "MathFunction": lambda: L.MathFunction("atan2"),
    "Integrator": lambda: L.Integrator(x0=0.3), "StateSpace": lambda: L.StateSpace(_ss()),
    "TransferFunction": lambda: L.TransferFunction(__import__("control").tf([2.0], [1.0, 3.0, 2.0])),
    "PID": lambda: L.PID(2.0, 1.0, 0.1, lower=-1.0, upper=1.0), "LeadLag": lambda: L.LeadLag(2.0, 0.5, 0.1),
    "FirstOrderLowPass": lambda: L.FirstOrderLowPass(0.2), "Derivative": lambda: L.Derivative(50.0),
    "StateFeedback": lambda: L.StateFeedback([[1.0, 2.0]], reference=True),
    "LQR": lambda: L.LQR(_ss(), np.eye(2), [[1.0]]),
    "TransportDelay": lambda: L.TransportDelay(0.05, period=0.01),
    "VariableTransportDelay": lambda: L.VariableTransportDelay(0.1, period=0.01),
    "Saturation": lambda: L.Saturation(-0.5, 0.5), "DeadZone": lambda: L.DeadZone(-0.2, 0.2),
    "Quantizer": lambda: L.Quantizer(0.25), "Abs": lambda: L.Abs(), "Sign": lambda: L.Sign(),
    "CoulombViscousFriction": lambda: L.CoulombViscousFriction(1.0, 0.5), "Clamp": lambda: L.Clamp(),
    "RateLimiter": lambda: L.RateLimiter(2.0, period=0.01), "Backlash": lambda: L.Backlash(0.3, period=0.01),
    "Relay": lambda: L.Relay(period=0.01), "Switch": lambda: L.Switch(0.0), "MinMax": lambda: L.MinMax("max", 2),
    "LookupTable1D": lambda: L.LookupTable1D([-1.0, 0.0, 1.0], [0.0, 1.0, 4.0]),
    "LookupTable2D": lambda: L.LookupTable2D([-1.0, 1.0], [-1.0, 1.0], [[0.0, 1.0], [2.0, 3.0]]),
    "FromData": lambda: L.FromData([0.0, 0.5, 1.0], [0.0, 1.0, -1.0]),
    "ZeroOrderHold": lambda: L.ZeroOrderHold(0.05), "Mux": lambda: L.Mux(2), "Demux": lambda: L.Demux(2),
    "UnitDelay": lambda: L.UnitDelay(0.05), "DiscreteStateSpace": lambda: L.DiscreteStateSpace(
        [[0.9]], [[0.1]], [[1.0]], [[0.0]], 0.01),
    "DiscreteTransferFunction": lambda: L.DiscreteTransferFunction([0.1], [1.0, -0.9], 0.01),
    "DiscretePID": lambda: L.DiscretePID(2.0, 1.0, 0.05, period=0.01),
    "DiscreteIntegrator": lambda: L.DiscreteIntegrator(2.0, period=0.01),
    "KalmanFilter": lambda: L.KalmanFilter(_dss(), QN=np.eye(2) * 0.01, RN=[[0.1]]),
    "Bias": lambda: L.Bias(0.5), "UnaryMinus": lambda: L.UnaryMinus(), "Polynomial": lambda: L.Polynomial([1.0, -2.0, 0.5]),
    "Rounding": lambda: L.Rounding("round"), "SignedSqrt": lambda: L.SignedSqrt(),
    "ReciprocalSqrt": lambda: L.ReciprocalSqrt(), "WrapToZero": lambda: L.WrapToZero(0.5),
    "DotProduct": lambda: L.DotProduct(shape=2), "SumOfElements": lambda: L.SumOfElements(shape=2),
    "ProductOfElements": lambda: L.ProductOfElements(shape=2), "Reshape": lambda: L.Reshape((1, 2), shape=2),
    "Transpose": lambda: L.Transpose((2,)), "Terminator": lambda: L.Terminator(),
    "Delay": lambda: L.Delay(2, period=0.05), "TappedDelay": lambda: L.TappedDelay(3, period=0.05),
    "Difference": lambda: L.Difference(period=0.05), "DiscreteDerivative": lambda: L.DiscreteDerivative(0.5, period=0.05),
    "DiscreteFIR": lambda: L.DiscreteFIR([0.5, 0.3, 0.2], period=0.05), "Counter": lambda: L.Counter(0.05, limit=3),
    "DigitalClock": lambda: L.DigitalClock(0.05), "Sawtooth": lambda: L.Sawtooth(1.0, 4.0),
    "RepeatingSequence": lambda: L.RepeatingSequence([0.0, 0.1, 0.2], [0.0, 1.0, -1.0]),
    "RepeatingSequenceStair": lambda: L.RepeatingSequenceStair([1.0, -1.0, 2.0], period=0.05),
    "MultiportSwitch": lambda: L.MultiportSwitch(2), "ManualSwitch": lambda: L.ManualSwitch(1),
    "Selector": lambda: L.Selector([1, 0, 1], 2), "Assignment": lambda: L.Assignment([1], 3),
    "RelationalOperator": lambda: L.RelationalOperator("<"), "LogicalOperator": lambda: L.LogicalOperator("XOR"),
    "CompareToConstant": lambda: L.CompareToConstant("<=", 0.2), "CompareToZero": lambda: L.CompareToZero(">"),
    "IntervalTest": lambda: L.IntervalTest(-0.1, 0.1), "DetectIncrease": lambda: L.DetectIncrease(period=0.05),
    "DetectDecrease": lambda: L.DetectDecrease(period=0.05), "DetectChange": lambda: L.DetectChange(period=0.05),
    "DetectRisePositive": lambda: L.DetectRisePositive(period=0.05),
    "DetectFallNegative": lambda: L.DetectFallNegative(initial=1.0, period=0.05),
    "ZeroPole": lambda: L.ZeroPole([-1.0], [-2.0, -3.0]),
    "DiscreteZeroPole": lambda: L.DiscreteZeroPole([0.5], [0.9, 0.8], 0.2, 0.01),
    "DiscreteLQR": lambda: L.DiscreteLQR(_dss(), np.eye(2), [[1.0]]),
    "RateLimiterDynamic": lambda: L.RateLimiterDynamic(period=0.01), "DeadZoneDynamic": lambda: L.DeadZoneDynamic(),
    "Squeeze": lambda: L.Squeeze((1, 2)), "MatrixMultiply": lambda: L.MatrixMultiply((2, 2), (2,)),
    "DiscreteSine": lambda: L.DiscreteSine(1.0, 5.0, period=0.05),
    "CombinatorialLogic": lambda: L.CombinatorialLogic([0.0, 1.0, 1.0, 0.0]),
    "SecondOrderIntegrator": lambda: L.SecondOrderIntegrator(x0=0.1), "Memory": lambda: L.Memory(),
}

#: stimuli other than the plain sine: a bias that keeps the input in the block's domain, or the sine rounded
#: (whole numbers: logic inputs that are 0 at times, a signal that changes only at times)
BIAS = {"ReciprocalSqrt": 2.0}
ROUNDED = {"LogicalOperator", "DetectChange", "CombinatorialLogic"}
#: blocks whose input must be discrete (an inherited sample time): the sine through a 50 ms hold
SAMPLED = {"Memory"}


def case_diagram(name: str) -> blocks.Diagram:
    """Block ``name`` of :data:`CASES` as ``blk``, every input driven by a sine of the input's shape."""
    blk = CASES[name]()
    b = blocks.DiagramBuilder(f"pickle_{name}")
    b.add(blk)
    blk_name = blk.name
    for k, (port, spec) in enumerate(blk.input_ports.items()):
        shape = spec.shape if spec.shape is not None else ()
        b.add(L.Sine(0.8, 10.0 + 3.0 * k, -0.4 + 0.1 * k, BIAS.get(name, 0.05), shape=shape or None,
                     name=f"src{k}"))  # crosses 0
        src = f"src{k}"
        for kind, make in (("round", lambda n: L.Rounding("round", name=n)),
                           ("hold", lambda n: L.ZeroOrderHold(0.05, name=n))):
            if name in (ROUNDED if kind == "round" else SAMPLED):
                b.add(make(f"{kind}{k}"))
                b.connect(f"{src}.y", f"{kind}{k}.u")
                src = f"{kind}{k}"
        b.connect(f"{src}.y", f"{blk_name}.{port}")
    return b.build()
