"""Known switch times and crossings against closed forms: every solver lands on them, and counts each once.

A source's edges (Step, Pulse, Square, FromData, Ramp's kink) are known switch times: a fixed-step
solver ends a step at each (a grid time within the hit tolerance of one is that grid point) and every
stage of a step sees the source's piece at the step's start, so an integrator of the source is exact to
rounding with RK4 and Euler; adaptive and stiff solvers restart at each and keep a sample there.
"""

import numpy as np
import pytest

import blocks
from blocks import Block
from blocks import library as L

T = 1.5


def integrate(source, solver, **kw):
    """The integral of ``source`` over [0, T], and the run."""
    b = blocks.DiagramBuilder()
    b.add(source)
    b.add(L.Integrator(name="i"))
    b.connect(f"{source.name}.y", "i.u")
    res = blocks.simulate(b.build(), T, solver=solver, **kw)
    return float(res["i.y"][-1]), res


def pulse_integral(amplitude, period, duty, delay, t_end):
    """Closed form of a pulse train's integral over [0, t_end]."""
    if t_end <= delay:
        return 0.0
    n, rest = divmod(t_end - delay, period)
    return amplitude * (n * duty * period + min(rest, duty * period))


def data_integral(tt, vv, method, t_end):
    """Closed form of FromData's integral over [0, t_end] (first value before tt[0], last after tt[-1])."""
    total = vv[0] * min(tt[0], t_end)
    for i in range(len(tt) - 1):
        a, b = tt[i], min(tt[i + 1], t_end)
        if b <= a:
            break
        if method == "hold":
            total += vv[i] * (b - a)
        else:
            slope = (vv[i + 1] - vv[i]) / (tt[i + 1] - tt[i])
            total += vv[i] * (b - a) + 0.5 * slope * (b - a) ** 2
    if t_end > tt[-1]:
        total += vv[-1] * (t_end - tt[-1])
    return total


# (source factory, closed-form integral over [0, T], switch times); edges on the 0.1 grid and off it
CASES = {
    "step_on_grid": (lambda: L.Step(0.3, 0.0, 2.0, name="s"), 2.0 * (T - 0.3), [0.3]),
    "step_off_grid": (lambda: L.Step(0.35, 1.0, -1.0, name="s"), 0.35 - (T - 0.35), [0.35]),
    "step_rounded_grid": (lambda: L.Step(1.1, 0.0, 1.0, name="s"), T - 1.1, [1.1]),
    "pulse_on_grid": (lambda: L.Pulse(3.0, period=0.4, duty=0.5, delay=0.2, name="s"),
                      pulse_integral(3.0, 0.4, 0.5, 0.2, T), [0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4]),
    "pulse_off_grid": (lambda: L.Pulse(1.0, period=0.33, duty=0.3, delay=0.05, name="s"),
                       pulse_integral(1.0, 0.33, 0.3, 0.05, T), [0.05, 0.149, 0.38, 0.479, 0.71, 0.809]),
    "square": (lambda: L.Square(1.0, frequency=1.3, bias=0.5, name="s"),
               0.5 * T + pulse_integral(2.0, 1 / 1.3, 0.5, 0.0, T) - T, [1 / 2.6, 2 / 2.6, 3 / 2.6]),
    "data_hold": (lambda: L.FromData([0.25, 0.5, 0.87, 1.2], [1.0, -2.0, 0.5, 3.0], method="hold", name="s"),
                  data_integral([0.25, 0.5, 0.87, 1.2], [1.0, -2.0, 0.5, 3.0], "hold", T), [0.5, 0.87, 1.2]),
    "data_linear": (lambda: L.FromData([0.2, 0.55, 0.9, 1.3], [0.0, 2.0, -1.0, 1.0], name="s"),
                    data_integral([0.2, 0.55, 0.9, 1.3], [0.0, 2.0, -1.0, 1.0], "linear", T), [0.2, 0.55, 0.9, 1.3]),
    "ramp_off_grid": (lambda: L.Ramp(2.0, start_time=0.45, name="s"), (T - 0.45) ** 2, [0.45]),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("solver", ["rk4", "euler"])
def test_fixed_step_integral_of_a_switching_source_is_exact(case, solver):
    make, exact, _ = CASES[case]
    # Euler is exact for piecewise-constant sources only; a linear piece needs RK4 (Simpson)
    if solver == "euler" and case in ("data_linear", "ramp_off_grid"):
        pytest.skip("Euler integrates a linear piece with its O(h) error")
    value, _ = integrate(make(), solver, dt=0.1)
    assert abs(value - exact) <= 1e-12 * max(1.0, abs(exact))


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau"])
def test_adaptive_solvers_restart_at_every_switch(case, solver):
    make, exact, switches = CASES[case]
    rtol = 1e-6
    value, res = integrate(make(), solver, rtol=rtol, atol=1e-9)
    assert abs(value - exact) <= 10 * rtol * max(1.0, abs(exact))
    for s in switches:  # a sample at each switch time
        assert np.min(np.abs(res.t - s)) <= 1e-12, s


def test_the_issue_figures_step_on_a_rounded_grid():
    # dt = 0.1, Step(0.3): the last stage of the step ending at 0.3 does not see the new value
    assert abs(integrate(L.Step(0.3, name="s"), "rk4", dt=0.1)[0] - 1.2) <= 1e-12
    # dt = 0.3: the grid time is 0.8999999999999999, within the hit tolerance of the switch at 0.9
    assert abs(integrate(L.Step(0.9, name="s"), "rk4", dt=0.3)[0] - 0.6) <= 1e-12


def test_a_sampled_step_is_right_continuous_at_its_switch():
    # a hold sampling the step at its switch time sees the new value (right-continuous), on every solver
    for solver, kw in (("rk4", {"dt": 0.1}), ("rk45", {}), ("radau", {})):
        b = blocks.DiagramBuilder()
        b.add(L.Step(0.5, name="s")); b.add(L.ZeroOrderHold(0.25, name="z")); b.add(L.Integrator(name="i"))
        b.connect("s.y", "z.u"); b.connect("z.y", "i.u")
        res = blocks.simulate(b.build(), 1.0, solver=solver, **kw)
        assert abs(res["i.y"][-1] - 0.5) <= 1e-12, solver
        assert [(e.name, e.time) for e in res.events] == [("step", 0.5)], solver  # recorded once


class Kick(Block):
    """A scheduled kick: guard ``t - 0.5`` (the reset does not touch it), ``x += 1``."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_state((), 0.0)
        self.declare_output("y", (), lambda c: c.x, feedthrough=())
        self.declare_event("kick", lambda c: c.t - 0.5, direction=1, reset=lambda c: (c.x + 1.0, None))

    def derivatives(self, c):
        return 0.0


class Counter(Block):
    """A counter: guard ``x0 - 0.5`` with ``x0' = 1``; the reset counts in ``x1`` and leaves the guard at zero."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_state((2,), [0.0, 0.0])
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())
        self.declare_event("count", lambda c: c.x[0] - 0.5, direction=1,
                           reset=lambda c: (c.xp.stack([c.x[0], c.x[1] + 1.0]), None))

    def derivatives(self, c):
        return c.xp.stack([1.0, 0.0])


