"""The element-wise math, reduction, reshaping, discrete-filter, counter and sawtooth blocks against numpy, scipy
and python-control (each function also checked on the CasADi backend by the harness)."""

import control as ct
import numpy as np
import pytest
from scipy import signal

import blocks
import blocks.library as L
from blocks.errors import DeclarationError, ParameterError

from .harness import output

U = np.array([-2.5, -1.5, -0.4, 0.0, 0.4, 1.5, 2.5, 3.7])


@pytest.mark.parametrize("block, truth", [
    (L.Bias(0.75, shape=8), U + 0.75),
    (L.UnaryMinus(shape=8), -U),
    (L.Polynomial([2.0, -1.0, 0.5, 3.0], shape=8), np.polyval([2.0, -1.0, 0.5, 3.0], U)),
    (L.Rounding("floor", shape=8), np.floor(U)),
    (L.Rounding("ceil", shape=8), np.ceil(U)),
    (L.Rounding("fix", shape=8), np.trunc(U)),
    (L.Rounding("round", shape=8), [-3.0, -2.0, 0.0, 0.0, 0.0, 2.0, 3.0, 4.0]),     # half away from zero
    (L.SignedSqrt(shape=8), [-np.sqrt(2.5), -np.sqrt(1.5), -np.sqrt(0.4), 0.0, np.sqrt(0.4), np.sqrt(1.5),
                             np.sqrt(2.5), np.sqrt(3.7)]),
    (L.WrapToZero(1.0, shape=8), [-2.5, -1.5, -0.4, 0.0, 0.4, 0.0, 0.0, 0.0]),
], ids=lambda v: type(v).__name__ if isinstance(v, blocks.Block) else "")
def test_elementwise_blocks(block, truth):
    np.testing.assert_allclose(output(block, u={"u": U}), truth, rtol=1e-15, atol=0)


def test_reciprocal_sqrt_reductions_and_reshaping():
    v = np.array([0.5, 2.0, 4.0])
    np.testing.assert_allclose(output(L.ReciprocalSqrt(shape=3), u={"u": v}), 1 / np.sqrt(v), rtol=1e-15)
    a, b = np.array([1.0, -2.0, 3.5]), np.array([0.5, 4.0, -1.0])
    assert output(L.DotProduct(shape=3), u={"u0": a, "u1": b}) == pytest.approx(np.dot(a, b), rel=1e-15)
    m = np.arange(6.0).reshape(2, 3) - 2.5
    assert output(L.SumOfElements(shape=(2, 3)), u={"u": m}) == pytest.approx(m.sum(), rel=1e-15)
    assert output(L.ProductOfElements(shape=(2, 3)), u={"u": m}) == pytest.approx(np.prod(m), rel=1e-15)
    np.testing.assert_array_equal(output(L.Reshape((3, 2), shape=(2, 3)), u={"u": m}), m.reshape(3, 2))
    np.testing.assert_array_equal(output(L.Reshape((6,), shape=(2, 3)), u={"u": m}), m.ravel())
    np.testing.assert_array_equal(output(L.Transpose((2, 3)), u={"u": m}), m.T)
    with pytest.raises(DeclarationError, match="has 6 elements, out_shape \\(4,\\) has 4"):
        L.Reshape(4, shape=(2, 3))


def test_shapes_come_from_the_wiring():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0, 2.0, 3.0], name="c"))
    for blk in (L.Bias(1.0, name="bias"), L.SumOfElements(name="sum"), L.Terminator(name="end")):
        b.add(blk)
    b.connect("c.y", "bias.u"); b.connect("bias.y", "sum.u"); b.connect("bias.y", "end.u")
    d = b.build()
    assert d.children["bias"].output_ports["y"].shape == (3,) and d.children["end"].input_ports["u"].shape == (3,)
    assert blocks.simulate(d, 0.1)["sum.y"][-1] == pytest.approx(9.0)


T = 0.1


