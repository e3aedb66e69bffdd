"""``record_dt`` and the run limits mean the same on the interpreted, fused and batch paths.

The loop is the sampled-data PI loop of test_sampled_data (ZOH at 10 ms, tustin PI with D != 0,
continuous plant), with a witness event on the plant output. Recorded every 50 ms, every path keeps
the samples ``k * 0.05`` and the final instant, equal to python-control's discrete closed loop; the
witness event is located from every step whatever ``record_dt``. ``res.solver`` is what ran.
"""

import control as ct
import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks.compiled.kernel_runs import batch_simulate
from blocks.errors import RunLimitError

TS, DT, REC = 0.01, 1e-3, 0.05
T_FINAL = 1.2345  # not on the recording grid, nor on the step grid
PLANT = ct.tf([1.0], [1.0, 3.0, 2.0])
PI = ct.c2d(ct.tf([2.0, 1.0], [1.0, 0.0]), TS, "tustin")


class Level(blocks.Block):
    """A witness event when its input rises through ``level``."""

    def __init__(self, level, *, name=None):
        super().__init__(name)
        self.declare_input("u", (1,))
        self.declare_event("up", lambda c: c.u["u"][0] - level, direction=1)


def _loop():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.ZeroOrderHold(TS, shape=(1,), name="zoh"))
    b.add(L.TransferFunction(PI, name="ctrl"))
    b.add(L.TransferFunction(PLANT, name="plant"))
    b.add(Level(0.5, name="lvl"))
    for a, c in [("r.y", "e.u0"), ("e.y", "zoh.u"), ("zoh.y", "ctrl.u"), ("ctrl.y", "plant.u"),
                 ("plant.y", "e.u1"), ("plant.y", "lvl.u")]:
        b.connect(a, c)
    return b.build()


@pytest.fixture(scope="module")
def runs():
    d = _loop()
    kw = dict(record=["plant.y", "ctrl.y"], record_dt=REC)
    interp = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, record_states=True, **kw)
    fused = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, fused=True, record_states=True, **kw)
    every = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, record=["plant.y"])
    batch = batch_simulate(d, [{}, {}], T_FINAL, dt=DT, **kw)
    scalar = batch_simulate(d, [{}], T_FINAL, dt=DT, simd=False, **kw)
    return dict(interp=interp, fused=fused, batch=batch[0], batch2=batch[1], scalar=scalar[0], every=every)


def test_every_path_keeps_the_same_samples(runs):
    grid = np.append(np.arange(int(T_FINAL / REC) + 1) * REC, T_FINAL)
    for name in ("interp", "fused", "batch", "batch2", "scalar"):
        res = runs[name]
        assert res.status == "ok", name
        np.testing.assert_allclose(res.t, grid, rtol=0, atol=1e-12, err_msg=name)
        for sig in ("plant.y", "ctrl.y"):
            assert res[sig].shape == (len(grid), 1), (name, sig)
            np.testing.assert_allclose(res[sig], runs["interp"][sig], rtol=0, atol=1e-12, err_msg=f"{name} {sig}")
    np.testing.assert_allclose(runs["fused"].x, runs["interp"].x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs["fused"].z, runs["interp"].z, rtol=0, atol=1e-12)
    assert runs["fused"].x.shape[0] == len(grid)


def test_the_samples_are_the_discrete_closed_loop(runs):
    # independent truth at the recorded instants on the sampling grid: python-control's closed loop
    n = int(T_FINAL / TS)
    cl = ct.feedback(ct.series(ct.ss(PI), ct.c2d(ct.ss(PLANT), TS, "zoh")), 1)
    y = ct.forced_response(cl, np.arange(n + 1) * TS, np.ones(n + 1)).outputs
    k = np.arange(int(T_FINAL / REC) + 1) * int(round(REC / TS))
    for name in ("interp", "fused", "batch"):
        np.testing.assert_allclose(runs[name]["plant.y"][:-1, 0], y[k], rtol=0, atol=1e-12, err_msg=name)


