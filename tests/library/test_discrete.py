"""ZeroOrderHold and UnitDelay: declarations, behaviour in diagrams against exact truth, errors."""

import math

import numpy as np
import pytest

import blocks
from blocks.errors import DeclarationError, ParameterError
import blocks.library as L

from .harness import evaluate, output


def test_zoh_is_a_discrete_block_with_feedthrough():
    h = L.ZeroOrderHold(0.1, shape=2, name="h")
    assert h.sample_time == blocks.SampleTime.discrete(0.1)
    # Simulink's hold: at a hit the output is this hit's input (no state, no delay)
    assert h.output_ports["y"].feedthrough == ("u",) and h.discrete_state_shape is None
    u = np.array([1.5, -2.0])
    np.testing.assert_array_equal(output(h, u={"u": u}), u)


def test_zoh_offset_and_initial():
    h = L.ZeroOrderHold(0.2, offset=0.05, initial=[1.0, 2.0])
    assert h.sample_time == blocks.SampleTime.discrete(0.2, 0.05)
    np.testing.assert_array_equal(h.initial_output("y", {"initial": np.array([1.0, 2.0])}), [1.0, 2.0])


def _sampled_sine(period, offset=0.0, initial=0.0, **sim):
    b = blocks.DiagramBuilder()
    b.add(L.Sine(amplitude=1.0, frequency=3.0, name="s"))
    b.add(L.ZeroOrderHold(period, offset=offset, initial=initial, name="h"))
    b.connect("s.y", "h.u")
    return blocks.simulate(b.build(), 1.0, record=["h.y"], **sim)


@pytest.mark.parametrize("sim", [dict(solver="rk4", dt=0.01), dict(solver="rk45"),
                                 dict(solver="rk4", dt=0.01, fused=True)])
def test_zoh_of_a_continuous_signal_is_exact_sampling(sim):
    res = _sampled_sine(0.05, **sim)
    k = np.floor(res.t / 0.05 + 1e-9)
    np.testing.assert_allclose(res["h.y"], np.sin(3.0 * 0.05 * k), rtol=0, atol=1e-15)


def test_zoh_with_offset_holds_initial_before_the_first_sample():
    res = _sampled_sine(0.1, offset=0.03, initial=-7.0, solver="rk4", dt=0.01)
    t = res.t
    k = np.floor((t - 0.03) / 0.1 + 1e-9)
    truth = np.where(t < 0.03 - 1e-12, -7.0, np.sin(3.0 * (0.03 + 0.1 * k)))
    np.testing.assert_allclose(res["h.y"], truth, rtol=0, atol=1e-15)


@pytest.mark.parametrize("fused", [False, True])
def test_a_consumer_sees_the_initial_output_before_the_first_sample(fused):
    # the integral of the hold: -7 on [0, 0.03), then sin(3 * 0.03) on [0.03, 0.13), ...
    b = blocks.DiagramBuilder()
    b.add(L.Sine(amplitude=1.0, frequency=3.0, name="s"))
    b.add(L.ZeroOrderHold(0.1, offset=0.03, initial=-7.0, name="h"))
    b.add(L.Integrator(name="i"))
    b.connect("s.y", "h.u")
    b.connect("h.y", "i.u")
    res = blocks.simulate(b.build(), 0.2, solver="rk4", dt=0.01, record=["i.y"], fused=fused)
    exact = -7.0 * 0.03 + math.sin(0.09) * 0.1 + math.sin(0.39) * 0.07
    assert res["i.y"][-1] == pytest.approx(exact, abs=1e-14)