def _discrete_diagram():
    """A counter k and a sampled sine s_k = sin(1.3 t_k) through every discrete filter block."""
    b = blocks.DiagramBuilder()
    b.add(L.Counter(T, name="k"))
    b.add(L.Counter(T, limit=4, initial=2, name="lim"))
    b.add(L.DigitalClock(T, name="clock"))
    b.add(L.Sine(1.0, 1.3, name="sine"))
    b.add(L.ZeroOrderHold(T, name="s"))
    b.add(L.Delay(3, x0=-1.0, name="d3"))
    b.add(L.TappedDelay(3, x0=-1.0, name="taps"))
    b.add(L.Difference(name="diff"))
    b.add(L.DiscreteDerivative(2.0, period=T, name="deriv"))
    b.add(L.DiscreteFIR([0.5, 0.3, -0.2, 0.1], period=T, name="fir"))
    for a, c in (("sine.y", "s.u"), ("k.y", "d3.u"), ("k.y", "taps.u"), ("s.y", "diff.u"), ("s.y", "deriv.u"),
                 ("s.y", "fir.u")):
        b.connect(a, c)
    return b.build()


REC = ["k.y", "lim.y", "clock.y", "s.y", "d3.y", "taps.y", "diff.y", "deriv.y", "fir.y"]


@pytest.mark.parametrize("fused", [False, True], ids=["interpreted", "fused"])
def test_discrete_filters_and_counters_against_their_sequences(fused):
    res = blocks.simulate(_discrete_diagram(), 3.0, solver="rk4", dt=T / 4, record=REC, record_dt=T,
                          fused=fused)
    k = np.arange(len(res.t))
    np.testing.assert_allclose(res.t, k * T, atol=1e-12)
    np.testing.assert_array_equal(res["k.y"], k)
    np.testing.assert_array_equal(res["lim.y"], (2 + k) % 5)
    np.testing.assert_allclose(res["clock.y"], k * T, atol=1e-12)
    np.testing.assert_array_equal(res["d3.y"], np.where(k >= 3, k - 3, -1.0))
    np.testing.assert_array_equal(res["taps.y"], np.stack([np.where(k >= j, k - j, -1.0) for j in (3, 2, 1)], 1))
    s = np.sin(1.3 * k * T)
    np.testing.assert_allclose(res["s.y"], s, atol=1e-12)
    np.testing.assert_allclose(res["diff.y"], np.diff(s, prepend=0.0), atol=1e-12)
    np.testing.assert_allclose(res["deriv.y"], 2.0 * np.diff(s, prepend=0.0) / T, atol=1e-10)
    np.testing.assert_allclose(res["fir.y"], signal.lfilter([0.5, 0.3, -0.2, 0.1], [1.0], s), atol=1e-12)


z = ct.tf([1.0, 0.0], [1.0], T)


@pytest.mark.parametrize("block, tf", [
    (L.Delay(3, period=T), 1 / z ** 3),
    (L.Difference(period=T), (z - 1) / z),
    (L.DiscreteDerivative(2.0, period=T), 2.0 * (z - 1) / (T * z)),
    (L.DiscreteFIR([0.5, 0.3, -0.2], period=T), 0.5 + 0.3 / z - 0.2 / z ** 2),
], ids=lambda v: type(v).__name__ if isinstance(v, blocks.Block) else "")
def test_discrete_filters_linearize_to_their_transfer_functions(block, tf):
    b = blocks.DiagramBuilder()
    b.add(block)
    b.export_input(f"{block.name}.u", "u"); b.export_output(f"{block.name}.y", "y")
    sys = blocks.linearize(b.build())
    zs = np.exp(1j * np.linspace(0.1, 3.0, 7))
    np.testing.assert_allclose(sys(zs).ravel(), tf(zs).ravel(), rtol=1e-12)


def test_sawtooth_is_scipys():
    b = blocks.DiagramBuilder()
    b.add(L.Sawtooth(2.0, frequency=1.5, bias=0.5, name="saw"))
    res = blocks.simulate(b.build(), 2.0, solver="rk4", dt=0.01, record_dt=0.01)
    truth = 0.5 + 2.0 * signal.sawtooth(2 * np.pi * 1.5 * res.t)
    np.testing.assert_allclose(res["saw.y"], truth, atol=1e-9)


def test_bad_arguments():
    with pytest.raises(ParameterError, match="'n' must be >= 1|n must be >= 1"):
        L.Delay(0)
    with pytest.raises(ParameterError, match="n must be a whole number"):
        L.TappedDelay(2.5)
    with pytest.raises(ParameterError, match="initial must be a whole number in \\[0, limit\\]"):
        L.Counter(0.1, limit=3, initial=4)
    with pytest.raises(DeclarationError, match="function must be one of floor, ceil, round, fix"):
        L.Rounding("trunc")
    with pytest.raises(ParameterError, match="coefficients must be a non-empty 1-D"):
        L.Polynomial([[1.0, 2.0]])
