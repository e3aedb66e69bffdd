"""Model-exchange FMUs as continuous blocks: events, feedthrough, closed loops, reuse, save/restore.

Truths: analytic impact times of a bouncing ball and the piecewise-exponential response of a
lag driven by a square wave; scipy's solve_ivp on the closed-loop ODE written out by hand;
fmpy.simulate_fmu (CVode) on the same FMU.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

import blocks
from blocks import library as L
from blocks.errors import AlgebraicLoopError

from _import_models import fmus  # noqa: F401  (session fixture)
from fmu.importer.me import ModelExchangeFMUBlock
from fmu import FMUBlock

TIGHT = dict(solver="dop853", rtol=1e-11, atol=1e-13)


def _ball_diagram(fmus, **kw):
    ball = FMUBlock(fmus["bb"], name="ball", **kw)
    b = blocks.DiagramBuilder(name="d")
    b.add(ball)
    return ball, b.build()


def _impacts(h0=1.0, g=9.81, e=0.8, n=3):
    t1 = np.sqrt(2 * h0 / g)
    times, t, v = [t1], t1, e * g * t1
    for _ in range(n - 1):
        t += 2 * v / g
        times.append(t)
        v *= e
    return np.array(times)


@pytest.mark.parametrize("solver", [dict(TIGHT), dict(solver="rk4", dt=1e-3)])
def test_bouncing_ball_impact_times(fmus, solver):
    """Impacts at 0.45152, 1.17396, 1.75191 s (analytic, e = 0.8) with adaptive and fixed-step solvers."""
    ball, d = _ball_diagram(fmus)
    assert isinstance(ball, ModelExchangeFMUBlock) and ball.state_shape == (2,)
    assert {n: p.feedthrough for n, p in ball.output_ports.items()} == {"h": (), "v": (), "bounces": ()}
    res = blocks.simulate(d, 2.0, record=["ball.h", "ball.v", "ball.bounces"], **solver)
    hits = np.array([e.time for e in res.events if e.name == "indicator0" and e.direction == -1])
    assert np.max(np.abs(hits - _impacts())) <= 1e-9
    # an Integer output (fmi2GetInteger) counts the bounces the FMU itself handled
    assert res["ball.bounces"][0] == 0 and res["ball.bounces"][-1] == 3
    assert abs(hits[0] - 0.45152) < 1e-5 and abs(hits[1] - 1.17396) < 1e-5
    # the ball never goes (measurably) below the floor, and bounces with e |v|
    assert res["ball.h"].min() > -1e-9
    i = int(np.searchsorted(res.t, 1.0))
    t = res.t[i]
    v1 = 0.8 * 9.81 * _impacts()[0]
    assert abs(res["ball.h"][i] - (v1 * (t - hits[0]) - 0.5 * 9.81 * (t - hits[0]) ** 2)) <= 1e-8


def test_bouncing_ball_matches_fmpy_cvode(fmus):
    """The same FMU in fmpy.simulate_fmu (CVode, rtol 1e-10) and as a block (dop853): same h(t) to ~1e-7."""
    ball, d = _ball_diagram(fmus, parameters=["e", "h0"])
    assert sorted(ball.parameters) == ["e", "h0"]
    res = blocks.simulate(d, 2.0, record=["ball.h"], record_dt=0.01, params={"ball.e": 0.7, "ball.h0": 1.2},
                          **TIGHT)
    ref = simulate_fmu(fmus["bb"], stop_time=2.0, output_interval=0.01, relative_tolerance=1e-10,
                       start_values={"e": 0.7, "h0": 1.2}, fmi_type="ModelExchange")
    grid = np.round(np.arange(201) * 0.01, 10)
    ours = {round(t, 10): h for t, h in zip(res.t, res["ball.h"])}
    theirs = {round(t, 10): h for t, h in zip(ref["time"], ref["h"])}
    impacts = _impacts(1.2, e=0.7, n=4)
    near = lambda t: np.min(np.abs(impacts - t)) < 0.011  # noqa: E731
    diffs = [abs(ours[t] - theirs[t]) for t in grid if t in ours and t in theirs and not near(t)]
    assert len(diffs) > 150 and max(diffs) < 1e-7


def _square_response(ts, k=2.0, T=0.25, x0=0.0):
    out = []
    for t in ts:
        x, a = x0, 0.0
        i = 0
        while a < t:
            b = min((i + 1) * T, t)
            s = i % 2
            x = s / k + (x - s / k) * np.exp(-k * (b - a))
            a, i = b, i + 1
        out.append(x)
    return np.array(out)


def test_time_events_square_wave(fmus):
    """Time events from nextEventTime: events at exactly 0.25, 0.5, 0.75 s; y = the piecewise exponential."""
    sq = FMUBlock(fmus["sq"], name="sq")
    assert sq.output_ports["y"].feedthrough == ("u",)
    b = blocks.DiagramBuilder(name="d")
    b.add(sq)
    b.add(L.Constant(0.0, name="zero"))
    b.connect("zero.y", "sq.u")
    d = b.build()
    for solver in (dict(TIGHT), dict(solver="rk4", dt=1e-3)):
        res = blocks.simulate(d, 0.9, record=["sq.y"], **solver)
        times = [e.time for e in res.events if e.name == "time_event"]
        assert np.allclose(times, [0.25, 0.5, 0.75], rtol=0, atol=1e-12)
        err = np.max(np.abs(res["sq.y"] - _square_response(res.t)))
        assert err <= (1e-10 if solver["solver"] == "dop853" else 1e-9)


def test_fmi3_casadi_fmu_matches_fmpy_and_analytic(fmus):
    """CasADi's FMI 3 ME FMU driven by a native sine: == the exact solution and == simulate_fmu (CVode)."""
    lag = FMUBlock(fmus["lagme3"], name="lag")
    assert lag.fmi_major == 3 and isinstance(lag, ModelExchangeFMUBlock)
    assert {n: p.feedthrough for n, p in lag.output_ports.items()} == {"ys": (), "yf": ("u",)}
    b = blocks.DiagramBuilder(name="d")
    b.add(lag)
    b.add(L.Sine(amplitude=1.0, frequency=3.0, name="src"))
    b.connect("src.y", "lag.u")
    d = b.build()
    res = blocks.simulate(d, 2.0, record=["lag.ys", "lag.yf", "src.y"], record_dt=0.05, params={"lag.a": 1.5},
                          **TIGHT)
    a, w = 1.5, 3.0
    t = res.t
    # x' = -a x + sin(w t), x(0) = 0.5
    c = w / (a**2 + w**2)
    exact = (a * np.sin(w * t) - w * np.cos(w * t)) / (a**2 + w**2) + (0.5 + c) * np.exp(-a * t)
    assert np.max(np.abs(res["lag.ys"] - exact)) <= 1e-9
    assert np.max(np.abs(res["lag.yf"] - (exact + 0.5 * res["src.y"]))) <= 1e-9
    # the same FMU in FMPy (CVode) with a constant input (CVode rejects a densely tabulated one)
    b = blocks.DiagramBuilder(name="d2")
    lag2 = b.add(FMUBlock(fmus["lagme3"], name="lag"))
    b.add(L.Constant(0.7, name="src"))
    b.connect("src.y", "lag.u")
    res = blocks.simulate(b.build(), 2.0, record=["lag.ys", "lag.yf"], record_dt=0.05, **TIGHT)
    inp = np.array([(0.0, 0.7), (2.0, 0.7)], dtype=[("time", float), ("u", float)])
    ref = simulate_fmu(fmus["lagme3"], stop_time=2.0, output_interval=0.05, relative_tolerance=1e-10,
                       input=inp, fmi_type="ModelExchange")
    assert lag2.fmi_major == 3 and len(ref) == len(res.t)
    assert np.max(np.abs(res["lag.ys"] - ref["ys"])) < 1e-8
    assert np.max(np.abs(res["lag.yf"] - ref["yf"])) < 1e-8


