"""Many instantiate/reset/free cycles through FMUBlock do not grow the process's memory (RSS, psutil).

A leak of even 2 kB per cycle would show as 2 MB over 1000 cycles; the bounds below are that
tight after a warm-up (allocator pools, first imports).
"""

from __future__ import annotations

import gc
import os

import psutil
import pytest

import blocks

from _import_models import fmus  # noqa: F401  (session fixture)
from fmu import FMUBlock


def _rss() -> int:
    gc.collect()
    return psutil.Process().memory_info().rss


@pytest.mark.parametrize("key", ["bb", "arm3"])
def test_1000_instantiate_reset_free_cycles(fmus, key):
    """Native FMI 2 ME and FMI 3 CS FMUs: 1000 x (instantiate + init, reset + init, freeInstance)."""
    blk = FMUBlock(fmus[key], name="b")
    p = {n: s.default for n, s in blk.parameters.items()}

    def cycle():
        blk.start(p, 0.0)  # instantiates (after free_instance) and initializes
        blk.start(p, 0.0)  # reset() and initializes again
        blk.free_instance()

    for _ in range(50):
        cycle()
    before = _rss()
    for _ in range(1000):
        cycle()
    grown = _rss() - before
    assert blk.instantiations == 1050
    assert grown < 2_000_000, f"RSS grew by {grown / 1e6:.2f} MB over 1000 cycles"
    blk.close()


def test_repeated_diagram_runs_reuse_one_instance(fmus):
    """300 simulate() runs of one diagram: reset() each time, one instantiation, flat RSS."""
    ball = FMUBlock(fmus["bb"], name="ball")
    b = blocks.DiagramBuilder(name="d")
    b.add(ball)
    d = b.build()
    ctx = d.create_context()
    first = blocks.simulate(d, 0.02, solver="rk4", dt=0.005, context=ctx, record=["ball.h"])
    for _ in range(20):
        blocks.simulate(d, 0.02, solver="rk4", dt=0.005, context=ctx)
    before = _rss()
    for _ in range(300):
        last = blocks.simulate(d, 0.02, solver="rk4", dt=0.005, context=ctx, record=["ball.h"])
    grown = _rss() - before
    assert ball.instantiations == 1
    assert (last["ball.h"] == first["ball.h"]).all()
    assert grown < 1_000_000, f"RSS grew by {grown / 1e6:.2f} MB over 300 runs"


def test_create_and_close_blocks(fmus):
    """60 x (new FMUBlock, two initializations, close: free, unload the library, delete the files)."""
    def cycle():
        blk = FMUBlock(fmus["arm2"], name="arm")
        blk.start({}, 0.0)
        blk.start({}, 0.0)
        unzip = blk.archive._unzip
        blk.close()
        return unzip

    for _ in range(20):
        cycle()
    before = _rss()
    for _ in range(60):
        unzip = cycle()
    grown = _rss() - before
    assert unzip is not None and not os.path.exists(unzip)
    assert grown < 1_500_000, f"RSS grew by {grown / 1e6:.2f} MB over 60 create/close cycles"
