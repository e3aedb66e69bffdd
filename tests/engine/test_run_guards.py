"""Runs that cannot go wrong silently: Zeno and missed crossings, run limits, stiffness hints, Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import blocks
from blocks import Block
from blocks import errors as E
from _blocks import BouncingBall

G, E_REST = 9.81, 0.8


def ball():
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    return b.build()


def impact_times(n):
    """Analytic impacts of a ball dropped from 1 m: t1 = sqrt(2/g), then flights of 2 v_k / g, v_k = e^k v0."""
    v0 = np.sqrt(2 * G)
    return np.sqrt(2 / G) + np.concatenate([[0.0], np.cumsum(2 * v0 * E_REST ** np.arange(1, n) / G)])


T_ZENO = np.sqrt(2 / G) * (1 + 2 * E_REST / (1 - E_REST))  # 4.0637 s: the impacts accumulate here


@pytest.mark.parametrize("solver, kw", [("rk4", {"dt": 1e-3}), ("rk45", {}), ("radau", {})])
def test_bouncing_ball_never_ends_ok_below_the_floor(solver, kw):
    # rk4 used to miss every impact once a flight was shorter than a step: h(6) = -18 m, status "ok"
    with pytest.raises(E.ZenoError) as ei:
        blocks.simulate(ball(), 6.0, solver=solver, **kw)
    err = ei.value
    assert err.block == "ball" and "impact" in str(err) and "Zeno" in str(err)
    assert T_ZENO - 2e-3 < err.time <= T_ZENO + 1e-9
    res = err.result
    assert res is not None and res.status == "error"
    assert res["ball.h"].min() > -1e-9 and res.context.x[0] > -1e-9
    # the bounces before the accumulation point are the analytic ones (RK4 is exact on a parabola)
    te = np.array([ev.time for ev in res.events])
    assert len(te) >= 40
    np.testing.assert_allclose(te[:40], impact_times(40), rtol=0, atol=1e-9)


def test_euler_ball_stays_above_the_floor():
    res = blocks.simulate(ball(), 6.0, solver="euler", dt=1e-3)
    assert res["ball.h"].min() > -1e-9


def test_max_steps_stops_with_the_run_so_far():
    for solver, kw in (("rk4", {"dt": 1e-3}), ("rk4", {"dt": 1e-3, "progress": True}), ("rk45", {})):
        with pytest.raises(E.RunLimitError) as ei:
            blocks.simulate(ball(), 10.0, solver=solver, max_steps=150, **kw)
        err = ei.value
        assert err.limit == "max_steps" and "max_steps=150" in str(err)
        res = err.result
        assert res.status == "error" and res.stats["steps"] == 150
        assert res.t[-1] == pytest.approx(err.time) and res.context.t == pytest.approx(err.time)
        if solver == "rk4":
            assert err.time == pytest.approx(0.150, abs=1e-12) and len(res.t) == 151
    res = blocks.simulate(ball(), 0.15, dt=1e-3, max_steps=150)  # exactly enough steps: no error
    assert res.status == "ok" and res.t[-1] == pytest.approx(0.15)


class VanDerPol(Block):
    """x1' = x2, x2' = mu (1 - x1^2) x2 - x1."""

    def __init__(self, mu, name="vdp"):
        super().__init__(name)
        self.declare_state((2,), [2.0, 0.0])
        self.declare_parameter("mu", mu)
        self.declare_output("x", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        x1, x2 = c.x[0], c.x[1]
        return c.xp.stack([x2, c.p["mu"] * (1 - x1 * x1) * x2 - x1])


class Lag(Block):
    def __init__(self, name="lag"):
        super().__init__(name)
        self.declare_input("u", (2,))
        self.declare_state((1,), [0.0])
        self.declare_output("y", (1,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return c.u["u"][:1] - c.x


def stiff_vdp():
    b = blocks.DiagramBuilder()
    b.add(VanDerPol(1e6))
    b.add(Lag())
    b.connect("vdp.x", "lag.u")
    return b.build()


def analytic_fastest_eigenvalue(x, mu=1e6):
    J = np.array([[0.0, 1.0], [-2 * mu * x[0] * x[1] - 1.0, mu * (1 - x[0] ** 2)]])
    w = np.linalg.eigvals(J)
    return w[np.argmax(np.abs(w))]


def test_stiff_van_der_pol_under_rk45_stops_at_max_wall_time_naming_a_stiff_solver(capsys):
    t = time.perf_counter()
    with pytest.raises(E.RunLimitError) as ei:
        blocks.simulate(stiff_vdp(), 1.0, solver="rk45", max_wall_time=1.0, progress=True)
    elapsed = time.perf_counter() - t
    err = ei.value
    assert err.limit == "max_wall_time" and elapsed < 5.0
    assert err.block == "vdp" and "'radau'" in str(err) and "block 'vdp'" in str(err)
    res = err.result
    # time crawls: steps of about 1e-6 s (3 / |lambda|), so a second of wall time covers a few hundredths at most
    assert res.stats["steps"] > 100 and len(res.t) == res.stats["steps"] + 1 and res.t[-1] < 0.05
    assert res.t[-1] / res.stats["steps"] < 1e-5
    lam = analytic_fastest_eigenvalue(res.context.x[:2])
    assert abs(err.eigenvalue - lam) < 1e-4 * abs(lam) and lam.real < -1e6
    assert " steps]" in capsys.readouterr().err  # the progress bar counts steps while time crawls
    ok = blocks.simulate(stiff_vdp(), 1.0, solver="radau", max_wall_time=30.0)  # the suggested solver finishes
    assert ok.status == "ok" and ok.t[-1] == 1.0


def test_crawling_explicit_solver_warns_about_the_stiff_block(monkeypatch):
    from blocks.sim.adaptive import Adaptive
    monkeypatch.setattr(Adaptive, "STALL_STEPS", 300)
    with pytest.warns(E.StiffnessWarning, match="block 'vdp'.*radau"):
        with pytest.raises(E.RunLimitError):
            blocks.simulate(stiff_vdp(), 1.0, solver="rk45", max_steps=400)


def test_solver_failure_names_the_escaping_block():
    class Blowup(Block):
        def __init__(self):
            super().__init__("bomb")
            self.declare_state((1,), [1.0])
            self.declare_output("y", (1,), lambda c: c.x, feedthrough=())

        def derivatives(self, c):
            return c.x * c.x

    b = blocks.DiagramBuilder()
    b.add(Blowup())
    b.add(Lag())
    b.add(VanDerPol(1.0))
    b.connect("vdp.x", "lag.u")
    with pytest.raises(E.SolverFailureError) as ei:
        blocks.simulate(b.build(), 2.0, solver="rk45")
    assert ei.value.block == "bomb" and abs(ei.value.time - 1.0) < 1e-3  # escape at t = 1/x0
    assert len(ei.value.result.t) > 10


@pytest.mark.parametrize("kw, named", [
    ({"solver": "rk45", "dt": 1e-3}, "dt"), ({"solver": "rk4", "rtol": 1e-3}, "rtol"),
    ({"solver": "rk4", "atol": 1e-3}, "atol"), ({"solver": "euler", "max_step": 0.1}, "max_step"),
])
def test_keywords_the_solver_ignores_are_rejected(kw, named):
    with pytest.raises(E.SolverConfigError) as ei:
        blocks.simulate(ball(), 0.1, **kw)
    msg = str(ei.value)
    assert ei.value.parameter == named and named in msg
    assert ("rk4" in msg) if named == "dt" else ("rk45" in msg and "radau" in msg)
    with pytest.raises(E.SolverConfigError):
        blocks.SolverConfig(**kw)


def test_result_reports_only_the_options_that_ran():
    res = blocks.simulate(ball(), 0.1, dt=1e-2)
    assert res.solver["rtol"] is None and res.solver["dt"] == 1e-2
    res = blocks.simulate(ball(), 0.1, solver="rk45")
    assert res.solver["dt"] is None and res.solver["rtol"] == 1e-6 and res.solver["max_step"] == "inf"
    again = blocks.simulate(ball(), 0.1, config=blocks.SolverConfig.from_dict(res.solver))
    assert np.array_equal(again["ball.h"], res["ball.h"])


CHILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    import blocks
    from blocks import Block
    from blocks.errors import SimulationInterrupted

    class Osc(Block):
        def __init__(self):
            super().__init__("osc")
            self.declare_state((2,), [1.0, 0.0])
            self.declare_output("y", (2,), lambda c: c.x, feedthrough=())
        def derivatives(self, c):
            return np.array([c.x[1], -c.x[0]])

    b = blocks.DiagramBuilder()
    b.add(Osc())
    d = b.build()
    blocks.simulate(d, 0.01, solver=sys.argv[1])  # imports and first calls out of the way
    print("running", flush=True)
    try:
        blocks.simulate(d, 1e5, solver=sys.argv[1], record_dt=0.01)
        out = {"caught": "nothing"}
    except SimulationInterrupted as e:
        r = e.result
        y = r["osc.y"]
        out = {"caught": type(e).__name__, "keyboard": isinstance(e, KeyboardInterrupt), "status": r.status,
               "n": len(r.t), "t_last": float(r.t[-1]), "time": e.time, "ctx_t": r.context.t,
               "err": float(np.abs(y[:, 0] - np.cos(r.t)).max()), "msg": str(e)}
    print(json.dumps(out), flush=True)
""")