class Sawtooth(Block):
    """``x' = 1``, reset to 0 at ``x = 0.4``: the reset moves the guard back, so it fires again each 0.4 s."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_state((), 0.0)
        self.declare_output("y", (), lambda c: c.x, feedthrough=())
        self.declare_event("wrap", lambda c: c.x - 0.4, direction=1, reset=lambda c: (0.0 * c.x, None))

    def derivatives(self, c):
        return 1.0


SOLVERS = [("rk4", {"dt": 0.1}), ("euler", {"dt": 0.1}), ("rk45", {}), ("dop853", {}), ("radau", {}),
           ("bdf", {}), ("lsoda", {})]


@pytest.mark.parametrize("solver, kw", SOLVERS)
def test_a_reset_fires_once_per_crossing_whatever_it_does_to_the_guard(solver, kw):
    for block, final, times in ((Kick(name="k"), 1.0, [0.5]), (Counter(name="k"), [1.0, 1.0], [0.5]),
                                (Sawtooth(name="k"), 1.0 - 0.8, [0.4, 0.8])):
        b = blocks.DiagramBuilder()
        b.add(block)
        res = blocks.simulate(b.build(), 1.0, solver=solver, **kw)
        np.testing.assert_allclose(res["k.y"][-1], final, rtol=0, atol=1e-9)
        np.testing.assert_allclose([e.time for e in res.events], times, rtol=0, atol=1e-9)


@pytest.mark.parametrize("solver, kw", SOLVERS)
def test_a_witness_crossing_is_recorded_once(solver, kw):
    # the step's witness event coincides with a hold's hit and a grid point: one record
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.5, name="s")); b.add(L.ZeroOrderHold(0.25, name="z")); b.add(L.Integrator(name="i"))
    b.add(L.Saturation(-0.5, 0.5, name="sat"))
    b.connect("s.y", "z.u"); b.connect("z.y", "i.u"); b.connect("i.y", "sat.u")
    res = blocks.simulate(b.build(), 1.5, solver=solver, **kw)
    names = [(e.name, round(e.time, 9)) for e in res.events]
    assert names == [("step", 0.5), ("upper", 1.0)], names


def test_fused_and_batch_paths_land_on_the_switches_as_the_interpreted_one():
    # every source of CASES into its own integrator, in one diagram (one compile)
    b = blocks.DiagramBuilder()
    names = sorted(CASES)
    for i, case in enumerate(names):
        src = CASES[case][0]()
        src.name = f"s{i}"
        b.add(src)
        b.add(L.Integrator(name=f"i{i}"))
        b.connect(f"s{i}.y", f"i{i}.u")
    d = b.build()
    record = [f"i{i}.y" for i in range(len(names))]
    fused = blocks.simulate(d, T, solver="rk4", dt=0.1, fused=True, record=record)
    interpreted = blocks.simulate(d, T, solver="rk4", dt=0.1, record=record)
    from blocks import batch_simulate
    j = names.index("step_off_grid")
    # the second parameter set moves a switch: every run's grid is cut at every set's switch times
    batch = batch_simulate(d, [{}, {f"s{j}.step_time": 0.55}], T, dt=0.1, record=record)
    assert abs(batch[1][f"i{j}.y"][-1] - (0.55 - (T - 0.55))) <= 1e-12
    np.testing.assert_array_equal(fused.t, interpreted.t)  # the cuts at switches are not samples
    for i, case in enumerate(names):
        exact = CASES[case][1]
        for res in (fused, interpreted, batch[0]) + ((batch[1],) if i != j else ()):
            assert abs(res[f"i{i}.y"][-1] - exact) <= 1e-12 * max(1.0, abs(exact)), case
        np.testing.assert_allclose(fused[f"i{i}.y"], interpreted[f"i{i}.y"], rtol=0, atol=1e-12)
