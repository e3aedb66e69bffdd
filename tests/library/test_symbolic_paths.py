"""Every symbolic library block: the interpreted and fused paths agree to 1e-12, and ``blocks.linearize``
gives its analytic Jacobian (static blocks) or its analytic transfer function (linear dynamic blocks).

The fused comparison puts all the blocks in two diagrams (one compile each) driven by sines that sweep
their inputs across the regions of their piecewise definitions.
"""

import control as ct
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import blocks
import blocks.library as L

X_TAB, Y_TAB = [0.0, 1.0, 2.0, 4.0], [0.0, 2.0, 1.0, 5.0]
GRID0, GRID1 = [0.0, 1.0, 3.0], [-1.0, 0.0, 2.0]
TABLE = np.array([[0.0, 1.0, 4.0], [2.0, 2.5, 3.0], [-1.0, 0.5, 6.0]])

# (factory, input values at the operating point, analytic dy/du per input)
STATIC = {
    "DeadZone outside": (lambda: L.DeadZone(-1.0, 1.0), {"u": 2.5}, {"u": 1.0}),
    "DeadZone inside": (lambda: L.DeadZone(-1.0, 1.0), {"u": 0.4}, {"u": 0.0}),
    "Saturation inside": (lambda: L.Saturation(-1.0, 1.0), {"u": 0.4}, {"u": 1.0}),
    "Quantizer": (lambda: L.Quantizer(0.5), {"u": 1.3}, {"u": 0.0}),
    "Abs": (lambda: L.Abs(), {"u": -2.0}, {"u": -1.0}),
    "Sign": (lambda: L.Sign(), {"u": -2.0}, {"u": 0.0}),
    "CoulombViscousFriction": (lambda: L.CoulombViscousFriction(2.0, 0.3), {"u": 1.5}, {"u": 0.3}),
    "Clamp above": (lambda: L.Clamp(), {"u": 3.0, "lower": -1.0, "upper": 2.0}, {"u": 0.0, "lower": 0.0, "upper": 1.0}),
    "Clamp inside": (lambda: L.Clamp(), {"u": 0.5, "lower": -1.0, "upper": 2.0}, {"u": 1.0, "lower": 0.0, "upper": 0.0}),
    "Switch": (lambda: L.Switch(0.0), {"u0": 1.5, "u1": 1.0, "u2": -2.0}, {"u0": 1.0, "u1": 0.0, "u2": 0.0}),
    "MinMax": (lambda: L.MinMax("max", 3), {"u0": 1.0, "u1": 2.5, "u2": -1.0}, {"u0": 0.0, "u1": 1.0, "u2": 0.0}),
    "sin": (lambda: L.MathFunction("sin"), {"u": 0.7}, {"u": np.cos(0.7)}),
    "exp": (lambda: L.MathFunction("exp"), {"u": 0.7}, {"u": np.exp(0.7)}),
    "log": (lambda: L.MathFunction("log"), {"u": 0.7}, {"u": 1 / 0.7}),
    "sqrt": (lambda: L.MathFunction("sqrt"), {"u": 0.7}, {"u": 0.5 / np.sqrt(0.7)}),
    "tanh": (lambda: L.MathFunction("tanh"), {"u": 0.7}, {"u": 1 - np.tanh(0.7) ** 2}),
    "pow": (lambda: L.MathFunction("pow"), {"u0": 1.7, "u1": 2.3},
            {"u0": 2.3 * 1.7 ** 1.3, "u1": 1.7 ** 2.3 * np.log(1.7)}),
    "atan2": (lambda: L.MathFunction("atan2"), {"u0": 0.6, "u1": -1.1},
              {"u0": -1.1 / (0.6 ** 2 + 1.1 ** 2), "u1": -0.6 / (0.6 ** 2 + 1.1 ** 2)}),
    "hypot": (lambda: L.MathFunction("hypot"), {"u0": 3.0, "u1": -4.0}, {"u0": 0.6, "u1": -0.8}),
    "LookupTable1D linear": (lambda: L.LookupTable1D(X_TAB, Y_TAB), {"u": 2.5}, {"u": 2.0}),
    "LookupTable1D clip": (lambda: L.LookupTable1D(X_TAB, Y_TAB), {"u": 5.0}, {"u": 0.0}),
    "LookupTable1D extrapolate": (lambda: L.LookupTable1D(X_TAB, Y_TAB, extrapolation="extrapolate"),
                                  {"u": 5.0}, {"u": 2.0}),
    "LookupTable1D cubic": (lambda: L.LookupTable1D(X_TAB, Y_TAB, "cubic"), {"u": 2.5},
                            {"u": float(CubicSpline(X_TAB, Y_TAB, bc_type="not-a-knot")(2.5, 1))}),
    # bilinear on the cell [1, 3] x [0, 2] at (2, 0.5): t = 0.5, s = 0.25
    "LookupTable2D": (lambda: L.LookupTable2D(GRID0, GRID1, TABLE), {"u0": 2.0, "u1": 0.5},
                      {"u0": ((1 - 0.25) * (TABLE[2, 1] - TABLE[1, 1]) + 0.25 * (TABLE[2, 2] - TABLE[1, 2])) / 2.0,
                       "u1": ((1 - 0.5) * (TABLE[1, 2] - TABLE[1, 1]) + 0.5 * (TABLE[2, 2] - TABLE[2, 1])) / 2.0}),
}

