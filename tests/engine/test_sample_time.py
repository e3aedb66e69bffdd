"""Sample times: declaration, Simulink's inheritance rules at build(), rate transitions at common hits."""

import numpy as np
import pytest

import blocks
from blocks import Block, SampleTime
from blocks import library as L
from blocks.errors import AlgebraicLoopError, DeclarationError
from blocks.specs import as_sample_time


@pytest.mark.parametrize("value, expected", [
    (0, SampleTime.continuous()), (0.01, SampleTime.discrete(0.01)), ((0.1, 0.02), SampleTime.discrete(0.1, 0.02)),
    (float("inf"), SampleTime.constant()), (-1, SampleTime.inherited()), ((-1, 0), SampleTime.inherited()),
    ("constant", SampleTime.constant()), (SampleTime.discrete(2.0), SampleTime.discrete(2.0)),
])
def test_simulink_notation(value, expected):
    assert as_sample_time(value) == expected


@pytest.mark.parametrize("value, match", [(-0.5, "period must be > 0"), ((0.1, 0.1), "offset < period"),
                                          ("fast", "unknown sample time"), ((1, 2, 3), "two entries"),
                                          (None, "must be a number of seconds")])
def test_bad_sample_times(value, match):
    class B(Block):
        def __init__(self):
            super().__init__("b")
            self.declare_input("u")
            self.declare_sample_time(value)
    with pytest.raises(DeclarationError, match=match) as e:
        B()
    assert e.value.block == "b"


def test_declaration_errors():
    class Twice(Block):
        def __init__(self):
            super().__init__("b")
            self.declare_sample_time(0.1)
            self.declare_sample_time(0.2)
    with pytest.raises(DeclarationError, match="sample time twice"):
        Twice()

    class NoState(Block):
        def __init__(self):
            super().__init__("b")
            self.declare_sample_time(0.1)
            self.declare_update(lambda c: 0.0)
    with pytest.raises(DeclarationError, match="declare_discrete_state before declare_update"):
        NoState()

    class Continuous(Block):
        def __init__(self):
            super().__init__("b")
            self.declare_state((), 0.0)
            self.declare_discrete_state((), 0.0)
            self.declare_update(lambda c: 0.0)
    with pytest.raises(DeclarationError, match="needs a discrete or inherited sample time"):
        Continuous()

    class DiscreteWithState(Block):
        def __init__(self):
            super().__init__("b")
            self.declare_sample_time(0.1)
            self.declare_state((), 0.0)
    with pytest.raises(DeclarationError, match="cannot have a continuous state"):
        DiscreteWithState()


def test_default_sample_times():
    assert L.Gain(2.0).sample_time.kind == "inherited"
    assert L.Integrator().sample_time.kind == "continuous"
    assert L.Sine().sample_time.kind == "continuous"          # a source reads time
    assert L.Constant(1.0).sample_time.kind == "constant"


def _resolve(wiring, **blks):
    b = blocks.DiagramBuilder()
    for name, blk in blks.items():
        blk.name = name
        b.add(blk)
    for src, dst in wiring:
        b.connect(src, dst)
    return b.build().flat.sample_times


def test_inheritance_follows_simulinks_rules():
    D = SampleTime.discrete
    st = _resolve([("s.y", "h.u"), ("h.y", "g.u"), ("s.y", "gc.u")],
                  s=L.Sine(), h=L.ZeroOrderHold(0.01), g=L.Gain(2.0), gc=L.Gain(3.0))
    assert st["g"] == D(0.01) and st["gc"].kind == "continuous"   # fed by a hold / by a continuous signal
    # equal rates; multiples of the fastest -> the fastest; others -> their greatest common divisor
    for p1, p2, want in [(0.01, 0.01, 0.01), (0.01, 0.002, 0.002), (0.01, 0.004, 0.002), (0.3, 0.2, 0.1)]:
        st = _resolve([("s.y", "a.u"), ("s.y", "b.u"), ("a.y", "sum.u0"), ("b.y", "sum.u1")],
                      s=L.Sine(), a=L.ZeroOrderHold(p1), b=L.ZeroOrderHold(p2), sum=L.Sum("++"))
        assert st["sum"].period == pytest.approx(want, rel=1e-12) and st["sum"].offset == 0.0
    # constant inputs do not count; constants alone stay constant; any continuous input wins
    st = _resolve([("c.y", "sum.u0"), ("h.y", "sum.u1"), ("s.y", "h.u"), ("c.y", "cc.u0"), ("c.y", "cc.u1"),
                   ("h.y", "mix.u0"), ("s.y", "mix.u1")],
                  c=L.Constant(1.0), s=L.Sine(), h=L.ZeroOrderHold(0.1), sum=L.Sum("++"), cc=L.Sum("++"),
                  mix=L.Sum("++"))
    assert st["sum"] == D(0.1) and st["cc"].kind == "constant" and st["mix"].kind == "continuous"
    # through a loop closed by a delay at an explicit rate, and a chain of inherited blocks
    st = _resolve([("c.y", "e.u0"), ("d.y", "e.u1"), ("e.y", "g.u"), ("g.y", "d.u")],
                  c=L.Constant(1.0), e=L.Sum("+-"), g=L.Gain(0.5), d=L.UnitDelay(0.05))
    assert st["e"] == st["g"] == D(0.05)


