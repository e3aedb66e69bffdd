"""A guard that goes through zero and back within one solver step is not missed.

Truth: the harmonic oscillator x = cos(t - 3.025) has its peak at t = 3.025 s; the guard x - 0.9999 is
positive for |t - 3.025| < acos(0.9999) = 0.0141 s only, so with a fixed step of 0.05 s (grid points 3.00,
3.05) both crossings fall inside one step, where the guard is negative at both ends. The crossings are at
3.025 -+ acos(0.9999) exactly. Before, every fixed-step and RK45 run ended "ok" with no event.
"""

from __future__ import annotations

import math

import pytest

import blocks

C, PEAK = 0.9999, 3.025
T_UP, T_DOWN = PEAK - math.acos(C), PEAK + math.acos(C)


class _Oscillator(blocks.Block):
    def __init__(self, direction: int = 0, terminal: bool = False) -> None:
        super().__init__("osc")
        self.declare_state((2,), initial=[math.cos(-PEAK), -math.sin(-PEAK)])
        self.declare_output("x", (), lambda ctx: ctx.x[0], feedthrough=())
        self.declare_event("over", lambda ctx: ctx.x[0] - C, direction=direction, terminal=terminal)

    def derivatives(self, ctx):
        return ctx.xp.stack([ctx.x[1], -ctx.x[0]])


def _run(block, **solver):
    b = blocks.DiagramBuilder(name="d")
    b.add(block)
    return blocks.simulate(b.build(), 4.0, record=["osc.x"], **solver)


SOLVERS = [pytest.param(dict(solver="rk4", dt=0.05), 1e-5, id="rk4"),
           pytest.param(dict(solver="rk45", rtol=1e-6, atol=1e-9), 1e-4, id="rk45"),
           pytest.param(dict(solver="radau", rtol=1e-6, atol=1e-9), 1e-4, id="radau")]


@pytest.mark.parametrize("solver, tol", SOLVERS)
def test_both_crossings_within_one_step_are_recorded(solver, tol):
    res = _run(_Oscillator(), **solver)
    assert res.status == "ok"
    assert [(e.name, e.direction) for e in res.events] == [("over", 1), ("over", -1)]
    assert abs(res.events[0].time - T_UP) < tol and abs(res.events[1].time - T_DOWN) < tol
    if solver["solver"] == "rk4":  # the samples stay on the grid: the step was only split at the excursion
        assert len(res.t) == 81 and abs(res.t[61] - 3.05) < 1e-12


@pytest.mark.parametrize("solver, tol", SOLVERS)
def test_a_terminal_event_on_the_way_back_stops_the_run(solver, tol):
    res = _run(_Oscillator(direction=-1, terminal=True), **solver)
    assert res.status == "terminated"
    assert abs(res.t[-1] - T_DOWN) < tol and abs(res["osc.x"][-1] - C) < 1e-6


def test_a_fine_step_that_sees_the_crossings_anyway_agrees():
    coarse = _run(_Oscillator(), solver="rk4", dt=0.05)
    fine = _run(_Oscillator(), solver="rk4", dt=0.002)
    assert [e.direction for e in fine.events] == [1, -1]
    for a, b in zip(coarse.events, fine.events):
        assert abs(a.time - b.time) < 1e-5


def test_the_compiled_paths_take_the_parabolas_roots():
    """The fused path and a batch interpolate event times between steps; for an excursion within a step,
    the roots of the parabola through three steps (4 x 0.05^3-accurate here) are its times."""
    res = _run(_Oscillator(), solver="rk4", dt=0.05, fused=True)
    assert [(e.name, e.direction) for e in res.events] == [("over", 1), ("over", -1)]
    assert abs(res.events[0].time - T_UP) < 2e-5 and abs(res.events[1].time - T_DOWN) < 2e-5
    b = blocks.DiagramBuilder(name="d")
    b.add(_Oscillator())
    batch = blocks.batch_simulate(b.build(), [{}, {}], 4.0, solver="rk4", dt=0.05, record=["osc.x"])
    assert all([(e.time, e.direction) for e in r.events] == [(e.time, e.direction) for e in res.events]
               for r in batch)
    stop = _run(_Oscillator(direction=-1, terminal=True), solver="rk4", dt=0.05, fused=True)
    assert stop.status == "terminated" and abs(stop.events[-1].time - T_DOWN) < 2e-5
    assert abs(stop.t[-1] - 3.05) < 1e-12  # the step that holds the event ends the run, as for any crossing
