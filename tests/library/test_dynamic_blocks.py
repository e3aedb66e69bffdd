"""Waveforms, rate limiter, backlash, relay and delays against closed forms (and scipy's chirp)."""

import numpy as np
import pytest
from scipy.signal import chirp

import blocks
import blocks.library as L
from blocks.errors import ParameterError

from .harness import evaluate


def at(block, times):
    return np.array([float(evaluate(block, block.output_ports["y"].calc, t=s)) for s in times])


def test_ramp_pulse_square_chirp():
    t = np.array([0.0, 0.3, 0.5, 0.99, 1.0, 1.2, 1.7, 2.0, 2.6, 3.0])
    np.testing.assert_allclose(at(L.Ramp(2.0, 0.5, 1.0), t), 1.0 + 2.0 * np.maximum(t - 0.5, 0.0), atol=1e-15)
    # edges at delay + k period, exactly, even where t / period rounds below an integer (3.0 / 0.1)
    p = L.Pulse(3.0, period=0.1, duty=0.3, delay=0.2)
    for s, want in [(0.19, 0.0), (0.2, 3.0), (0.229, 3.0), (0.231, 0.0), (0.3, 3.0), (3.0, 3.0), (2.95, 0.0)]:
        assert float(at(p, [s])[0]) == want, s
    sq = L.Square(2.0, frequency=0.5, bias=1.0)
    np.testing.assert_allclose(at(sq, t), np.where(np.mod(t * 0.5 + 1e-12, 1.0) < 0.5, 3.0, -1.0))
    c = L.Chirp(1.5, f0=0.2, f1=3.0, t1=2.0, phase=0.4)
    np.testing.assert_allclose(at(c, t), 1.5 * chirp(t, 0.2, 2.0, 3.0, "linear", phi=np.degrees(0.4)), atol=1e-13)
    with pytest.raises(ParameterError, match="'duty' must be in"):
        L.Pulse(duty=1.5)


def run(b, t_final, **kw):
    if kw.get("solver", "rk4") in ("rk4", "euler"):
        kw.setdefault("dt", 1e-3)
    return blocks.simulate(b.build(), t_final, **kw)


def test_rate_limiter_turns_steps_into_ramps_of_the_declared_slope():
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.5, 0.0, 2.0, name="up")); b.add(L.Step(3.0, 0.0, -3.0, name="down"))
    b.add(L.Sum("++", name="s")); b.add(L.RateLimiter(1.5, -0.8, period=1e-3, name="rl"))
    b.connect("up.y", "s.u0"); b.connect("down.y", "s.u1"); b.connect("s.y", "rl.u")
    res = run(b, 5.0)
    t = res.t
    # a step at a refresh instant t_s ramps from the refresh before it (Simulink: y(t_s) = y + rising dt)
    h = 1e-3
    truth = np.where(t < 3.0 - 1e-12, np.minimum(2.0, 1.5 * np.maximum(t - 0.5 + h, 0.0) * (t > 0.5 - 1e-12)),
                     np.maximum(-1.0, 2.0 - 0.8 * (t - 3.0 + h)))
    np.testing.assert_allclose(res["rl.y"], truth, atol=1e-12)
    f = blocks.simulate(res.context.diagram, 5.0, dt=1e-3, fused=True)
    np.testing.assert_allclose(f["rl.y"], res["rl.y"], atol=1e-12)


def test_backlash_holds_inside_the_dead_band():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 1.0, name="u")); b.add(L.Backlash(0.5, period=1e-3, name="bl"))
    b.connect("u.y", "bl.u")
    res = run(b, 4.0, record_dt=0.25)
    y = dict(zip(np.round(res.t, 6), res["bl.y"]))
    assert y[1.0] == pytest.approx(np.sin(1.0) - 0.25, abs=1e-12)       # engaged, pushed up
    # held at the peak sin(pi/2) - 0.25; the input turns between two refreshes: period^2 / 8 max|u''|
    assert y[2.0] == pytest.approx(0.75, abs=1.3e-7)
    assert y[3.0] == pytest.approx(np.sin(3.0) + 0.25, abs=1e-12)       # engaged on the way down