def test_unit_delay_declarations_and_update():
    d = L.UnitDelay(0.1, shape=2, x0=[1.0, 2.0], name="d")
    assert d.sample_time == blocks.SampleTime.discrete(0.1)
    assert d.output_ports["y"].feedthrough == () and d.discrete_state_shape == (2,)
    z, u = np.array([7.0, 8.0]), np.array([1.5, -2.0])
    np.testing.assert_array_equal(evaluate(d, d.hit_update, (2,), z=z, u={"u": u}), u)  # z <- u
    np.testing.assert_array_equal(output(d, z=z, u={"u": u}), z)  # y = z: the previous sample
    assert L.UnitDelay().sample_time.kind == "inherited"


@pytest.mark.parametrize("fused", [False, True])
def test_unit_delay_delays_by_exactly_one_sample(fused):
    # a hold of the clock, then a delay at the hold's inherited rate: y_k = u_{k-1}, y_0 = x0
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c"))
    b.add(L.ZeroOrderHold(0.1, name="h"))
    b.add(L.UnitDelay(x0=-1.0, name="d"))
    b.connect("c.y", "h.u")
    b.connect("h.y", "d.u")
    dg = b.build()
    assert dg.flat.sample_times["d"] == blocks.SampleTime.discrete(0.1)
    res = blocks.simulate(dg, 0.5, solver="rk4", dt=0.05, record=["h.y", "d.y"], fused=fused)
    k = np.floor(res.t / 0.1 + 1e-9)
    np.testing.assert_allclose(res["h.y"], 0.1 * k, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res["d.y"], np.where(k == 0, -1.0, 0.1 * (k - 1)), rtol=0, atol=1e-15)


def test_unit_delay_of_a_continuous_signal_needs_a_period():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(name="s"))
    b.add(L.UnitDelay(name="d"))
    b.connect("s.y", "d.u")
    with pytest.raises(DeclarationError, match="block 'd' updates its discrete state at its hits.*continuous"):
        b.build()


def test_unit_delay_breaks_an_algebraic_loop_a_hold_does_not():
    def loop(breaker):
        b = blocks.DiagramBuilder()
        b.add(L.Constant(1.0, name="r"))
        b.add(L.Sum("+-", name="e"))
        b.add(breaker)
        b.connect("r.y", "e.u0")
        b.connect("e.y", f"{breaker.name}.u")
        b.connect(f"{breaker.name}.y", "e.u1")
        return b
    with pytest.raises(blocks.errors.AlgebraicLoopError, match="h.u -> h.y"):
        loop(L.ZeroOrderHold(0.1, name="h")).build()
    d = loop(L.UnitDelay(0.1, name="d")).build()
    res = blocks.simulate(d, 0.45, solver="rk4", dt=0.05, record=["d.y"])
    # y_k = 1 - y_{k-1}, y_0 = 0: 0, 1, 0, 1, 0 at t = 0, 0.1, ... 0.4
    k = np.floor(res.t / 0.1 + 1e-9).astype(int)
    np.testing.assert_array_equal(res["d.y"], (k % 2).astype(float))


@pytest.mark.parametrize("kwargs, match", [
    ({"period": -0.1}, "period must be > 0"),
    ({"period": 0.0}, "period must be > 0"),
    ({"period": np.inf}, "period must be > 0"),
    ({"period": "fast"}, "period must be a number of seconds"),
    ({"period": 0.1, "offset": -1.0}, "offset must be >= 0"),
    ({"period": 0.1, "offset": 0.1}, "offset must be < period"),
])
@pytest.mark.parametrize("cls", [L.ZeroOrderHold, L.UnitDelay])
def test_errors(cls, kwargs, match):
    with pytest.raises(ParameterError, match=match) as e:
        cls(name="blk", **kwargs)
    assert e.value.block == "blk" and e.value.parameter in kwargs


def test_unknown_keyword():
    with pytest.raises(DeclarationError, match="unknown keyword argument 'ofset'. Did you mean 'offset'.*Accepted keywords: period"):
        L.ZeroOrderHold(0.1, ofset=0.0)
    with pytest.raises(DeclarationError, match="Did you mean 'x0'"):
        L.UnitDelay(0.1, x_0=0.0)