s = ct.tf("s")
# (factory, analytic transfer function u -> y)
LINEAR = {
    "LeadLag": (lambda: L.LeadLag(2.0, 0.5, 0.1), 2.0 * (0.5 * s + 1) / (0.1 * s + 1)),
    "FirstOrderLowPass": (lambda: L.FirstOrderLowPass(0.3), 1 / (0.3 * s + 1)),
    "Derivative": (lambda: L.Derivative(50.0), 50.0 * s / (s + 50.0)),
    "Integrator": (lambda: L.Integrator(), 1 / s),
}
TS = 0.1
z = ct.tf([1.0, 0.0], [1.0], TS)
# discrete blocks: (factory, input port, output port, python-control's discretisation of the same law)
DISCRETE = {
    "DiscretePID forward_euler": (lambda: L.DiscretePID(2.0, 1.5, 0.4, 5.0, period=TS, method="forward_euler"),
                                  "y", "u", -(2.0 + ct.c2d(1.5 / s + 0.4 * 5.0 * s / (s + 5.0), TS, "euler"))),
    "DiscretePID backward_euler": (lambda: L.DiscretePID(2.0, 1.5, 0.4, 5.0, period=TS, method="backward_euler"),
                                   "y", "u", -(2.0 + ct.c2d(1.5 / s + 0.4 * 5.0 * s / (s + 5.0), TS, "backward_diff"))),
    "DiscretePID trapezoidal": (lambda: L.DiscretePID(2.0, 1.5, 0.4, 5.0, period=TS, method="trapezoidal"),
                                "y", "u", -(2.0 + ct.c2d(1.5 / s + 0.4 * 5.0 * s / (s + 5.0), TS, "tustin"))),
    "DiscreteIntegrator": (lambda: L.DiscreteIntegrator(3.0, period=TS), "u", "y", 3.0 * TS / (z - 1)),
}


def wrapped(block, ports=None):
    """The block alone, each input exported under its own name, its output as ``y``."""
    b = blocks.DiagramBuilder()
    b.add(block)
    for p in (ports or block.input_ports):
        b.export_input(f"{block.name}.{p}", p)
    out = "u" if "u" in block.output_ports and "y" not in block.output_ports else "y"
    b.export_output(f"{block.name}.{out}", "out")
    return b.build()


