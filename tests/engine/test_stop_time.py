"""A block that ends the run at a time it declares (``declare_stop_time``): a time event, not a guard.

Truth: a discrete counter (period 0.1 s) shows ``j`` on ``[0.1 j, 0.1 (j + 1))``; its update at the hit
where the count reaches ``n`` asks for the end of the run ``delay`` later. The run ends exactly there,
its last sample shows the counter's last hit (``n``), and an integrator of the held count has integrated
the staircase exactly: ``0.1 (0 + 1 + ... + (n - 2)) + (n - 1) delay``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks.errors import DeclarationError, SymbolicUnsupportedError

PERIOD, N = 0.1, 5


class _Countdown(blocks.Block):
    def __init__(self, delay: float) -> None:
        super().__init__("count")
        self.delay = delay
        self.declare_sample_time(blocks.SampleTime.discrete(PERIOD, 0.0))
        self.declare_discrete_state((2,), initial=[0.0, math.inf])
        self.declare_output("k", (), lambda ctx: ctx.z[0], feedthrough=())
        self.declare_update(self._update)
        self.declare_stop_time(lambda ctx: ctx.z[1], name="done")

    def _update(self, ctx):
        k = ctx.z[0] + 1.0
        return [k, ctx.t + self.delay if k >= N else math.inf]


def _diagram(delay: float) -> blocks.Diagram:
    b = blocks.DiagramBuilder(name="d")
    b.add(_Countdown(delay))
    b.add(L.Integrator(shape=(), name="int"))
    b.connect("count.k", "int.u")
    return b.build()


SOLVERS = [pytest.param(dict(solver="euler", dt=0.05), id="euler"),
           pytest.param(dict(solver="rk4", dt=0.02), id="rk4"),
           pytest.param(dict(solver="rk45", record_dt=0.05), id="rk45")]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("delay", [pytest.param(PERIOD, id="at-a-hit"), pytest.param(0.035, id="between-hits"),
                                   pytest.param(0.0, id="now")])
def test_the_run_ends_at_the_declared_time(solver, delay):
    res = blocks.simulate(_diagram(delay), 10.0, record=["count.k", "int.y"], **solver)
    t_s = PERIOD * (N - 1) + delay
    assert res.status == "terminated" and "count.done" in res.message
    assert [(e.block, e.name) for e in res.events] == [("count", "done")]
    assert abs(res.events[0].time - t_s) <= 1e-12 and abs(res.t[-1] - t_s) <= 1e-12
    assert res["count.k"][-1] == N  # the stopping block's last hit (no update after it)
    assert abs(res["int.y"][-1] - (PERIOD * sum(range(N - 1)) + (N - 1) * delay)) <= 1e-12
    assert res.t[-2] < t_s - 1e-9  # one sample of the final instant, not two


def test_the_fused_path_refuses_a_stop_time():
    with pytest.raises(SymbolicUnsupportedError, match="count.*stop time"):
        blocks.simulate(_diagram(PERIOD), 1.0, solver="rk4", dt=0.01, fused=True)


def test_a_stop_time_needs_a_discrete_state_and_is_declared_once():
    class NoState(blocks.Block):
        def __init__(self):
            super().__init__("b")
            self.declare_stop_time(lambda ctx: 1.0)

    with pytest.raises(DeclarationError, match="declare_discrete_state before declare_stop_time"):
        NoState()
    c = _Countdown(PERIOD)
    with pytest.raises(DeclarationError, match="stop time twice"):
        c.declare_stop_time(lambda ctx: 1.0)


class _TwoSchedules(blocks.Block):
    """A discrete block (period 1 s, a counter) that also declares a periodic update of its own (every
    0.25 s from 0.125 s) noting the time it ran at: its instants are not hits of its rate."""

    def __init__(self) -> None:
        super().__init__("two")
        self.declare_sample_time(blocks.SampleTime.discrete(1.0, 0.0))
        self.declare_discrete_state((2,), initial=[0.0, -1.0])
        self.declare_output("count", (), lambda ctx: ctx.z[0], feedthrough=())
        self.declare_update(lambda ctx: [ctx.z[0] + 1.0, ctx.z[1]])
        self.declare_periodic_update(0.25, lambda ctx: [ctx.z[0], ctx.t], offset=0.125)


def test_a_periodic_update_of_a_discrete_block_sees_its_own_instant():
    """The shortcut for diagrams of discrete blocks alone (one evaluation per hit) must not skip the
    evaluation before an update that is not a hit: the update reads the time of its own instant."""
    b = blocks.DiagramBuilder(name="d")
    b.add(_TwoSchedules())
    res = blocks.simulate(b.build(), 3.0, solver="rk4", dt=0.125, record_states=True)
    noted = res.z[:, 1]
    expected = np.where(res.t >= 0.125 - 1e-12, 0.125 + 0.25 * np.floor((res.t - 0.125) / 0.25 + 1e-9), -1.0)
    np.testing.assert_allclose(noted, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["two.count"], np.floor(res.t + 1e-9), rtol=0, atol=1e-12)
