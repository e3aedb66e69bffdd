"""The step written in C around CasADi's functions (blocks.compiled.stages) against the flat step.

A right-hand side with a call node takes the C step; the flat step (one CasADi function with four
inlined copies of the right-hand side, evaluated here by CasADi itself) is the independent form of
the same arithmetic. They must agree bit for bit: next state, discrete state after the instant's
updates and the selected signals, for RK4 and Euler, for periodic updates (one of them on the
same block as another, which wins) and for discrete rates, with every combination of due updates.
"""

from __future__ import annotations

import ctypes
import itertools

import casadi as ca
import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks.block import Block
from blocks.compiled.compile import compile_source, generate_c, optimisation_flags
from blocks.compiled.kernel import flat_step
from blocks.compiled.stages import functions_of, step_source
from blocks.context import layout_of
from blocks.context import flat_inputs, flat_params
from blocks.symbolic.fusion import fuse
from blocks.symbolic.step import has_calls, signals_and_guards, structured_parts

_SX = ca.SX.sym("s", 2)
# a function that is never inlined: a call node in every expression that uses it
_LEAK = ca.Function("leak", [_SX], [-_SX * (1.0 + ca.sin(_SX) ** 2)], {"never_inline": True})


class CalledLeak(Block):
    """``dx/dt = -a x (1 + sin^2 x) + u``; on CasADi through a call node."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("u", (2,))
        self.declare_state((2,), [0.4, -0.3])
        self.declare_parameter("a", 1.5)
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        if c.xp.symbolic:
            return c.p["a"] * _LEAK(c.x) + c.u["u"]
        return -c.p["a"] * c.x * (1.0 + np.sin(c.x) ** 2) + c.u["u"]


class TwoUpdates(Block):
    """A discrete state with two periodic updates of its own (the later one wins when both are due)."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("u", (2,))
        self.declare_discrete_state((2,), [0.1, 0.2])
        self.declare_periodic_update(0.002, lambda c: 0.5 * c.z + c.u["u"])
        self.declare_periodic_update(0.004, lambda c: c.z - 0.25 * c.u["u"] * c.u["u"])
        self.declare_output("y", (2,), lambda c: c.z, feedthrough=())