def test_relay_switches_at_the_threshold_crossings():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 1.0, name="u")); b.add(L.Relay(0.5, -0.5, 2.0, -1.0, period=1e-3, name="r"))
    b.connect("u.y", "r.u")
    res = run(b, 8.0, solver="rk45", max_step=1e-3, record_dt=1e-3)
    on = [e.time for e in res.events if e.name == "on"]
    off = [e.time for e in res.events if e.name == "off"]
    np.testing.assert_allclose(on, [np.pi / 6, 2 * np.pi + np.pi / 6], atol=1e-9)
    np.testing.assert_allclose(off, [np.pi + np.pi / 6], atol=1e-9)
    t = res.t
    ph = np.mod(t, 2 * np.pi)
    truth = np.where((ph >= np.pi / 6) & (ph < 7 * np.pi / 6), 2.0, -1.0)
    away = np.min(np.abs(ph[:, None] - np.array([np.pi / 6, 7 * np.pi / 6])), axis=1) > 2e-3
    np.testing.assert_array_equal(res["r.y"][away], truth[away])


def test_transport_delay_shifts_exactly_on_the_grid():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 2.0, name="u")); b.add(L.TransportDelay(0.25, period=1e-2, initial=0.5, name="d"))
    b.connect("u.y", "d.u")
    d = b.build()
    res = blocks.simulate(d, 2.0, dt=1e-2)
    t = res.t
    np.testing.assert_allclose(res["d.y"], np.where(t >= 0.25 - 1e-12, np.sin(2.0 * (t - 0.25)), 0.5), atol=1e-13)
    f = blocks.simulate(d, 2.0, dt=1e-2, fused=True)
    np.testing.assert_allclose(f["d.y"], res["d.y"], atol=1e-13)
    # a delay that is not a multiple of the period interpolates linearly between samples
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c")); b.add(L.TransportDelay(0.255, period=1e-2, name="d"))
    b.connect("c.y", "d.u")
    res = blocks.simulate(b.build(), 1.0, dt=1e-2)
    late = res.t > 0.27
    np.testing.assert_allclose(res["d.y"][late], res.t[late] - 0.255, atol=1e-12)


def test_dde_with_transport_delay_matches_the_method_of_steps():
    # dx/dt = -x(t - 1), x = 1 for t <= 0: x = 1 - t on [0, 1], 1 - t + (t - 1)^2 / 2 on [1, 2],
    # 1 - t + (t - 1)^2 / 2 - (t - 2)^3 / 6 on [2, 3]
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="x")); b.add(L.TransportDelay(1.0, period=1e-3, initial=1.0, name="d"))
    b.add(L.Gain(-1.0, name="k"))
    b.connect("x.y", "d.u"); b.connect("d.y", "k.u"); b.connect("k.y", "x.u")
    res = blocks.simulate(b.build(), 3.0, dt=1e-3, record_dt=0.1)
    t = res.t
    truth = np.where(t <= 1, 1 - t, np.where(t <= 2, 1 - t + (t - 1) ** 2 / 2,
                                             1 - t + (t - 1) ** 2 / 2 - (t - 2) ** 3 / 6))
    np.testing.assert_allclose(res["x.y"], truth, atol=1e-6)


def test_variable_transport_delay_of_a_ramp_is_exact():
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c")); b.add(L.Sine(0.1, 1.0, bias=0.3, name="tau"))
    b.add(L.VariableTransportDelay(0.5, period=1e-2, name="d"))
    b.connect("c.y", "d.u"); b.connect("tau.y", "d.tau")
    res = blocks.simulate(b.build(), 3.0, dt=1e-2)
    t = res.t
    late = t > 0.45
    np.testing.assert_allclose(res["d.y"][late], t[late] - (0.3 + 0.1 * np.sin(t[late])), atol=1e-12)
    with pytest.raises(ParameterError, match="must be >= period"):
        L.TransportDelay(1e-4, period=1e-3)
