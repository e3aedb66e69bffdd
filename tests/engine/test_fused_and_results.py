"""The fused compiled path against the interpreted engine; results, contexts and save/restore."""

import json

import numpy as np
import pytest

import blocks
from blocks import errors as E
from _blocks import LTI, BouncingBall, Hold, MatGain, Pendulum, Source


def sampled_pendulum():
    """Nonlinear plant, a 0.05 s hold and a 0.02 s hold (multirate), a time source."""
    b = blocks.DiagramBuilder()
    b.add(Pendulum(x0=(1.2, 0.0), name="pend"))
    b.add(Hold(2, 0.05, name="adc"))
    b.add(MatGain([[-4.0, -1.5]], name="k"))
    b.add(Hold(1, 0.02, name="dac"))
    b.add(Source(0.3, 2.0, name="dist"))
    b.add(LTI([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], x0=[0.0], name="mix"))
    b.connect("pend.y", "adc.u")
    b.connect("adc.y", "k.u")
    b.connect("k.y", "dac.u")
    from blocks import Block

    class Add(Block):
        def __init__(self):
            super().__init__("add")
            self.declare_input("a", (1,))
            self.declare_input("b", (1,))
            self.declare_output("y", (1,), lambda c: c.u["a"] + c.u["b"])

    b.add(Add())
    b.connect("dac.y", "add.a")
    b.connect("dist.y", "add.b")
    b.connect("add.y", "pend.u")
    b.connect("pend.y", "mix.u")
    return b.build()


@pytest.mark.parametrize("solver", ["rk4", "euler"])
def test_fused_equals_interpreted(solver):
    d = sampled_pendulum()
    a = blocks.simulate(d, 3.0, solver=solver, dt=1e-3)
    f = blocks.simulate(d, 3.0, solver=solver, dt=1e-3, fused=True)
    assert np.array_equal(a.t, f.t)
    for name in ("pend.y", "adc.y", "dac.y", "mix.y", "add.y"):
        assert np.abs(a[name] - f[name]).max() <= 1e-12, name
    assert np.abs(a.context.x - f.context.x).max() <= 1e-12
    assert np.abs(a.context.z - f.context.z).max() <= 1e-12
    # parameters are inputs of the compiled function: a new value needs no recompilation
    a2 = blocks.simulate(d, 1.0, dt=1e-3, params={"pend.l": 2.0})
    f2 = blocks.simulate(d, 1.0, dt=1e-3, params={"pend.l": 2.0}, fused=True)
    assert f2.stats["compile_s"] == 0.0
    assert np.abs(a2["pend.y"] - f2["pend.y"]).max() <= 1e-12
    assert np.abs(a2["pend.y"][-1] - a["pend.y"][1000]).max() > 1e-3  # the parameter really changed the run


def test_fused_refuses_resets_and_numeric_blocks():
    b = blocks.DiagramBuilder()
    b.add(BouncingBall(name="ball"))
    with pytest.raises(E.SymbolicUnsupportedError) as ei:
        blocks.simulate(b.build(), 1.0, fused=True)
    assert ei.value.block == "ball" and "reset" in str(ei.value)

    class Opaque(Source):
        symbolic = False

    b = blocks.DiagramBuilder()
    b.add(Opaque(name="ext"))
    b.add(LTI([[-1.0]], [[1.0]], [[1.0]], [[0.0]], x0=[0.0], name="p"))
    b.connect("ext.y", "p.u")
    d = b.build()
    for call in (lambda: blocks.simulate(d, 1.0, fused=True), lambda: blocks.linearize(d)):
        with pytest.raises(E.SymbolicUnsupportedError) as ei:
            call()
        assert ei.value.block == "ext" and "numeric-only" in str(ei.value)


def test_save_restore_continues_exactly():
    d = sampled_pendulum()
    full = blocks.simulate(d, 2.0, dt=1e-3)
    first = blocks.simulate(d, 1.0, dt=1e-3)
    saved = first.context.copy()
    second = blocks.simulate(d, 2.0, dt=1e-3, context=saved)
    assert second.t[0] == pytest.approx(1.0)
    assert np.abs(second["pend.y"][-1] - full["pend.y"][-1]).max() <= 1e-13
    assert np.array_equal(saved.x, first.context.x)  # the context given to simulate is not modified
    f1 = blocks.simulate(d, 1.0, dt=1e-3, fused=True)
    f2 = blocks.simulate(d, 2.0, dt=1e-3, context=f1.context, fused=True)
    assert np.abs(f2["pend.y"][-1] - full["pend.y"][-1]).max() <= 1e-12


