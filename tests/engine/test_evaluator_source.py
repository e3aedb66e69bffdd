"""The generated evaluation code has a file name of its own and its source in linecache: a traceback
(and pdb, a debugger) shows the generated line that called the failing block, and the entry is
dropped with the generated function."""

import gc
import linecache
import traceback

import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks.block import Block


class Fails(Block):
    """An output that raises after t = 0.05 s."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("u", ())
        self.declare_output("y", (), self.calc_y)

    def calc_y(self, c):
        if c.t > 0.05:
            raise ZeroDivisionError("the block failed on purpose")
        return c.u["u"]


def probe(name):
    b = blocks.DiagramBuilder(name)
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(Fails(name="bad"))
    b.add(L.Gain(-1.0, name="k"))
    b.connect("i.y", "bad.u")
    b.connect("bad.y", "k.u")
    b.connect("k.y", "i.u")
    return b.build()


def test_a_traceback_through_the_generated_code_shows_its_lines():
    with pytest.raises(blocks.errors.BlockRuntimeError) as ei:
        blocks.simulate(probe("probe_tb"), 0.1, dt=0.01)
    assert ei.value.block == "bad"  # the failing block is still found from the generated line
    text = "".join(traceback.format_exception(ei.value.__cause__ or ei.value))
    lines = text.splitlines()
    at = [k for k, ln in enumerate(lines) if "<blocks evaluator" in ln and "diagram 'probe_tb'" in ln]
    assert at, text
    shown = lines[at[0] + 1].strip()
    assert shown and not shown.startswith("File") and "(c" in shown, text  # the statement, e.g. "V[1] = f1(c1)"
    assert "the block failed on purpose" in text


def test_the_source_leaves_linecache_with_the_evaluator():
    d = probe("probe_gc")
    res = blocks.simulate(d, 0.04, dt=0.01)
    assert np.isfinite(res["i.y"][-1])
    del res, d
    gc.collect()
    assert not [f for f in linecache.cache if "diagram 'probe_gc'" in f]
