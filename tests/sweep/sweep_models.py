"""Module-level factories and metrics for the sweep tests (picklable: worker processes import this module)."""

from __future__ import annotations

import math
import os
import sys

import numpy as np

import blocks
from blocks import Block, positive

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                "benchmarks"))
import arm_wall_pd  # noqa: E402

BUILDS = {"count": 0}


class Lag(Block):
    """x' = -a x + b, x(0) = 0, y = x: x(t) = b/a (1 - exp(-a t))."""

    def __init__(self, name: str = "lag") -> None:
        super().__init__(name)
        self.declare_parameter("a", 1.0, check=positive)
        self.declare_parameter("b", 1.0)
        self.declare_state((1,), [0.0])
        self.declare_output("y", (1,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return -c.p["a"] * c.x + c.p["b"]


def lag_diagram(name: str = "lag") -> blocks.Diagram:
    BUILDS["count"] += 1
    b = blocks.DiagramBuilder("lag_model")
    b.add(Lag(name))
    return b.build()


def lag_metrics(res) -> dict:
    y = res["lag.y"][:, 0]
    return {"y_final": float(y[-1]), "y_mean": float(np.mean(y))}


def build_count(res) -> dict:
    """How many diagrams this process has built so far (each worker should build once)."""
    return {"builds": float(BUILDS["count"]), "pid": float(os.getpid())}


def lag_exact(a: float, b: float, t: float) -> float:
    return b / a * (1.0 - math.exp(-a * t))


def arm_factory() -> blocks.Diagram:
    return arm_wall_pd.diagram()


def arm_metrics(res) -> dict:
    x = res["arm.x"]
    f = res["wall.f"][:, 0]
    xd = np.stack([1.0 - 0.3 * np.cos(res.t), 1.0 + 0.3 * np.sin(res.t)], axis=1)
    return {"peak_force_N": float(f.max()), "max_penetration_m": float(max(0.0, (x[:, 0] - 1.1).max())),
            "rms_error_m": float(np.sqrt(np.mean(np.sum((x - xd) ** 2, axis=1))))}


class SampledLag(Block):
    """The lag with sampled copies [y, 2 y] of its state (period 0.05 s) and a terminal threshold event at y = c."""

    def __init__(self, error: str | None = None, name: str = "lag") -> None:
        super().__init__(name)
        self.declare_parameter("a", 1.0, check=positive)
        self.declare_parameter("b", 1.0)
        self.declare_parameter("c", 10.0)
        self.declare_state((1,), [0.0])
        self.declare_discrete_state((2,), [0.0, 0.0])
        self.declare_output("y", (1,), lambda c: c.x, feedthrough=())
        self.declare_output("ys", (2,), lambda c: c.z, feedthrough=())
        self.declare_periodic_update(0.05, lambda c: c.xp.stack([c.x[0], 2.0 * c.x[0]]))
        self.declare_event("threshold", lambda c: c.x[0] - c.p["c"], direction=1, terminal=True, error=error)

    def derivatives(self, c):
        return -c.p["a"] * c.x + c.p["b"]


def sampled_diagram(error: str | None = None) -> blocks.Diagram:
    b = blocks.DiagramBuilder("sampled")
    b.add(SampledLag(error))
    return b.build()


class Switching(Block):
    """A state-dependent switch, clamp and absolute value: exercises if_else, comparisons, fmin/fmax, fabs."""

    def __init__(self, name: str = "sw") -> None:
        super().__init__(name)
        self.declare_parameter("a", 3.0)
        self.declare_parameter("b", 0.4)
        self.declare_parameter("c", 0.5)
        self.declare_state((2,), [0.0, 1.0])
        self.declare_output("x", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        xp, x, p = c.xp, c.x, c.p
        clamp = xp.minimum(p["b"], xp.maximum(-p["b"], 1.0 - x[0]))
        v0 = xp.where(x[0] > p["c"], -p["a"] * xp.abs(x[0] - x[1]), clamp)
        v1 = xp.where(x[1] <= x[0], 0.5 * x[0], -x[1]) + xp.where(x[1] == 1.0, 1.0, 0.0)
        return xp.stack([v0, v1])


def switching_diagram() -> blocks.Diagram:
    b = blocks.DiagramBuilder("switching")
    b.add(Switching())
    return b.build()


class RootOfFalling(Block):
    """x0 falls at rate a; x1 integrates max(sqrt(x0), 0), which is NaN once x0 < 0 (t > 1/a)."""

    def __init__(self, name: str = "root") -> None:
        super().__init__(name)
        self.declare_parameter("a", 1.0)
        self.declare_state((2,), [1.0, 0.0])
        self.declare_output("x", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        xp = c.xp
        return xp.stack([-c.p["a"] + 0.0 * c.x[0], xp.maximum(xp.sqrt(c.x[0]), 0.0)])


def root_diagram() -> blocks.Diagram:
    b = blocks.DiagramBuilder("root")
    b.add(RootOfFalling())
    return b.build()


def noise_diagram() -> blocks.Diagram:
    """White noise at 10 ms (seed a parameter) into an integrator: the sweep's seed test."""
    from blocks import library as L
    b = blocks.DiagramBuilder("noise")
    b.add(L.WhiteNoise(0.5, period=1e-2, seed=0, name="w"))
    b.add(L.Integrator(name="acc"))
    b.connect("w.y", "acc.u")
    return b.build()


def noise_metrics(res) -> dict:
    y = np.asarray(res["w.y"], dtype=float)
    return {"y1": float(y[1]), "y7": float(y[7]), "y_last": float(y[-1]), "sum_sq": float(np.sum(y * y)),
            "acc_end": float(res["acc.y"][-1])}
