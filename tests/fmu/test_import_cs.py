"""Co-simulation FMUs as blocks: agreement with FMPy's simulate_fmu, analytic closed loops, reuse, save/restore.

Truths: fmpy.simulate_fmu on the same FMU, inputs and communication grid (its master loop is
independent of ours); the exact discrete recursion of a first-order lag with exact steps.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import blocks
import fmu
from blocks import library as L

from _import_models import fmus  # noqa: F401  (session fixture)
from fmu.importer.cs import NO_STOP, CoSimulationFMUBlock
from fmu import FMUBlock


def _torque(t):
    return np.array([np.sin(3.0 * t), 0.5 * np.cos(2.0 * t)])


def _fmpy_input(ts, fn, names):
    arr = np.zeros(len(ts), dtype=[("time", float)] + [(n, float) for n in names])
    arr["time"] = ts
    vals = np.array([np.atleast_1d(fn(t)) for t in ts])
    for i, n in enumerate(names):
        arr[n] = vals[:, i]
    return arr


@pytest.mark.parametrize("key", ["arm2", "arm3"])
def test_exported_arm_matches_simulate_fmu(fmus, key):
    """Our FMI 2/3 exported arm, driven by a torque profile: block == simulate_fmu to 1e-12 at every point."""
    arm = FMUBlock(fmus[key], name="arm")
    assert isinstance(arm, CoSimulationFMUBlock) and arm.step == 0.01
    assert arm.input_ports["tau"].shape == (2,)
    assert arm.port_variables["tau"] == ["tau[0]", "tau[1]"]
    assert all(p.feedthrough == () for p in arm.output_ports.values())
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.export_input("arm.tau", name="tau")
    d = b.build()
    res = blocks.simulate(d, 1.0, dt=0.01, inputs={"tau": _torque}, params={"arm.m1": 1.5, "arm.l2": 0.45},
                          record=["arm.tip_x", "arm.tip_y", "arm.power"])
    ts = np.arange(101) * 0.01
    ref = simulate_fmu(fmus[key], stop_time=1.0, output_interval=0.01, start_values={"m1": 1.5, "l2": 0.45},
                       input=_fmpy_input(ts, _torque, ["tau[0]", "tau[1]"]))
    assert len(ref) == 101 and res.t.shape == (101,)
    # time-aligned: the sample at t_k shows y_FMU(t_k), as simulate_fmu reports it
    for ours, theirs in (("arm.tip_x", "tip.x"), ("arm.tip_y", "tip.y"), ("arm.power", "power")):
        assert np.max(np.abs(res[ours] - ref[theirs])) <= 1e-12
    # the parameter reached the FMU: the default parameters give a different trajectory
    ref0 = simulate_fmu(fmus[key], stop_time=1.0, output_interval=0.01,
                        input=_fmpy_input(ts, _torque, ["tau[0]", "tau[1]"]))
    assert np.max(np.abs(ref0["tip.x"] - ref["tip.x"])) > 1e-3


def test_pythonfmu_matches_simulate_fmu_and_exact_solution(fmus):
    """A pythonfmu (Python-backed FMI 2 CS) FMU: == simulate_fmu, and == the exact step recursion."""
    lag = FMUBlock(fmus["pylag"], name="lag", step=0.1)
    b = blocks.DiagramBuilder(name="d")
    b.add(lag)
    b.export_input("lag.u", name="u")
    d = b.build()
    u = lambda t: np.sin(2.0 * t)  # noqa: E731
    res = blocks.simulate(d, 2.0, dt=0.1, inputs={"u": u}, params={"lag.a": 1.5}, record=["lag.y"])
    ts = np.arange(21) * 0.1
    ref = simulate_fmu(fmus["pylag"], stop_time=2.0, output_interval=0.1, input=_fmpy_input(ts, u, ["u"]),
                       start_values={"a": 1.5})
    assert np.max(np.abs(res["lag.y"] - ref["y"])) <= 1e-12
    a, bb, h = 1.5, 3.0, 0.1
    x, exact = 0.5, [0.5]
    for k in range(20):
        x = np.exp(-a * h) * x + (1 - np.exp(-a * h)) * bb / a * u(k * h)
        exact.append(x)
    assert np.max(np.abs(res["lag.y"] - np.array(exact))) <= 1e-12
    # the Python-backed FMU is reused too: reset() between runs, identical second run
    again = blocks.simulate(d, 2.0, dt=0.1, inputs={"u": u}, params={"lag.a": 1.5}, record=["lag.y"])
    assert np.array_equal(again["lag.y"], res["lag.y"]) and lag.instantiations == 1


def test_closed_loop_with_native_controller_is_the_jacobi_recursion(fmus):
    """FMU plant + native P controller u = K (r - y): u(t_k) uses y_FMU(t_k), as a Jacobi master does."""
    lag = FMUBlock(fmus["pylag"], name="plant", step=0.05)
    b = blocks.DiagramBuilder(name="loop")
    b.add(lag)
    b.add(L.Constant(1.0, name="r"))
    b.add(L.Sum("+-", name="err"))
    b.add(L.Gain(0.8, name="K"))
    b.connect("r.y", "err.u0")
    b.connect("plant.y", "err.u1")
    b.connect("err.y", "K.u")
    b.connect("K.y", "plant.u")
    d = b.build()  # no algebraic loop: the CS block's outputs have no feedthrough
    res = blocks.simulate(d, 3.0, dt=0.05, record=["plant.y", "K.y"])
    a, bb, h, K = 2.0, 3.0, 0.05, 0.8
    y, ys = 0.5, [0.5]
    for _ in range(60):
        y = np.exp(-a * h) * y + (1 - np.exp(-a * h)) * bb / a * K * (1.0 - y)
        ys.append(y)
    ys = np.array(ys)
    assert np.max(np.abs(res["plant.y"] - ys)) <= 1e-12
    assert np.max(np.abs(res["K.y"] - K * (1.0 - ys))) <= 1e-12
    # closed-loop steady state b K / (a + b K) (the recursion converges to it)
    assert abs(res["plant.y"][-1] - bb * K / (a + bb * K)) < 1e-6


def test_cs_output_breaks_loops_but_me_feedthrough_would_not(fmus):
    """The arm's 'power' output depends on tau directly, yet as CS it cannot form an algebraic loop."""
    arm = FMUBlock(fmus["arm2"], name="arm")
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.add(L.Function(lambda p: np.array([-0.1 * p, 0.0]), input_shapes=[()], output_shape=(2,), name="fb"))
    b.connect("arm.power", "fb.u")
    b.connect("fb.y", "arm.tau")
    d = b.build()
    res = blocks.simulate(d, 0.2, dt=0.01, record=["arm.power", "fb.y"])
    # the feedback the FMU received at t_k is computed from the output shown at t_k, y_FMU(t_k)
    assert np.all(np.isfinite(res["arm.power"]))
    assert np.allclose(res["fb.y"][:, 0], -0.1 * res["arm.power"], rtol=0, atol=1e-15)