def test_feedthrough_from_model_structure_decides_algebraic_loops(fmus):
    """yf depends on u (loop error when fed back directly); ys is a state output (loop is fine)."""
    def loop(port):
        lag = FMUBlock(fmus["lagme3"], name="lag")
        b = blocks.DiagramBuilder(name="d")
        b.add(lag)
        b.add(L.Gain(-1.0, name="k"))
        b.connect(f"lag.{port}", "k.u")
        b.connect("k.y", "lag.u")
        return b.build()

    with pytest.raises(AlgebraicLoopError) as info:
        loop("yf")
    assert "lag.yf" in str(info.value) and "lag.u" in info.value.loop
    d = loop("ys")
    res = blocks.simulate(d, 1.0, record=["lag.ys"], **TIGHT)
    # x' = -a x - x with a = 2: x = 0.5 exp(-3 t)
    assert np.max(np.abs(res["lag.ys"] - 0.5 * np.exp(-3.0 * res.t))) <= 1e-10


def test_closed_loop_me_fmu_with_native_integral_controller(fmus):
    """sq FMU (time events, feedthrough y) + native I controller == solve_ivp of the hand-written ODE."""
    sq = FMUBlock(fmus["sq"], name="plant")
    b = blocks.DiagramBuilder(name="loop")
    b.add(sq)
    b.add(L.Constant(0.3, name="r"))
    b.add(L.Sum("+-", name="err"))
    b.add(L.Integrator(x0=0.0, name="I"))
    b.add(L.Gain(1.5, name="Ki"))
    b.connect("r.y", "err.u0")
    b.connect("plant.y", "err.u1")
    b.connect("err.y", "I.u")
    b.connect("I.y", "Ki.u")
    b.connect("Ki.y", "plant.u")
    d = b.build()
    res = blocks.simulate(d, 1.2, record=["plant.y"], record_dt=0.01, **TIGHT)
    k, dd, T, Ki, r = 2.0, 0.5, 0.25, 1.5, 0.3

    def rhs(t, z, s):
        x, xi = z
        u = Ki * xi
        return [-k * x + s + u, r - (x + dd * u)]

    z, ts, ys = np.array([0.0, 0.0]), [], []
    edges = [0.0, 0.25, 0.5, 0.75, 1.0, 1.2]
    for i in range(len(edges) - 1):
        sol = solve_ivp(rhs, (edges[i], edges[i + 1]), z, args=(i % 2,), rtol=1e-12, atol=1e-14, dense_output=True)
        z = sol.y[:, -1]
        mask = (res.t >= edges[i]) & (res.t <= edges[i + 1])
        for t in res.t[mask]:
            x, xi = sol.sol(t)
            ts.append(t)
            ys.append(x + dd * Ki * xi)
    ours = np.interp(ts, res.t, res["plant.y"])
    assert np.max(np.abs(ours - np.array(ys))) <= 1e-8


