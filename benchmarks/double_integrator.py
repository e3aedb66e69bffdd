"""Benchmark: the engine's adaptive path against raw ``scipy.integrate.solve_ivp`` on one system.

The double integrator under state feedback, ``xdot = [x2, -2 x1 - 3 x2]``, x(0) = [1, 0], 10 s,
RK45 with rtol 1e-10 and atol 1e-12, the README's example. The same scipy integrator runs
it three ways in one process:

1. ``solve_ivp`` on a hand-written right-hand side (the baseline);
2. ``blocks.simulate`` on the diagram of the README (a ``StateSpace`` plant and a ``Gain``);
3. ``blocks.simulate`` on one block holding the whole right-hand side.

The ratios show what the engine adds on a problem where scipy's own stepping dominates (each
right-hand side is a few flops); the benchmarks page of the guide carries the figures.
"""

from __future__ import annotations

import math
import sys
import time

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import blocks
from blocks import Block
from blocks import library as L

T_FINAL, RTOL, ATOL = 10.0, 1e-10, 1e-12
EXACT = 2.0 * math.exp(-10.0) - math.exp(-20.0)  # x1(10)


def readme_diagram() -> blocks.Diagram:
    b = blocks.DiagramBuilder("double_integrator")
    b.add(L.StateSpace(ct.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1))), x0=[1.0, 0.0],
                       name="plant"))
    b.add(L.Gain(-np.array([[2.0, 3.0]]), name="k"))
    b.connect("plant.y", "k.u")
    b.connect("k.y", "plant.u")
    return b.build()


class ClosedLoop(Block):
    """The whole closed loop as one block."""

    def __init__(self):
        super().__init__("loop")
        self.declare_state((2,), [1.0, 0.0])
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        x = c.x
        return c.xp.stack([x[1], -2.0 * x[0] - 3.0 * x[1]])


def one_block_diagram() -> blocks.Diagram:
    b = blocks.DiagramBuilder("one_block")
    b.add(ClosedLoop())
    return b.build()


def raw() -> float:
    sol = solve_ivp(lambda t, x: np.array([x[1], -2.0 * x[0] - 3.0 * x[1]]), (0.0, T_FINAL), [1.0, 0.0],
                    method="RK45", rtol=RTOL, atol=ATOL)
    return float(sol.y[0, -1])


def best_of(fns: list, repeat: int) -> list[tuple[float, object]]:
    """Best CPU time and last value of each function, interleaved rounds (the machine is shared)."""
    best = [[math.inf, None] for _ in fns]
    for _ in range(repeat):
        for b, fn in zip(best, fns):
            t0 = time.process_time()
            b[1] = fn()
            b[0] = min(b[0], time.process_time() - t0)
    return [tuple(b) for b in best]


def main(repeat: int = 5) -> dict:
    d2, d1 = readme_diagram(), one_block_diagram()
    eng = lambda d, name: float(blocks.simulate(d, T_FINAL, solver="rk45", rtol=RTOL, atol=ATOL,  # noqa: E731
                                                 record=[name])[name][-1, 0])
    (t_raw, x_raw), (t_two, x_two), (t_one, x_one) = best_of(
        [raw, lambda: eng(d2, "plant.y"), lambda: eng(d1, "loop.y")], repeat)
    figures = {"solve_ivp_s": t_raw, "engine_two_blocks_s": t_two, "engine_one_block_s": t_one,
               "two_blocks_over_solve_ivp": t_two / t_raw, "one_block_over_solve_ivp": t_one / t_raw,
               "error_solve_ivp": abs(x_raw - EXACT), "error_two_blocks": abs(x_two - EXACT),
               "error_one_block": abs(x_one - EXACT)}
    print(f"double_integrator: 10 s, RK45 rtol {RTOL:g} atol {ATOL:g} (best CPU time of {repeat})")
    print(f"  raw solve_ivp            : {t_raw * 1e3:8.2f} ms   (baseline)          |x1(10) - exact| "
          f"{figures['error_solve_ivp']:.1e}")
    print(f"  engine, README diagram   : {t_two * 1e3:8.2f} ms   ratio {t_two / t_raw:5.2f} x   "
          f"|x1(10) - exact| {figures['error_two_blocks']:.1e}")
    print(f"  engine, one block        : {t_one * 1e3:8.2f} ms   ratio {t_one / t_raw:5.2f} x   "
          f"|x1(10) - exact| {figures['error_one_block']:.1e}")
    return figures


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
