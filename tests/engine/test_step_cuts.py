"""A fixed-step run whose steps are cut at the hits of a block's update period says so, in the result and on
the ``blocks`` logger (a RateLimiter's 1 ms refresh under dt = 0.01 s took 10,000 steps without a word)."""

from __future__ import annotations

import logging

import blocks
from blocks import library as L


def limited(period=None):
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 3.0, name="s"))
    b.add(L.RateLimiter(2.0, name="rl", **({} if period is None else {"period": period})))
    b.add(L.Integrator(name="i"))
    b.connect("s.y", "rl.u")
    b.connect("rl.y", "i.u")
    return b.build()


def test_steps_cut_by_an_update_period_are_explained(caplog):
    with caplog.at_level(logging.WARNING, logger="blocks"):
        res = blocks.simulate(limited(), 10.0, dt=0.01)
    assert res.stats["steps"] == 10_000  # one step per 1 ms refresh of the limiter, not per dt
    assert res.stats["step_cut_by"] == {"rl": 0.001}
    said = [r.getMessage() for r in caplog.records if "was cut" in r.getMessage()]
    assert len(said) == 1 and "'rl' every 0.001 s" in said[0] and "period=0.01" in said[0]


def test_a_period_on_the_grid_keeps_the_step(caplog):
    with caplog.at_level(logging.WARNING, logger="blocks"):
        res = blocks.simulate(limited(0.01), 10.0, dt=0.01)
    assert res.stats["steps"] == 1000 and "step_cut_by" not in res.stats
    assert not [r for r in caplog.records if "was cut" in r.getMessage()]