@pytest.mark.parametrize("key", list(STATIC))
def test_static_blocks_linearize_to_their_analytic_jacobian(key):
    factory, u0, jac = STATIC[key]
    block = factory()
    block.name = "b" if block.name is None else block.name
    d = wrapped(block)
    sys = blocks.linearize(d, u0=u0)
    names = list(d.exported_inputs)
    np.testing.assert_allclose(np.asarray(sys.D).ravel(), [jac[n] for n in names], rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("key", list(LINEAR))
def test_linear_blocks_linearize_to_their_transfer_function(key):
    factory, tf = LINEAR[key]
    sys = blocks.linearize(wrapped(factory()))
    w = 1j * np.logspace(-2, 3, 13)
    np.testing.assert_allclose(sys(w).ravel(), tf(w).ravel(), rtol=1e-12)


@pytest.mark.parametrize("key", list(DISCRETE))
def test_discrete_blocks_linearize_to_python_controls_discretisation(key):
    factory, port, out, tf = DISCRETE[key]
    block = factory()
    b = blocks.DiagramBuilder()
    b.add(block)
    for p in block.input_ports:
        if p != port:
            b.add(L.Constant(0.0, name=f"zero_{p}")); b.connect(f"zero_{p}.y", f"{block.name}.{p}")
    b.export_input(f"{block.name}.{port}", "in"); b.export_output(f"{block.name}.{out}", "out")
    sys = blocks.linearize(b.build())
    assert sys.dt == pytest.approx(TS)
    zs = np.exp(1j * np.logspace(-2, np.log10(0.95 * np.pi), 9))
    np.testing.assert_allclose(sys(zs).ravel(), tf(zs).ravel(), rtol=1e-10)


def _static_diagram():
    """Every static block, each input driven by its own sine sweeping the regions of the definition."""
    b = blocks.DiagramBuilder()
    rec = []
    for i, (key, (factory, u0, _)) in enumerate(STATIC.items()):
        blk = factory()
        blk.name = f"b{i}"
        b.add(blk)
        for j, (port, v) in enumerate(u0.items()):
            amp = 0.5 if key in ("log", "sqrt", "pow") else abs(v) + 1.0 + j    # log, sqrt, pow stay in their domain
            b.add(L.Sine(amp, 1.0 + 0.7 * j + 0.1 * i, bias=v, name=f"s{i}_{port}"))
            b.connect(f"s{i}_{port}.y", f"b{i}.{port}")
        rec.append(f"b{i}.y")
    return b.build(), rec


def _dynamic_diagram():
    """The linear, discrete, delay, memory, waveform, data and noise blocks."""
    b = blocks.DiagramBuilder()
    b.add(L.Chirp(1.0, f0=0.2, f1=2.0, t1=2.0, name="chirp"))
    rec = []
    fed = {**{k: f() for k, (f, _) in LINEAR.items()},
           "pid": L.PID(2.0, 1.5, 0.4, 20.0, lower=-1.0, upper=1.0, anti_windup="clamping"),
           "delay": L.TransportDelay(0.25, period=1e-2), "rl": L.RateLimiter(2.0, -1.0, period=1e-2),
           "bl": L.Backlash(0.3, period=1e-2), "relay": L.Relay(0.3, -0.3, 1.0, -1.0, period=1e-2),
           "dint": L.DiscreteIntegrator(2.0, period=0.05, lower=-0.2, upper=0.2),
           "dpid": L.DiscretePID(1.0, 0.5, 0.1, 10.0, period=0.05, method="trapezoidal", lower=-0.8, upper=0.8),
           "vdelay": L.VariableTransportDelay(0.5, period=1e-2)}
    for i, (key, blk) in enumerate(fed.items()):
        blk.name = f"d{i}"
        b.add(blk)
        if isinstance(blk, (L.PID, L.DiscretePID)):
            b.connect("chirp.y", f"d{i}.r"); b.add(L.Constant(0.1, name=f"m{i}")); b.connect(f"m{i}.y", f"d{i}.y")
            rec.append(f"d{i}.u")
            continue
        b.connect("chirp.y", f"d{i}.u")
        if isinstance(blk, L.VariableTransportDelay):
            b.add(L.Sine(0.1, 1.0, bias=0.3, name="tau")); b.connect("tau.y", f"d{i}.tau")
        rec.append(f"d{i}.y")
    for blk in (L.Ramp(2.0, 0.5), L.Pulse(3.0, period=0.3, duty=0.3, delay=0.2), L.Square(2.0, frequency=1.3),
                L.FromData([0.0, 0.5, 1.0, 2.0], [0.0, 1.0, -1.0, 0.5]),
                L.WhiteNoise(0.5, period=0.05, seed=3), L.RandomSource("uniform", period=0.02, seed=4)):
        blk.name = f"src{len(rec)}"
        b.add(blk)
        rec.append(f"{blk.name}.y")
    return b.build(), rec


@pytest.mark.parametrize("make", [_static_diagram, _dynamic_diagram], ids=["static", "dynamic"])
def test_interpreted_and_fused_paths_agree_to_1e_12(make):
    d, rec = make()
    a = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2, record=rec)
    f = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2, record=rec, fused=True)
    np.testing.assert_array_equal(f.t, a.t)
    for name in rec:
        np.testing.assert_allclose(f[name], a[name], rtol=0, atol=1e-12, err_msg=name)
        assert np.ptp(a[name]) > 0, name     # the input swept something