@pytest.mark.parametrize("solver", ["rk4", "rk45"])
def test_sigint_stops_a_run_with_the_result_so_far(tmp_path, solver):
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    p = subprocess.Popen([sys.executable, str(script), solver], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        assert p.stdout.readline().strip() == "running"
        time.sleep(1.0)
        os.kill(p.pid, signal.SIGINT)
        out, errtext = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, errtext
    info = json.loads(out.strip().splitlines()[-1])
    assert info["caught"] == "SimulationInterrupted" and info["keyboard"] and info["status"] == "interrupted"
    assert info["n"] > 10 and 0 < info["t_last"] <= info["time"] + 1e-9 and "Ctrl-C" in info["msg"]
    assert abs(info["ctx_t"] - info["time"]) < 0.02
    assert info["err"] < 1e-3  # the samples kept are the true solution cos t


CHILD_FUSED = textwrap.dedent("""
    import json, sys
    import numpy as np
    import blocks
    from blocks import library as L
    from blocks.errors import SimulationInterrupted

    n = 40  # a chain of lags: enough work per step that the run lasts seconds
    A = -np.eye(n) + np.diag(np.ones(n - 1), -1) * 0.5
    B = np.zeros((n, 1)); B[0, 0] = 1.0
    C = np.zeros((1, n)); C[0, -1] = 1.0
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.StateSpace((A, B, C, np.zeros((1, 1))), name="chain"))
    b.connect("r.y", "chain.u")
    d = b.build()
    kw = dict(dt=1e-3, fused=True, record=["chain.y"])
    blocks.simulate(d, 0.01, **kw)  # fusion and compilation out of the way
    print("running", flush=True)
    try:
        blocks.simulate(d, 2000.0, **kw)
        out = {"caught": "nothing"}
    except SimulationInterrupted as e:
        r = e.result
        again = blocks.simulate(d, float(r.t[-1]), **kw)  # the same run, stopped there: the same samples
        out = {"caught": type(e).__name__, "keyboard": isinstance(e, KeyboardInterrupt), "status": r.status,
               "n": len(r.t), "t_last": float(r.t[-1]), "time": e.time, "ctx_t": r.context.t,
               "same": bool(np.array_equal(again["chain.y"], r["chain.y"]) and np.array_equal(again.t, r.t)
                            and np.array_equal(again.context.x, r.context.x)), "msg": str(e)}
    print(json.dumps(out), flush=True)
""")


def test_sigint_stops_a_fused_run_with_the_result_so_far(tmp_path):
    # the compiled loop does not look at signals: the run is cut into calls and Ctrl-C is seen between them
    script = tmp_path / "child_fused.py"
    script.write_text(CHILD_FUSED)
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "running"
        time.sleep(1.0)
        os.kill(p.pid, signal.SIGINT)
        out, errtext = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, errtext
    info = json.loads(out.strip().splitlines()[-1])
    assert info["caught"] == "SimulationInterrupted" and info["keyboard"] and info["status"] == "interrupted"
    assert info["n"] > 10 and 0 < info["t_last"] < 2000.0 and "fused path" in info["msg"]
    assert info["ctx_t"] == info["t_last"] == info["time"] and info["same"]


def test_ctrl_c_while_a_fused_run_is_set_up_returns_the_run_so_far(monkeypatch):
    # the signal lands while the step grid is made, before the compiled loop: held, the loop stops after
    # its first call with those samples (it left as a bare KeyboardInterrupt with nothing)
    import numpy as np
    import blocks
    from blocks import library as L
    from blocks.compiled import kernel_runs
    from blocks.errors import SimulationInterrupted

    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="c")); b.add(L.Integrator(name="i"))
    b.connect("c.y", "i.u")
    d = b.build()
    kw = dict(dt=1e-3, fused=True, record=["i.y"])
    blocks.simulate(d, 0.01, **kw)  # compiled before the signal
    real_grid = kernel_runs.grid

    def grid_then_ctrl_c(*args, **kwargs):
        out = real_grid(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        return out

    monkeypatch.setattr(kernel_runs, "grid", grid_then_ctrl_c)
    with pytest.raises(SimulationInterrupted) as info:
        blocks.simulate(d, 1000.0, **kw)
    res = info.value.result
    assert res.status == "interrupted" and 0 < res.t[-1] < 1000.0
    np.testing.assert_allclose(res["i.y"], res.t, rtol=0, atol=1e-9)  # y = t: the samples of the run so far
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Python's handler is back