def test_reset_reuse_and_parameters(fmus):
    """Repeated runs reuse one instance (reset); a parameter change acts; going back reproduces run 1."""
    ball, d = _ball_diagram(fmus)
    r1 = blocks.simulate(d, 1.5, record=["ball.h"], **TIGHT)
    r2 = blocks.simulate(d, 1.5, record=["ball.h"], params={"ball.e": 0.6}, **TIGHT)  # Zeno point 1.81 s
    r3 = blocks.simulate(d, 1.5, record=["ball.h"], **TIGHT)
    assert np.array_equal(r1["ball.h"], r3["ball.h"]) and np.array_equal(r1.t, r3.t)
    hits2 = [e.time for e in r2.events if e.direction == -1]
    assert abs(hits2[1] - _impacts(e=0.6)[1]) <= 1e-9
    assert ball.instantiations == 1


def test_state_save_restore_continues_with_internal_discrete_state(fmus):
    """The sq FMU keeps its square wave inside; only get_state/set_state continue it correctly."""
    def diagram():
        sq = FMUBlock(fmus["sq"], name="sq")
        b = blocks.DiagramBuilder(name="d")
        b.add(sq)
        b.add(L.Constant(0.2, name="u"))
        b.connect("u.y", "sq.u")
        return sq, b.build()

    sq, d = diagram()
    full = blocks.simulate(d, 1.0, record=["sq.y"], record_dt=0.05, **TIGHT)
    part = blocks.simulate(d, 0.6, record=["sq.y"], record_dt=0.05, **TIGHT)
    saved = sq.get_state()
    # a new block and diagram (as in another process) continue from the saved bytes and context
    sq2, d2 = diagram()
    ctx = d2.create_context()
    ctx.t, ctx.x[:], ctx.z[:] = part.context.t, part.context.x, part.context.z
    sq2.set_state(saved)
    cont = blocks.simulate(d2, 1.0, record=["sq.y"], record_dt=0.05, context=ctx, **TIGHT)
    ref = np.interp(cont.t, full.t, full["sq.y"])
    assert np.max(np.abs(cont["sq.y"] - ref)) <= 1e-9
    assert [round(e.time, 9) for e in cont.events] == [0.75, 1.0]
    # without the FMU state the square wave restarts: the continuation is wrong (the test can fail)
    sq3, d3 = diagram()
    ctx3 = d3.create_context()
    ctx3.t, ctx3.x[:], ctx3.z[:] = part.context.t, part.context.x, part.context.z
    wrong = blocks.simulate(d3, 1.0, record=["sq.y"], record_dt=0.05, context=ctx3, **TIGHT)
    assert np.max(np.abs(wrong["sq.y"] - np.interp(wrong.t, full.t, full["sq.y"]))) > 1e-2


