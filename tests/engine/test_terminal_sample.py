"""A terminal event ends the interpreted result with a sample at the terminal instant.

Truth: x' = 1, x(0) = 0 crosses x = c at t = c exactly; the run's last sample is (c, c).
"""

from __future__ import annotations

import pytest

import blocks


class _Ramp(blocks.Block):
    def __init__(self, c: float) -> None:
        super().__init__("ramp")
        self.declare_state((1,), initial=0.0)
        self.declare_output("y", (), lambda ctx: ctx.x[0], feedthrough=())
        self.declare_event("stop", lambda ctx: ctx.x[0] - c, direction=1, terminal=True)

    def derivatives(self, ctx):
        return [1.0]


@pytest.mark.parametrize("solver", [dict(solver="rk4", dt=0.1), dict(solver="euler", dt=0.1),
                                    dict(solver="rk45", record_dt=0.1)])
def test_terminal_event_records_the_terminal_instant(solver):
    b = blocks.DiagramBuilder(name="d")
    b.add(_Ramp(0.55))
    res = blocks.simulate(b.build(), 2.0, record=["ramp.y"], **solver)
    assert res.status == "terminated"
    assert abs(res.t[-1] - 0.55) <= 1e-9 and abs(res["ramp.y"][-1] - 0.55) <= 1e-9
    assert abs(res.t[-2] - 0.5) <= 1e-12  # the regular samples before it are kept