class Frozen(Block):
    """A discrete state that no periodic update writes: a step carries it over."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_discrete_state((3,), [0.7, -0.2, 1.1])
        self.declare_output("y", (2,), lambda c: c.z[0:2] * c.z[2], feedthrough=())


def _periodic():
    b = blocks.DiagramBuilder()
    b.add(Frozen(name="a_frozen"))
    b.add(CalledLeak(name="leak"))
    b.add(TwoUpdates(name="held"))
    b.add(L.Gain(-2.0, shape=(2,), name="k"))
    b.add(L.Sum("++", shape=(2,), name="s"))
    b.connect("held.y", "k.u")
    b.connect("k.y", "s.u0")
    b.connect("a_frozen.y", "s.u1")
    b.connect("s.y", "leak.u")
    b.connect("leak.y", "held.u")
    return b.build()


def _rates():
    b = blocks.DiagramBuilder()
    b.add(CalledLeak(name="leak"))
    b.add(L.ZeroOrderHold(0.002, shape=(2,), name="zoh"))
    b.add(L.UnitDelay(0.004, shape=(2,), name="delay"))
    b.add(L.Gain(-2.0, shape=(2,), name="k"))
    b.connect("leak.y", "zoh.u")
    b.connect("zoh.y", "delay.u")
    b.connect("delay.y", "k.u")
    b.connect("k.y", "leak.u")
    return b.build()


def _load_step(src: str, tmp_path, monkeypatch):
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    lib, _, _ = compile_source(src, optimisation_flags(src.count(";")) + ("-ffp-contract=off",), stem="stages")
    dll = ctypes.CDLL(lib)
    sizes = [ctypes.c_longlong() for _ in range(4)]
    assert dll.bstep_work(*[ctypes.byref(s) for s in sizes]) == 0
    n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
    P = ctypes.POINTER(ctypes.c_double)

    def step(x, z, t, h, flags, e, nsel):
        ins = [np.ascontiguousarray(v, dtype=float) for v in (x, z, [t], [h], flags, e)]
        outs = [np.zeros(len(x)), np.zeros(len(z)), np.zeros(nsel)]
        arg = (P * n_arg)(*[v.ctypes.data_as(P) for v in ins])
        res = (P * n_res)(*[v.ctypes.data_as(P) for v in outs])
        iw, w = (ctypes.c_longlong * max(n_iw, 1))(), (ctypes.c_double * max(n_w, 1))()
        assert dll.bstep(arg, res, iw, w, 0) == 0
        return outs

    return step


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("make", [_periodic, _rates], ids=["periodic_updates", "discrete_rates"])
def test_the_c_step_equals_the_flat_step_bit_for_bit(make, method, tmp_path, monkeypatch):
    d = make()
    fs = fuse(d)
    assert has_calls(fs.f)
    rows = list(range(signals_and_guards(fs).numel()))
    flat, flat_constants = flat_step(fs, method, rows)
    parts = structured_parts(fs, rows)
    src = generate_c(*functions_of(parts)) + step_source(parts, method, fs.x.numel(), fs.z.numel())
    step = _load_step(src, tmp_path, monkeypatch)
    ctx = d.create_context()
    u, p = flat_inputs(d, ctx), flat_params(d, ctx)
    e_flat = np.asarray(flat_constants(u, p), dtype=float).ravel()
    e_c = np.asarray(parts.constants(u, p), dtype=float).ravel()
    rng = np.random.default_rng(3)
    n_up = len(fs.updates)
    assert n_up >= 2
    for flags in itertools.product((0.0, 1.0), repeat=n_up):
        x, z = rng.normal(size=fs.x.numel()), rng.normal(size=fs.z.numel())
        t, h = float(rng.uniform(0, 1)), 1e-3
        want = [np.asarray(v, dtype=float).ravel() for v in flat(x, z, t, h, list(flags), e_flat)]
        got = step(x, z, t, h, list(flags), e_c, len(rows))
        for g, w in zip(got, want):
            assert np.array_equal(g, w), (flags, g, w)
        if not any(flags):
            assert np.array_equal(got[1], z)  # nothing due: the discrete state is carried over
        for path, sl in layout_of(d).z_slots.items():
            if not any(flags[k] for k, (_, _, p, _) in enumerate(fs.updates) if p == path):
                assert np.array_equal(got[1][sl.start:sl.stop], z[sl.start:sl.stop]), path  # carried over


class Prefix(Block):
    """Four states of which the first ``ceil(z[0])`` move: a block declaring the live part of its state."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_state((4,), [0.3, -0.2, 0.5, 0.9])
        self.declare_discrete_state((1,), [2.0])
        self.declare_output("y", (4,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        xp, x, n = c.xp, c.x, c.z[0]
        rates = [xp.where(n > i, -x[i] * (1.0 + xp.sin(x[i]) ** 2), 0.0) for i in range(4)]
        return xp.stack(rates)

    def live_state_length(self, xp, z):
        return z[0]


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_a_declared_live_length_combines_those_entries_only_and_copies_the_rest_bit_for_bit(method, tmp_path,
                                                                                            monkeypatch):
    """The C step combines the stages over the live entries and copies the others: equal to the flat step
    (which combines every entry) for every live length, and the whole slot for one out of range."""
    b = blocks.DiagramBuilder()
    b.add(CalledLeak(name="leak"))
    b.add(Prefix(name="prefix"))
    b.add(L.Gain(0.5, shape=(2,), name="k"))
    b.connect("leak.y", "k.u")
    b.connect("k.y", "leak.u")
    d = b.build()
    fs = fuse(d)
    rows = list(range(signals_and_guards(fs).numel()))
    flat, flat_constants = flat_step(fs, method, rows)
    parts = structured_parts(fs, rows)
    assert [(start, stop) for _, start, stop in parts.live] == [(2, 6)]
    src = generate_c(*functions_of(parts)) + step_source(parts, method, fs.x.numel(), fs.z.numel())
    assert "seg_a" in src
    step = _load_step(src, tmp_path, monkeypatch)
    ctx = d.create_context()
    u, p = flat_inputs(d, ctx), flat_params(d, ctx)
    e_flat = np.asarray(flat_constants(u, p), dtype=float).ravel()
    e_c = np.asarray(parts.constants(u, p), dtype=float).ravel()
    rng = np.random.default_rng(4)
    for n_live in (0.0, 1.0, 2.5, 4.0, 7.0, -1.0):
        x, z = rng.normal(size=fs.x.numel()), np.array([n_live])
        want = [np.asarray(v, dtype=float).ravel() for v in flat(x, z, 0.3, 1e-3, [], e_flat)]
        got = step(x, z, 0.3, 1e-3, [], e_c, len(rows))
        for g, w in zip(got, want):
            assert np.array_equal(g, w), (n_live, g, w)
        moved = int(np.count_nonzero(got[0][2:6] != x[2:6]))
        assert moved == min(max(int(np.ceil(n_live)), 0), 4)
