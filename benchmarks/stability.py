"""Benchmark: blocks.stability's proofs, timed, beside Drake's RegionOfAttraction when Drake is installed.

* 2-state polynomial region of attraction (the cubic loop x1' = -x1 + x2, x2' = 0.1 x1 - 2 x2 - x1^2 -
  0.1 x1^3, V from A'P + PA = -I): the whole ``region_of_attraction`` (SDP, local search, branch-and-bound
  confirmation at (1 - 1e-6) rho; no simulated grid), and the SDP alone. Target: <= 0.5 s.
* 2-state branch-and-bound proof: reverse-time Van der Pol at 0.999 rho*. Target: <= 1 s.
* 4-state branch-and-bound proof: two cubic loops coupled through 0.1 x3 in x1' and 0.1 x1 in x3', at 0.9 of the
  level the SDP certifies (reported with its time and box count).

Each figure is the best of three runs after a warm-up call (imports and the first cvxpy compilation are
not counted). Drake (optional: ``pip install drake``) solves the same 2-state program with its own SOS
formulation and the solver it picks.
"""

from __future__ import annotations

import time

import numpy as np

import blocks
from blocks import Block


class Field(Block):
    def __init__(self, f, n, name="sys"):
        super().__init__(name)
        self.f = f
        self.declare_state((n,), np.zeros(n))
        self.declare_output("y", (n,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return c.xp.stack(self.f(c.x))


def cubic(x):
    return [-x[0] + x[1], 0.1 * x[0] - 2 * x[1] - x[0] ** 2 - 0.1 * x[0] ** 3]


def vdp(x):
    return [-x[1], x[0] + (x[0] ** 2 - 1) * x[1]]


def coupled(x):
    a, b = cubic([x[0], x[1]]), cubic([x[2], x[3]])
    return [a[0] + 0.1 * x[2], a[1], b[0] + 0.1 * x[0], b[1]]


def diagram(f, n):
    b = blocks.DiagramBuilder()
    b.add(Field(f, n))
    return b.build()


def best(fn, k=3):
    fn()
    times = []
    for _ in range(k):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def drake_roa(P00: float) -> dict:
    """Drake's RegionOfAttraction on the cubic loop (it returns V / rho; rho from the x1^2 coefficient)."""
    try:
        from pydrake.symbolic import Polynomial, Variable
        from pydrake.systems.analysis import RegionOfAttraction
        from pydrake.systems.primitives import SymbolicVectorSystem
    except ImportError:
        return {"drake": "not installed (optional: pip install drake)"}
    x = [Variable("x1"), Variable("x2")]
    sysd = SymbolicVectorSystem(state=x, dynamics=cubic(x))
    ctx = sysd.CreateDefaultContext()
    t, V = best(lambda: RegionOfAttraction(sysd, ctx))
    vs = sorted(Polynomial(V).indeterminates(), key=lambda v: v.get_name())  # Drake's own x(0), x(1)
    coef = V.Evaluate({vs[0]: 1.0, vs[1]: 0.0})                                  # V / rho at (1, 0)
    return {"drake_roa_2state_seconds": t, "drake_roa_2state_rho": P00 / float(coef)}


def main() -> dict:
    from blocks.stability import region_of_attraction
    from blocks.stability.bnb import Problem, branch_and_bound
    from blocks.stability.methods import polynomials, sos_level
    from blocks.stability.system import candidate, closed_loop

    figures: dict = {"machine": _machine(), "date": time.strftime("%Y-%m-%d")}
    d2 = diagram(cubic, 2)
    t, roa = best(lambda: region_of_attraction(d2, simulate_grid=0, equilibria=False))
    figures.update(roa_2state_seconds=t, roa_2state_rho=roa.rho, roa_2state_boxes=roa.proof.counts["total"])
    loop = closed_loop(d2)
    V, _ = candidate(loop, None)
    polys = polynomials(loop.e, loop.f, V)
    t, lev = best(lambda: sos_level(polys))
    figures.update(sdp_2state_seconds=t, sdp_2state_rho=lev["rho"])

    dv = diagram(vdp, 2)
    lv = closed_loop(dv)
    Vv, _ = candidate(lv, None)
    pv = Problem(lv.e, Vv, lv.f)
    rv = region_of_attraction(dv, simulate_grid=0, equilibria=False).rho
    t, proof = best(lambda: branch_and_bound(pv, 0.999 * rv))
    figures.update(bnb_2state_seconds=t, bnb_2state_status=proof.status, bnb_2state_boxes=proof.counts["total"])

    d4 = diagram(coupled, 4)
    l4 = closed_loop(d4)
    V4, _ = candidate(l4, None)
    p4 = Problem(l4.e, V4, l4.f)
    lev4 = sos_level(polynomials(l4.e, l4.f, V4))
    t0 = time.perf_counter()
    proof4 = branch_and_bound(p4, 0.9 * lev4["rho"], max_boxes=2_000_000)
    figures.update(bnb_4state_seconds=time.perf_counter() - t0, bnb_4state_status=proof4.status,
                   bnb_4state_boxes=proof4.counts.get("total"), bnb_4state_rho=0.9 * lev4["rho"])
    figures.update(drake_roa(float(np.asarray(ca_P00(V, loop)))))
    for k, v in figures.items():
        print(f"  {k}: {v}")
    return figures


def ca_P00(V, loop) -> float:
    import casadi as ca
    return float(ca.Function("h", [loop.e], [ca.hessian(V, loop.e)[0]])(np.zeros(loop.n))[0, 0]) / 2


def _machine() -> str:
    import os
    import platform
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.system()}"


if __name__ == "__main__":
    main()