def test_diagram_inputs_count_as_continuous():
    b = blocks.DiagramBuilder()
    b.add(L.Gain(2.0, name="g"))
    b.export_input("g.u", "w")
    assert b.build().flat.sample_times["g"].kind == "continuous"


def _chain(*pairs, **blks):
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="clk"))
    for name, blk in blks.items():
        blk.name = name
        b.add(blk)
    for src, dst in pairs:
        b.connect(src, dst)
    return b.build()


@pytest.mark.parametrize("fused", [False, True])
def test_rate_transitions_at_common_hits(fused):
    # slow: the clock held every 0.1 s. fast readers at 0.02 s: a hold (feedthrough) sees the slow value of
    # this instant at common hits (the slow hold runs first in the sorted order); a unit delay at the fast
    # rate sees the slow value one fast sample late; a unit delay at the slow rate gives the deterministic
    # slow-to-fast transfer, one slow sample late. Fast to slow: a slow hold of a fast hold reads this hit's
    # fast value.
    d = _chain(("clk.y", "slow.u"), ("slow.y", "fast.u"), ("slow.y", "fdelay.u"), ("slow.y", "sdelay.u"),
               ("sdelay.y", "fast2.u"), ("clk.y", "f.u"), ("f.y", "s.u"),
               slow=L.ZeroOrderHold(0.1), fast=L.ZeroOrderHold(0.02), fdelay=L.UnitDelay(0.02),
               sdelay=L.UnitDelay(0.1), fast2=L.ZeroOrderHold(0.02), f=L.ZeroOrderHold(0.02), s=L.ZeroOrderHold(0.1))
    res = blocks.simulate(d, 0.5, solver="rk4", dt=0.01, record=["slow.y", "fast.y", "fdelay.y", "fast2.y", "s.y"],
                          fused=fused)
    t = res.t
    slow_k = np.floor(t / 0.1 + 1e-9)
    fast_j = np.floor(t / 0.02 + 1e-9)
    np.testing.assert_allclose(res["slow.y"], 0.1 * slow_k, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res["fast.y"], 0.1 * slow_k, rtol=0, atol=1e-15)
    prev_fast = np.maximum(fast_j - 1, 0) * 0.02
    np.testing.assert_allclose(res["fdelay.y"], np.where(fast_j == 0, 0.0, 0.1 * np.floor(prev_fast / 0.1 + 1e-9)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(res["fast2.y"], 0.1 * np.maximum(slow_k - 1, 0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(res["s.y"], 0.1 * slow_k, rtol=0, atol=1e-15)


def test_a_loop_of_feedthrough_blocks_at_one_hit_is_an_algebraic_loop():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], [[2.0]], 0.1, name="c"))
    b.connect("r.y", "e.u0")
    b.connect("e.y", "c.u")
    b.connect("c.y", "e.u1")
    with pytest.raises(AlgebraicLoopError, match="c.u -> c.y") as e:
        b.build()
    assert "UnitDelay" in str(e.value)


def test_outputs_between_hits_are_held_even_when_their_inputs_move():
    # a discrete controller with D != 0 fed by a continuous ramp directly (no hold): its output changes
    # only at its hits, so it samples the ramp (the D u term does not follow u(t) between samples)
    d = _chain(("ramp.y", "c.u"), ramp=L.FromFunction(lambda t: [t], shape=(1,)),
               c=L.DiscreteStateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[3.0]], 0.1))
    res = blocks.simulate(d, 0.5, solver="rk45", record=["c.y"])
    np.testing.assert_allclose(res["c.y"][:, 0], 3.0 * 0.1 * np.floor(res.t / 0.1 + 1e-9), rtol=0, atol=1e-15)