def test_reset_reuse_gives_identical_runs(fmus):
    """Two runs of one block: identical results, one instantiation (reset() between runs)."""
    arm = FMUBlock(fmus["arm3"], name="arm")
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.export_input("arm.tau", name="tau")
    d = b.build()
    r1 = blocks.simulate(d, 0.5, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"])
    r2 = blocks.simulate(d, 0.5, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"], params={"arm.m2": 2.0})
    r3 = blocks.simulate(d, 0.5, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"])
    assert np.array_equal(r1["arm.tip_x"], r3["arm.tip_x"])
    assert np.max(np.abs(r1["arm.tip_x"] - r2["arm.tip_x"])) > 1e-4
    assert arm.instantiations == 1


@pytest.mark.parametrize("key", ["arm2", "arm3"])
def test_state_save_restore_continues_exactly(fmus, key):
    """Run 0 -> 0.4, save; run 0.4 -> 1 from the saved state and context == one run 0 -> 1."""
    arm = FMUBlock(fmus[key], name="arm")
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.export_input("arm.tau", name="tau")
    d = b.build()
    full = blocks.simulate(d, 1.0, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"])
    first = blocks.simulate(d, 0.4, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"])
    saved, ctx = arm.get_state(), first.context
    assert isinstance(saved, bytes)
    blocks.simulate(d, 0.7, dt=0.01, inputs={"tau": _torque})  # disturb the instance in between
    arm.set_state(saved)
    second = blocks.simulate(d, 1.0, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"], context=ctx)
    assert np.max(np.abs(second["arm.tip_x"] - full["arm.tip_x"][40:])) <= 1e-15
    # a restored state is used once: the next run starts from the beginning again
    again = blocks.simulate(d, 1.0, dt=0.01, inputs={"tau": _torque}, record=["arm.tip_x"])
    assert np.array_equal(again["arm.tip_x"], full["arm.tip_x"])


def test_output_selection_and_start_values(fmus):
    """outputs= keeps only the named ports; start_values= writes a state before initialization."""
    arm = FMUBlock(fmus["arm2"], name="arm", outputs=["tip.x", "power"], start_values={"q[0]": 0.0})
    assert sorted(arm.output_ports) == ["power", "tip_x"]
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.export_input("arm.tau", name="tau")
    d = b.build()
    ctx = d.create_context()
    # initial outputs are read after initialization: with q = (0, -0.2), tip.x = l1 + l2 cos(-0.2)
    z0 = ctx.discrete_state("arm")
    assert z0.shape == (3,) and abs(z0[0] - (0.5 + 0.4 * np.cos(-0.2))) <= 1e-14 and z0[2] == NO_STOP


def test_fmi3_array_variables_become_shaped_ports_and_parameters(fmus):
    """FMI 3 <Dimension> arrays: u, y of shape (3,), parameter a of shape (3,); == simulate_fmu and exact steps."""
    v = FMUBlock(fmus["vec3"], name="v")
    assert v.fmi_major == 3 and v.step == 0.05
    assert v.input_ports["u"].shape == (3,) and v.output_ports["y"].shape == (3,)
    assert v.parameters["a"].shape == (3,) and np.array_equal(v.parameters["a"].default, [1.0, 2.0, 3.0])
    assert np.array_equal(v.parameters["x0"].default, [0.5, -0.5, 1.0])
    b = blocks.DiagramBuilder(name="d")
    b.add(v)
    b.export_input("v.u", name="u")
    d = b.build()
    f = lambda t: np.array([np.sin(t), 1.0, np.cos(2 * t)])  # noqa: E731
    a = np.array([0.5, 4.0, 1.5])
    res = blocks.simulate(d, 1.0, dt=0.05, inputs={"u": f}, record=["v.y"], params={"v.b": 2.0, "v.a": a})
    ts = np.arange(21) * 0.05
    inp = np.zeros(len(ts), dtype=[("time", float), ("u", float, (3,))])
    inp["time"], inp["u"] = ts, [f(t) for t in ts]
    ref = simulate_fmu(fmus["vec3"], stop_time=1.0, output_interval=0.05, input=inp,
                       start_values={"b": 2.0, "a": a})
    assert res["v.y"].shape == (21, 3)
    assert np.max(np.abs(res["v.y"] - ref["y"])) <= 1e-12
    x, h = np.array([0.5, -0.5, 1.0]), 0.05
    for k in range(21):
        assert np.max(np.abs(res["v.y"][k] - x)) <= 1e-13
        x = np.exp(-a * h) * x + (1 - np.exp(-a * h)) * 2.0 * f(k * h) / a


def test_fmi3_state_save_restore_and_logged_error(fmus):
    """FMI 3 FMU state continues a run; a rejected parameter shows the FMU's own log line."""
    from fmu.importer.errors import FMUCallError

    v = FMUBlock(fmus["vec3"], name="v")
    b = blocks.DiagramBuilder(name="d")
    b.add(v)
    b.add(L.Constant(np.array([1.0, -1.0, 0.5]), name="c"))
    b.connect("c.y", "v.u")
    d = b.build()
    full = blocks.simulate(d, 1.0, dt=0.05, record=["v.y"])
    part = blocks.simulate(d, 0.5, dt=0.05, record=["v.y"])
    saved = v.get_state()
    blocks.simulate(d, 0.3, dt=0.05)
    v.set_state(saved)
    cont = blocks.simulate(d, 1.0, dt=0.05, record=["v.y"], context=part.context)
    assert np.max(np.abs(cont["v.y"] - full["v.y"][10:])) <= 1e-15
    with pytest.raises(FMUCallError) as info:
        blocks.simulate(d, 1.0, dt=0.05, params={"v.a": [1.0, 0.0, 2.0]})
    assert info.value.function == "fmi3ExitInitializationMode"
    assert any("every element of a must be > 0" in line for line in info.value.log)


class _NativeArm(blocks.Block):
    """The arm of the export tests written in numpy (``_models.arm_rhs``) as a continuous block."""

    symbolic = False

    def __init__(self, name="arm"):
        import _models

        super().__init__(name)
        self._m = _models
        self.declare_input("tau", (2,))
        self.declare_state((4,), initial=_models.X0)
        self.declare_output("tip_x", (), lambda ctx: self._tip(ctx)[0], feedthrough=())
        self.declare_output("tip_y", (), lambda ctx: self._tip(ctx)[1], feedthrough=())

    def _tip(self, ctx):
        return self._m.arm_outputs(ctx.x, np.zeros(2), self._m.P0)[:2]

    def derivatives(self, ctx):
        return self._m.arm_rhs(ctx.x, ctx.u["tau"], self._m.P0)


def _tip_controller():
    # a tip-position P controller with gravity bias (numeric, direct feedthrough)
    return L.Function(lambda tx, ty: np.array([4.0 * (0.6 - tx) + 9.0, 3.0 * (0.3 - ty) + 2.0]),
                      input_shapes=[(), ()], output_shape=(2,), name="ctrl")


@pytest.mark.parametrize("key", ["arm2", "arm3"])
def test_closed_loop_fmu_equals_native_sampled_data_loop(fmus, key):
    """Controller around the arm FMU == the same controller around the native arm behind a ZOH(h).

    Same sampled-data scheme: tau_k = C(tip(t_k)) held on [t_k, t_{k+1}), RK4 at 1 ms inside
    both plants; both show tip(t_k) at t_k.
    """
    def loop(plant, zoh):
        b = blocks.DiagramBuilder(name="loop")
        b.add(plant)
        b.add(_tip_controller())
        b.connect("arm.tip_x", "ctrl.u0")
        b.connect("arm.tip_y", "ctrl.u1")
        if zoh:
            b.add(L.ZeroOrderHold(0.01, shape=(2,), name="zoh"))
            b.connect("ctrl.y", "zoh.u")
            b.connect("zoh.y", "arm.tau")
        else:
            b.connect("ctrl.y", "arm.tau")
        return b.build()

    res_fmu = blocks.simulate(loop(FMUBlock(fmus[key], name="arm"), False), 1.5, dt=0.01,
                              record=["arm.tip_x", "arm.tip_y"])
    res_nat = blocks.simulate(loop(_NativeArm(), True), 1.5, solver="rk4", dt=1e-3, record_dt=0.01,
                              record=["arm.tip_x", "arm.tip_y"])
    assert res_nat.t.shape == res_fmu.t.shape == (151,)
    for s in ("arm.tip_x", "arm.tip_y"):
        assert np.max(np.abs(res_fmu[s] - res_nat[s])) <= 1e-12
    # the loop does something: the tip moves by centimetres
    assert np.ptp(res_nat["arm.tip_x"]) > 0.01


def test_continuous_block_downstream_sees_the_output_held(fmus):
    """FMU -> Integrator: between communication points the FMU shows y_FMU(t_k), so with Euler steps
    of h/4 the integral at t_k is the rectangle sum h (y_0 + ... + y_{k-1}) of simulate_fmu's outputs."""
    lag = fmu.FMUBlock(fmus["pylag"], name="lag", step=0.1)
    b = blocks.DiagramBuilder(name="d")
    b.add(lag)
    b.add(L.Integrator(shape=(), name="int"))
    b.connect("lag.y", "int.u")
    b.export_input("lag.u", name="u")
    d = b.build()
    u = lambda t: np.cos(3.0 * t)  # noqa: E731
    res = blocks.simulate(d, 2.0, solver="euler", dt=0.025, inputs={"u": u}, record=["lag.y", "int.y"])
    ts = np.arange(21) * 0.1
    ref = simulate_fmu(fmus["pylag"], stop_time=2.0, output_interval=0.1, input=_fmpy_input(ts, u, ["u"]))
    on_grid = np.arange(0, len(res.t), 4)
    assert np.max(np.abs(res["lag.y"][on_grid] - ref["y"])) <= 1e-12
    rect = np.concatenate([[0.0], 0.1 * np.cumsum(ref["y"][:-1])])
    assert np.max(np.abs(res["int.y"][on_grid] - rect)) <= 1e-12
    # and the recorded output is held between the communication points
    assert np.array_equal(res["lag.y"], np.repeat(ref["y"], 4)[: len(res.t)])


def test_rk4_stage_at_the_next_point_still_reads_the_held_output(fmus):
    """As behind any discrete block: RK4's last stage at t_{k+1} reads y_FMU(t_k), so an integrator of the
    FMU output stepped at h is the rectangle sum (reading y(t_{k+1}) there would give h (5 y_k + y_{k+1}) / 6).
    The block is discrete at (h, 0) and ends runs by a stop time, not a guard evaluated at every step."""
    lag = fmu.FMUBlock(fmus["pylag"], name="lag", step=0.1)
    assert lag.sample_time.is_discrete and lag.sample_time.period == 0.1 and lag.events == []
    assert lag.stop_time is not None and lag.stop_time.name == "terminated"
    b = blocks.DiagramBuilder(name="d")
    b.add(lag)
    b.add(L.Integrator(shape=(), name="int"))
    b.connect("lag.y", "int.u")
    b.export_input("lag.u", name="u")
    u = lambda t: np.cos(3.0 * t)  # noqa: E731
    res = blocks.simulate(b.build(), 2.0, solver="rk4", dt=0.1, inputs={"u": u}, record=["lag.y", "int.y"])
    ref = simulate_fmu(fmus["pylag"], stop_time=2.0, output_interval=0.1,
                       input=_fmpy_input(np.arange(21) * 0.1, u, ["u"]))
    assert np.max(np.abs(res["lag.y"] - ref["y"])) <= 1e-12
    rect = np.concatenate([[0.0], 0.1 * np.cumsum(ref["y"][:-1])])
    assert np.max(np.abs(res["int.y"] - rect)) <= 1e-12


@pytest.mark.parametrize("key", ["stair2", "stair3"])
def test_fmu_that_ends_the_simulation_ends_the_run_cleanly(fmus, key):
    """A Stair-like FMU stops itself at 9 s (FMI 2 Discard + fmi2Terminated, FMI 3 terminateSimulation):
    the run ends there with status "terminated" and the result simulate_fmu gives, sample for sample."""
    st = fmu.FMUBlock(fmus[key], name="stair")
    b = blocks.DiagramBuilder(name="d")
    b.add(st)
    b.add(L.Integrator(shape=(), name="int"))  # a continuous block beside it: the solver stops at 9 s too
    b.connect("stair.counter", "int.u")
    d = b.build()
    ref = simulate_fmu(fmus[key], stop_time=10.0, output_interval=0.2)
    for solver in (dict(solver="euler", dt=0.2), dict(solver="rk4", dt=0.1, record_dt=0.2),
                   dict(solver="rk45", record_dt=0.2)):
        res = blocks.simulate(d, 10.0, record=["stair.counter", "int.y"], **solver)
        assert res.status == "terminated" and "stair.terminated" in res.message
        assert [(e.block, e.name) for e in res.events] == [("stair", "terminated")]
        assert abs(res.events[0].time - 9.0) <= 1e-12 and abs(res.t[-1] - 9.0) <= 1e-12
        assert len(res.t) == len(ref) == 46 and np.max(np.abs(res.t - ref["time"])) <= 1e-12
        assert np.array_equal(res["stair.counter"], ref["counter"].astype(float))
        if solver["solver"] == "euler":  # counter k held on [k-1, k): its integral to 9 s is 1 + ... + 9
            assert abs(res["int.y"][-1] - sum(range(1, 10))) <= 1e-9
    # the block runs again from the start after a terminated run
    again = blocks.simulate(d, 5.0, solver="rk4", dt=0.2, record=["stair.counter"])
    assert again.status == "ok" and again["stair.counter"][-1] == 6.0 and st.instantiations == 1


@pytest.mark.parametrize("key", ["arm2", "arm3"])
def test_a_call_failing_mid_run_names_the_function_and_time(fmus, key):
    """The step loop's direct C calls keep the typed error: the FMU rejects a NaN torque at t = 0.5 s."""
    from fmu.importer.errors import FMUCallError

    arm = FMUBlock(fmus[key], name="arm")
    b = blocks.DiagramBuilder(name="d")
    b.add(arm)
    b.export_input("arm.tau", name="tau")
    d = b.build()
    with pytest.raises(FMUCallError) as info:
        blocks.simulate(d, 1.0, dt=0.01, inputs={"tau": lambda t: _torque(t) if t < 0.5 - 1e-9 else np.full(2, np.nan)})
    err = info.value
    assert err.function == ("fmi2SetReal" if key == "arm2" else "fmi3SetFloat64") and err.status == 3
    assert abs(err.time - 0.5) < 1e-12 and any("finite" in line for line in err.log)
    assert err.result is not None and abs(err.result.t[-1] - 0.49) < 1e-12