def test_input_defaults_and_numeric_only(fmus):
    """input_defaults=True lets an input stay unconnected (FMU start value); symbolic paths refuse the block."""
    from blocks.errors import SymbolicUnsupportedError, UnconnectedInputError

    b = blocks.DiagramBuilder(name="d")
    b.add(FMUBlock(fmus["sq"], name="sq"))
    with pytest.raises(UnconnectedInputError, match="sq.u"):
        b.build()
    b = blocks.DiagramBuilder(name="d")
    sq = b.add(FMUBlock(fmus["sq"], name="sq", input_defaults=True))
    d = b.build()
    assert sq.input_ports["u"].default == 0.0
    res = blocks.simulate(d, 0.9, record=["sq.y"], **TIGHT)
    assert np.max(np.abs(res["sq.y"] - _square_response(res.t))) <= 1e-10
    with pytest.raises(SymbolicUnsupportedError, match="numeric-only"):
        blocks.linearize(d)


def test_missing_dependencies_attribute_means_all_inputs(fmus, tmp_path):
    """FMI: an output without a 'dependencies' attribute depends on everything, so it is feedthrough."""
    import zipfile

    src = fmus["lagme3"]
    dst = tmp_path / "nodeps.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<Output dependencies="3" valueReference="7"/>', b'<Output valueReference="7"/>')
            zout.writestr(item.filename, data)
    lag = FMUBlock(dst, name="lag")
    assert lag.output_ports["ys"].feedthrough == ("u",)
    b = blocks.DiagramBuilder(name="d")
    b.add(lag)
    b.add(L.Gain(-1.0, name="k"))
    b.connect("lag.ys", "k.u")
    b.connect("k.y", "lag.u")
    with pytest.raises(AlgebraicLoopError):
        b.build()


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("solver", [dict(solver="rk4", dt=0.01), dict(TIGHT)])
def test_discrete_inputs_are_set_in_event_mode(fmus, version, solver):
    """Discrete inputs (a Real and an Integer) reach the FMU in event mode, at t = 0 and at each hit of the hold
    feeding them; the FMU (like the Reference FMU Feedthrough) refuses them in continuous-time mode.

    Truth: x' = ud with ud held at 0.5 + sin(0.25 j) on [0.25 j, 0.25 (j + 1)), so x(0.25 k) is the sum of
    0.25 ud_j; yc = uc = sin(2 t) (continuous input); ko = k, the hold of 2 t at 0.5 s."""
    di = FMUBlock(fmus[f"di{version}"], kind="me", name="di")
    assert isinstance(di, ModelExchangeFMUBlock)
    b = blocks.DiagramBuilder(name="d")
    b.add(di)
    b.add(L.Sine(frequency=2.0, name="s2"))
    b.add(L.Sine(bias=0.5, name="s1"))
    b.add(L.ZeroOrderHold(0.25, name="hold_d"))
    b.add(L.Clock(name="clock"))
    b.add(L.Gain(2.0, name="two"))
    b.add(L.ZeroOrderHold(0.5, name="hold_k"))
    b.connect("s2.y", "di.uc")
    b.connect("s1.y", "hold_d.u")
    b.connect("hold_d.y", "di.ud")
    b.connect("clock.y", "two.u")
    b.connect("two.y", "hold_k.u")
    b.connect("hold_k.y", "di.k")
    d = b.build()
    res = blocks.simulate(d, 2.0, record_dt=0.05, record=["di.x", "di.yc", "di.yd", "di.ko"], **solver)
    assert res.status == "ok"
    t = res.t
    j = np.floor(t / 0.25 + 1e-9)
    ud = 0.5 + np.sin(0.25 * j)
    x = np.array([0.25 * np.sum(0.5 + np.sin(0.25 * np.arange(int(jj)))) for jj in j]) + (t - 0.25 * j) * ud
    assert np.max(np.abs(res["di.yd"] - ud)) <= 1e-15
    assert np.max(np.abs(res["di.x"] - x)) <= 1e-9
    assert np.max(np.abs(res["di.yc"] - np.sin(2.0 * t))) <= 1e-15
    assert np.array_equal(res["di.ko"], np.floor(t / 0.5 + 1e-9))
