"""Many instantiate/reset/free cycles through FMUBlock do not grow the process's memory (RSS, psutil).

A leak of even 2 kB per cycle would show as 2 MB over 1000 cycles; the bounds below are that
tight after a warm-up (allocator pools, first imports). Each loop runs twice and the smaller growth
counts: a leak grows both, while a one-off allocation elsewhere in the process (a test-runner
thread, as in a pytest-xdist worker) shows in one of them only.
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


def _growth(loop) -> int:
    """The smaller RSS growth [bytes] of two calls of ``loop()`` (after the caller's warm-up)."""
    grown = []
    for _ in range(2):
        before = _rss()
        loop()
        grown.append(_rss() - before)
    return min(grown)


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
    grown = _growth(lambda: [cycle() for _ in range(1000)])
    assert blk.instantiations == 2050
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
    box = {}

    def runs():
        for _ in range(300):   # only the last result is kept, as a user's loop would
            box["last"] = blocks.simulate(d, 0.02, solver="rk4", dt=0.005, context=ctx, record=["ball.h"])

    grown = _growth(runs)
    last = box["last"]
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
    unzips = []
    grown = _growth(lambda: unzips.extend(cycle() for _ in range(60)))
    unzip = unzips[-1]
    assert unzip is not None and not os.path.exists(unzip)
    assert grown < 1_500_000, f"RSS grew by {grown / 1e6:.2f} MB over 60 create/close cycles"
