"""Small diagrams of the estimation and optimization tests."""

from __future__ import annotations

import control as ct
import numpy as np

import blocks
from blocks import library as L


class MassSpringDamper(blocks.Block):
    """m x'' + c x' + k x = f, y = x; state [x, v]."""

    def __init__(self, m=1.0, k=4.0, c=0.5, x0=(1.0, 0.0), *, name=None):
        super().__init__(name)
        self.declare_input("f")
        self.declare_state(shape=(2,), initial=np.asarray(x0, dtype=float))
        for n, v in (("m", m), ("k", k), ("c", c)):
            self.declare_parameter(n, v, check=blocks.positive)
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx):
        return ctx.x[0]

    def derivatives(self, ctx):
        x, p = ctx.x, ctx.p
        return ctx.xp.stack([x[1], (ctx.u["f"] - p["k"] * x[0] - p["c"] * x[1]) / p["m"]])


def msd(amplitude=1.0, frequency=0.3, **kw):
    """The mass-spring-damper driven by a sine force."""
    b = blocks.DiagramBuilder()
    b.add(MassSpringDamper(name="msd", **kw))
    b.add(L.Sine(amplitude=amplitude, frequency=frequency, name="f"))
    b.connect("f.y", "msd.f")
    return b.build()


def pid_loop(P=2.0, I=1.0, D=0.5, limit=None):
    """A PID around 1/(s+1)^3 following a unit step at t = 0."""
    b = blocks.DiagramBuilder()
    b.add(L.Step(step_time=0.0, name="r"))
    kw = {} if limit is None else {"lower": -limit, "upper": limit}
    b.add(L.PID(P=P, I=I, D=D, N=20.0, name="pid", **kw))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), name="plant"))
    b.connect("r.y", "pid.r")
    b.connect("plant.y", "pid.y")
    b.connect("pid.u", "plant.u")
    return b.build()


def sampled_pi(P=1.5, I=0.8, period=0.05):
    """ZOH + discrete PI around 1/(s+1)^2, a unit step reference."""
    b = blocks.DiagramBuilder()
    b.add(L.Step(step_time=0.0, name="r"))
    b.add(L.ZeroOrderHold(period, name="zoh"))
    b.add(L.DiscretePID(P=P, I=I, period=period, name="pi"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 2.0, 1.0]), name="plant"))
    b.connect("r.y", "pi.r")
    b.connect("plant.y", "zoh.u")
    b.connect("zoh.y", "pi.y")
    b.connect("pi.u", "plant.u")
    return b.build()


def state_space(n=3, seed=0):
    """A stable n-state StateSpace driven by a sine; its A entries are the parameters."""
    rng = np.random.default_rng(seed)
    A = -2.0 * np.eye(n) + 0.4 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, 1))
    C = rng.standard_normal((1, n))
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace((A, B, C, np.zeros((1, 1))), x0=rng.standard_normal(n), name="plant"))
    b.add(L.Sine(amplitude=1.0, frequency=0.5, name="u"))
    b.connect("u.y", "plant.u")
    return b.build()


def delayed_step(step_time=1.0):
    """A unit step at ``step_time`` into 1/(s+1): y = 1 - exp(-(t - T)) after the step."""
    b = blocks.DiagramBuilder()
    b.add(L.Step(step_time=step_time, name="r"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="plant"))
    b.connect("r.y", "plant.u")
    return b.build()