def test_witness_events_come_from_every_step(runs):
    # the event of the run recorded at every step, on every path (fused/batch interpolate between steps)
    ref = runs["every"]
    i = int(np.flatnonzero(ref["plant.y"][:, 0] >= 0.5)[0])
    for name in ("interp", "fused", "batch"):
        ev = runs[name].events
        assert [(e.block, e.name) for e in ev] == [("lvl", "up")], name
        assert ref.t[i - 1] <= ev[0].time <= ref.t[i], name  # inside the step, not a 50 ms recording interval


def test_results_report_what_ran(runs):
    for name in ("interp", "fused", "batch"):
        s = runs[name].solver
        assert s["record_dt"] == REC and s["dt"] == DT and s["solver"] == "rk4", name
    assert runs["fused"].solver["fused"] and runs["batch"].solver["batch"]
    again = blocks.simulate(_loop(), T_FINAL, config=blocks.SolverConfig.from_dict(runs["fused"].solver),
                            record=["plant.y"])
    np.testing.assert_allclose(again["plant.y"], runs["fused"]["plant.y"], rtol=0, atol=0)


@pytest.mark.parametrize("fused", [False, True], ids=["interpreted", "fused"])
def test_max_steps_stops_both_paths_at_the_same_instant(fused):
    d = _loop()
    with pytest.raises(RunLimitError) as info:
        blocks.simulate(d, 100.0, dt=DT, record=["plant.y"], record_dt=REC, max_steps=300, fused=fused)
    e = info.value
    assert e.limit == "max_steps" and e.result.status == "error"
    np.testing.assert_allclose(e.result.t[-1], 300 * DT, rtol=0, atol=1e-12)
    whole = blocks.simulate(d, 300 * DT, dt=DT, record=["plant.y"], record_dt=REC)
    np.testing.assert_allclose(e.result["plant.y"], whole["plant.y"], rtol=0, atol=1e-12)


def test_max_wall_time_stops_the_fused_path_with_the_run_so_far():
    d = _loop()
    with pytest.raises(RunLimitError) as info:  # a limit no run of 1e6 steps can meet
        blocks.simulate(d, 1000.0, dt=DT, record=["plant.y"], record_dt=1.0, max_wall_time=1e-9, fused=True)
    res = info.value.result
    assert info.value.limit == "max_wall_time" and 0 < res.t[-1] < 1000.0
    np.testing.assert_allclose(res.t[:-1], np.arange(len(res.t) - 1) * 1.0, rtol=0, atol=1e-9)


def test_a_fused_buffer_too_large_for_memory_is_refused_before_allocating(monkeypatch):
    """The compiled loop keeps every step until the run ends: a run whose buffer would not fit is a typed
    error naming what to change, before any allocation (here the machine is made to have 1 MiB)."""
    import blocks.sim.guards as G
    from blocks.errors import SolverConfigError
    monkeypatch.setattr(G, "memory_bytes", lambda: 2.0 ** 20)
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i")); b.add(L.Gain(-1.0, name="k"))
    b.connect("i.y", "k.u"); b.connect("k.y", "i.u")
    d = b.build()
    with pytest.raises(SolverConfigError, match="keeps every one of the 200001 steps.*fused=False"):
        blocks.simulate(d, 200.0, solver="rk4", dt=1e-3, fused=True, record_dt=1.0)
    with pytest.raises(SolverConfigError, match="batch_simulate keeps every one"):
        blocks.batch_simulate(d, [{}, {}], 200.0, solver="rk4", dt=1e-3, record_dt=1.0)
    res = blocks.simulate(d, 1.0, solver="rk4", dt=1e-3, fused=True)  # a run that fits is not refused
    assert abs(res["i.y"][-1] - np.exp(-1.0)) < 1e-12
