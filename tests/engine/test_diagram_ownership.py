"""A diagram owns what is derived from it (one cache, not pickled); a builder makes one diagram; fuse() values."""

import copy
import pickle

import numpy as np
import pytest

import blocks
from blocks import errors as E
from blocks import library as L


def feedback(a=2.0, x0=1.0):
    """dx/dt = -a x: x(t) = x0 e^(-a t)."""
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=x0, name="i"))
    b.add(L.Gain(-a, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    return b.build()


def double_integrator():
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(shape=2, x0=[1.0, 0.0], name="i"))
    b.add(L.Gain(np.array([[0.0, 1.0], [-2.0, -3.0]]), name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    return b.build()


def test_a_diagram_pickles_before_and_after_every_kind_of_run():
    d = feedback()
    runs = {
        "interpreted": lambda: blocks.simulate(d, 0.2, dt=1e-3),
        "fused": lambda: blocks.simulate(d, 0.2, dt=1e-3, fused=True),
        "batch": lambda: blocks.batch_simulate(d, [{"k.K": -1.0}], 0.2, dt=1e-3, simd=False),
        "fuse": lambda: blocks.fuse(d),
    }
    d2 = pickle.loads(pickle.dumps(d))   # before any run
    for name, run in runs.items():
        run()
        d2 = pickle.loads(pickle.dumps(d))
    res = blocks.simulate(d2, 0.2, dt=1e-3, fused=True)   # the unpickled diagram rebuilds its kernel
    np.testing.assert_allclose(res["i.y"][-1], np.exp(-2.0 * 0.2), rtol=1e-10)
    di = double_integrator()
    blocks.linearize(di)
    di2 = pickle.loads(pickle.dumps(di))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(blocks.linearize(di2).A).real), [-2.0, -1.0])


def test_derived_values_live_in_one_cache_that_pickling_drops():
    d = feedback()
    blocks.simulate(d, 0.01, dt=1e-3, fused=True)   # may not fuse: a warm start loads the kernel
    blocks.fuse(d)
    assert {"layout", "fused"} <= set(d._cache) and any(isinstance(k, tuple) for k in d._cache)
    assert pickle.loads(pickle.dumps(d))._cache == {}
    # nothing else was written onto the diagram by the runs
    assert set(vars(d)) == set(vars(feedback()))


def test_fuse_returns_fresh_values_and_leaves_earlier_results_alone():
    d = feedback()
    c1 = d.create_context()
    fs1 = blocks.fuse(d, c1)
    c2 = d.create_context()
    c2.set_parameter("k.K", -5.0)
    c2.set_parameter("i.x0", 3.0)
    fs2 = blocks.fuse(d, c2)
    assert fs2 is not fs1
    assert fs1.p0.tolist() == [1.0, -2.0] and fs1.x0.tolist() == [1.0]
    assert fs2.p0.tolist() == [3.0, -5.0] and fs2.x0.tolist() == [3.0]
    assert fs2.f is fs1.f          # the symbolic work is shared, the values are not
    fs2.x0[0] = 7.0
    assert blocks.fuse(d, c1).x0.tolist() == [1.0]


def test_the_builder_is_single_use():
    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="c"))
    b.build()
    with pytest.raises(E.BuilderUsedError, match="build\\(\\) after build\\(\\).*new DiagramBuilder"):
        b.build()
    with pytest.raises(E.BuilderUsedError, match="add\\(\\) after build"):
        b.add(L.Constant(2.0, name="c2"))
    with pytest.raises(E.BuilderUsedError):
        b.connect("c.y", "c.y")
    assert issubclass(E.BuilderUsedError, E.WiringError)


def test_two_diagrams_never_share_a_block():
    d = feedback()
    b = blocks.DiagramBuilder()
    with pytest.raises(E.BuilderUsedError, match="block 'k' already belongs to the built diagram 'root'") as err:
        b.add(d.children["k"])
    assert err.value.block == "k"
    b.add(copy.deepcopy(d.children["k"]))          # a copy is a new block
    b.add(L.Integrator(x0=1.0, name="i"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    d2 = b.build()
    np.testing.assert_array_equal(blocks.simulate(d2, 0.1)["i.y"], blocks.simulate(d, 0.1)["i.y"])
    outer = blocks.DiagramBuilder("outer")
    outer.add(d)                                   # a diagram nests in one parent only
    outer.build()
    with pytest.raises(E.BuilderUsedError, match="'root' already belongs to the built diagram 'outer'"):
        blocks.DiagramBuilder("other").add(d)


def test_a_failed_build_leaves_its_blocks_free():
    b = blocks.DiagramBuilder()
    g = b.add(L.Gain(1.0, name="g"))
    with pytest.raises(E.UnconnectedInputError):
        b.build()
    b2 = blocks.DiagramBuilder()
    b2.add(g)
    b2.add(L.Constant(1.0, name="c"))
    b2.connect("c.y", "g.u")
    assert b2.build().children["g"] is g


def test_a_subsystem_used_twice_through_copy():
    sub = blocks.DiagramBuilder("lag")
    sub.add(L.Integrator(name="i"))
    sub.add(L.Gain(-2.0, name="k"))
    sub.add(L.Sum("++", name="s"))
    sub.connect("i.y", "k.u"); sub.connect("k.y", "s.u1"); sub.connect("s.y", "i.u")
    sub.export_input("s.u0", "u"); sub.export_output("i.y", "y")
    lag = sub.build()
    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="one"))
    b.add(lag)
    twin = b.add(lag.copy("twin"))
    assert twin.name == "twin" and twin.children["i"] is not lag.children["i"]
    b.connect("one.y", "lag.u"); b.connect("lag.y", "twin.u")
    res = blocks.simulate(b.build(), 1.0, solver="rk45", rtol=1e-10, atol=1e-12, record=["lag.y", "twin.y"])
    t = res.t
    x1 = (1 - np.exp(-2 * t)) / 2                            # dx/dt = 1 - 2x
    x2 = 0.25 - 0.25 * np.exp(-2 * t) - 0.5 * t * np.exp(-2 * t)   # dx/dt = x1 - 2x
    np.testing.assert_allclose(res["lag.y"], x1, atol=1e-8)
    np.testing.assert_allclose(res["twin.y"], x2, atol=1e-8)
    with pytest.raises(E.DeclarationError, match="invalid copy name"):
        lag.copy("a.b")