def test_results_carry_parameters_and_settings(tmp_path):
    d = sampled_pendulum()
    res = blocks.simulate(d, 0.5, solver="rk4", dt=1e-3, record=["pend.y", "k.y"], record_dt=0.01,
                          params={"k.K": [[-3.0, -1.0]]})
    assert res.names == ["pend.y", "k.y"] and res["pend.y"].shape == (51, 2)
    assert res.params["k.K"] == [[-3.0, -1.0]] and res.params["pend.g"] == 9.81
    assert res.solver["solver"] == "rk4" and res.solver["dt"] == 1e-3 and res.solver["record_dt"] == 0.01
    again = blocks.simulate(d, 0.5, config=blocks.SolverConfig.from_dict(res.solver), params=res.params,
                            record=["pend.y"])
    assert np.array_equal(again["pend.y"], res["pend.y"])
    csv = res.to_csv(tmp_path / "run.csv")
    header = csv.read_text().splitlines()[0]
    assert header == "t,pend.y[0],pend.y[1],k.y[0]"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 1:3], res["pend.y"])
    meta = json.loads((tmp_path / "run.csv.json").read_text())
    assert meta["params"]["k.K"] == [[-3.0, -1.0]]
    back = blocks.Result.from_npz(res.to_npz(tmp_path / "run.npz"))
    assert np.array_equal(back["k.y"], res["k.y"]) and back.solver == res.solver
    assert not list(tmp_path.glob("*.tmp"))


def test_context_parameters_and_states():
    d = sampled_pendulum()
    ctx = d.create_context()
    ctx.set_parameter("pend.b", 0.5)
    ctx.set_state("pend", [0.1, 0.2])
    assert np.array_equal(ctx.state("pend"), [0.1, 0.2])
    res = blocks.simulate(d, 0.1, context=ctx, dt=1e-3, record_states=True)
    assert np.allclose(res.x[0, :2], [0.1, 0.2]) and res.params["pend.b"] == 0.5
    with pytest.raises(E.UnknownNameError):
        ctx.state("pendulum")


def test_fused_scalar_discrete_state():
    # one discrete element only: the fused update must still write it
    b = blocks.DiagramBuilder()
    b.add(Source(1.0, 3.0, name="src"))
    b.add(Hold(1, 0.1, name="h"))
    b.connect("src.y", "h.u")
    d = b.build()
    a = blocks.simulate(d, 1.0, dt=1e-2)
    f = blocks.simulate(d, 1.0, dt=1e-2, fused=True)
    assert np.abs(a["h.y"] - f["h.y"]).max() <= 1e-15
    assert np.allclose(a["h.y"][10:20, 0], np.sin(3.0 * 0.1))  # held from the sample at t = 0.1 s


def test_result_plot_draws_each_recorded_component():
    import matplotlib
    matplotlib.use("Agg")
    d = sampled_pendulum()
    res = blocks.simulate(d, 0.2, dt=1e-2, record=["pend.y", "k.y"])
    ax = res.plot()
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["pend.y[0]", "pend.y[1]", "k.y[0]"]  # k.y has shape (1,): named as in the CSV
    assert labels == res.columns()[0][1:]
    assert np.array_equal(ax.get_lines()[1].get_ydata(), res["pend.y"][:, 1])


def test_nan_inside_maximum_stops_both_paths():
    """numpy's maximum propagates a NaN; the compiled C must too, or the fused path would run on silently."""
    from blocks import Block

    class Root(Block):
        symbolic = True

        def __init__(self):
            super().__init__("root")
            self.declare_state((2,), [1.0, 0.0])

        def derivatives(self, c):
            xp = c.xp
            # sqrt(x0) is NaN once x0 < 0 (t > 1 s); maximum(NaN, 0) must stay NaN
            return xp.stack([-1.0, xp.maximum(xp.sqrt(c.x[0]), 0.0)])

    b = blocks.DiagramBuilder()
    b.add(Root())
    d = b.build()
    for fused in (False, True):
        with pytest.raises(E.NonFiniteError) as ei, np.errstate(invalid="ignore"):
            blocks.simulate(d, 2.0, solver="rk4", dt=0.01, fused=fused)
        assert ei.value.block == "root"
        assert 0.98 <= ei.value.time <= 1.02
