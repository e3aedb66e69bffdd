"""Benchmark: what the way a block is written costs the interpreted engine (the speed guide of the benchmarks page).

``arm_wall_pd``'s plant and controller six ways, the reference and wall blocks shared, all on the
interpreted engine (RK4, h = 1 ms, 20 s), against the monolithic numpy RK4 loop of ``arm_wall_pd``
measured in the same run:

* ``numpy_plain``: numpy array code, one port per quantity (``J`` (2, 2), ``G`` (2,)), each output
  computing the kinematics it needs, ``np.linalg.solve`` for the accelerations;
* ``numpy_cached``: the same, the kinematics computed once per evaluation in a cache entry;
* ``numpy_bundled``: the same with ``J`` and ``G`` bundled into one port ``kin`` (6,) as well;
* ``scalar_plain``, ``scalar_cached``: the arithmetic on scalars of the ``xp`` backend (components
  read out once, ``xp.stack`` to build each output), one port per quantity, without and with the cache;
* ``scalar_bundled``: ``arm_wall_pd``'s own blocks, scalar arithmetic with the cache and the bundle.

Reported per style: CPU time of one derivative evaluation of the whole diagram (the engine's
``eval_deriv``, which RK4 calls four times a step), the 20 s run, its ratio to the monolithic loop,
and the largest difference of the joint trajectory from it (all styles compute the same equations).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import arm_wall_pd as awp  # noqa: E402

import blocks  # noqa: E402
from blocks import Block  # noqa: E402

PARAMS = dict(m=awp.M, l=awp.L, lc=awp.LC, I=awp.INERTIA, g=awp.GRAV)


def _arm_arrays(x: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mass matrix D (2, 2), Coriolis product c (2,), gravity G (2,), Jacobian J (2, 2), position (2,)."""
    d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, c1, s1, c12, s12 = awp.arm_terms(np, x[0], x[1], x[2],
                                                                                          x[3], p)
    l = p["l"]
    return (np.array([[d11, d12], [d12, d22]]), np.array([cq1, cq2]), np.array([g1, g2]),
            np.array([[j11, j12], [j21, j22]]), np.array([l * c1 + l * c12, l * s1 + l * s12]))


class _ArmBase(Block):
    def __init__(self, name: str = "arm") -> None:
        super().__init__(name)
        self.declare_input("tau", (2,))
        self.declare_input("f", (2,))
        for k, v in PARAMS.items():
            self.declare_parameter(k, v)
        self.declare_state((4,), [awp.Q0[0], awp.Q0[1], 0.0, 0.0])
        self.declare_output("q", (4,), lambda c: c.x, feedthrough=())


class NumpyPlainArm(_ArmBase):
    def __init__(self, cache: bool, name: str = "arm") -> None:
        super().__init__(name)
        if cache:
            self.declare_cache("terms", lambda c: _arm_arrays(c.x, c.p))
        self.terms = (lambda c: c.cache["terms"]) if cache else (lambda c: _arm_arrays(c.x, c.p))
        self.declare_output("x", (2,), lambda c: self.terms(c)[4], feedthrough=())
        self.declare_output("J", (2, 2), lambda c: self.terms(c)[3], feedthrough=())
        self.declare_output("G", (2,), lambda c: self.terms(c)[2], feedthrough=())

    def derivatives(self, c):
        D, cq, G, J, _ = self.terms(c)
        qdd = np.linalg.solve(D, c.u["tau"] - J.T @ c.u["f"] - cq - G)
        return np.concatenate([c.x[2:], qdd])


class NumpyBundledArm(_ArmBase):
    def __init__(self, name: str = "arm") -> None:
        super().__init__(name)
        self.declare_cache("terms", lambda c: _arm_arrays(c.x, c.p))
        self.declare_output("x", (2,), lambda c: c.cache["terms"][4], feedthrough=())
        self.declare_output("kin", (6,), lambda c: np.concatenate([c.cache["terms"][3].ravel(), c.cache["terms"][2]]),
                            feedthrough=())

    def derivatives(self, c):
        D, cq, G, J, _ = c.cache["terms"]
        qdd = np.linalg.solve(D, c.u["tau"] - J.T @ c.u["f"] - cq - G)
        return np.concatenate([c.x[2:], qdd])


class ScalarPlainArm(_ArmBase):
    def __init__(self, cache: bool, name: str = "arm") -> None:
        super().__init__(name)
        if cache:
            self.declare_cache("terms", self._compute)
        self._terms = (lambda c: c.cache["terms"]) if cache else self._compute
        self.declare_output("x", (2,), self.calc_x, feedthrough=())
        self.declare_output("J", (2, 2), self.calc_j, feedthrough=())
        self.declare_output("G", (2,), self.calc_g, feedthrough=())

    def _compute(self, c):
        x = c.x
        return awp.arm_terms(c.xp, x[0], x[1], x[2], x[3], c.p)

    def calc_x(self, c):
        *_, c1, s1, c12, s12 = self._terms(c)
        l = c.p["l"]
        return c.xp.stack([l * c1 + l * c12, l * s1 + l * s12])

    def calc_j(self, c):
        j11, j12, j21, j22 = self._terms(c)[7:11]
        return c.xp.matrix([[j11, j12], [j21, j22]])

    def calc_g(self, c):
        g1, g2 = self._terms(c)[5:7]
        return c.xp.stack([g1, g2])

    def derivatives(self, c):
        x, tau, f = c.x, c.u["tau"], c.u["f"]
        d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, *_ = self._terms(c)
        f1, f2 = f[0], f[1]
        r1 = tau[0] - (j11 * f1 + j21 * f2) - cq1 - g1
        r2 = tau[1] - (j12 * f1 + j22 * f2) - cq2 - g2
        det = d11 * d22 - d12 * d12
        return c.xp.stack([x[2], x[3], (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det])


class _PDBase(Block):
    def __init__(self, ports: dict, name: str = "ctrl") -> None:
        super().__init__(name)
        for port, shape in ports.items():
            self.declare_input(port, shape)
        self.declare_parameter("Kp", 400.0)
        self.declare_parameter("Kd", 40.0)
        self.declare_output("tau", (2,), self.calc)


class NumpyPD(_PDBase):
    """``tau = J^T (Kp (x_d - x) + Kd (xdot_d - J qdot)) + G`` in array code."""

    def __init__(self, bundled: bool, name: str = "ctrl") -> None:
        ports = {"q": (4,), "x": (2,), "xd": (4,)}
        ports.update({"kin": (6,)} if bundled else {"J": (2, 2), "G": (2,)})
        super().__init__(ports, name)
        self.bundled = bundled

    def calc(self, c):
        u, p = c.u, c.p
        if self.bundled:
            J, G = u["kin"][:4].reshape(2, 2), u["kin"][4:]
        else:
            J, G = u["J"], u["G"]
        xd = u["xd"]
        fc = p["Kp"] * (xd[:2] - u["x"]) + p["Kd"] * (xd[2:] - J @ u["q"][2:])
        return J.T @ fc + G


class ScalarPlainPD(_PDBase):
    def __init__(self, name: str = "ctrl") -> None:
        super().__init__({"q": (4,), "x": (2,), "xd": (4,), "J": (2, 2), "G": (2,)}, name)

    def calc(self, c):
        u, p = c.u, c.p
        q, x, xd, J, G = u["q"], u["x"], u["xd"], u["J"], u["G"]
        j11, j12, j21, j22 = J[0, 0], J[0, 1], J[1, 0], J[1, 1]
        Kp, Kd, qd1, qd2 = p["Kp"], p["Kd"], q[2], q[3]
        fx = Kp * (xd[0] - x[0]) + Kd * (xd[2] - (j11 * qd1 + j12 * qd2))
        fy = Kp * (xd[1] - x[1]) + Kd * (xd[3] - (j21 * qd1 + j22 * qd2))
        return c.xp.stack([j11 * fx + j21 * fy + G[0], j12 * fx + j22 * fy + G[1]])


def diagram(style: str) -> blocks.Diagram:
    """The arm-wall-pd loop with plant and controller written in ``style``."""
    if style == "scalar_bundled":
        return awp.diagram()
    arm, ctrl, bundled = {"numpy_plain": (NumpyPlainArm(False), NumpyPD(False), False),
                          "numpy_cached": (NumpyPlainArm(True), NumpyPD(False), False),
                          "numpy_bundled": (NumpyBundledArm(), NumpyPD(True), True),
                          "scalar_plain": (ScalarPlainArm(False), ScalarPlainPD(), False),
                          "scalar_cached": (ScalarPlainArm(True), ScalarPlainPD(), False)}[style]
    b = blocks.DiagramBuilder(f"arm_wall_pd_{style}")
    for block in (awp.Reference(), arm, awp.Wall(), ctrl):
        b.add(block)
    wires = [("ref.xd", "ctrl.xd"), ("arm.q", "ctrl.q"), ("arm.x", "ctrl.x"), ("arm.x", "wall.x"),
             ("wall.f", "arm.f"), ("ctrl.tau", "arm.tau")]
    wires += [("arm.kin", "ctrl.kin")] if bundled else [("arm.J", "ctrl.J"), ("arm.G", "ctrl.G")]
    for src, dst in wires:
        b.connect(src, dst)
    return b.build()


STYLES = ("numpy_plain", "numpy_cached", "numpy_bundled", "scalar_plain", "scalar_cached", "scalar_bundled")


def eval_us(d: blocks.Diagram, n: int = 5000, repeat: int = 3) -> float:
    """Best CPU time [us] of one derivative evaluation of ``d`` by the interpreted engine."""
    from blocks.sim.evaluator import Evaluator
    ctx = d.create_context()
    ev = Evaluator(d, ctx, record=set())
    np.copyto(ev.E, ctx.x)
    D = np.zeros(ev.layout.nx)
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for k in range(n):
            ev.eval_deriv(1e-3 * k, D)
        best = min(best, (time.process_time() - t0) / n * 1e6)
    return best


def main(repeat: int = 2) -> dict:
    diagrams = {s: diagram(s) for s in STYLES}
    t_run = {s: math.inf for s in STYLES}
    t_mono, err = math.inf, {}
    for _ in range(repeat):  # interleaved, so a burst of load on the shared machine hits all alike
        tm, ref = awp.best_of(awp.monolithic, 1)
        t_mono = min(t_mono, tm)
        for s, d in diagrams.items():
            t, res = awp.best_of(lambda: blocks.simulate(d, awp.T_FINAL, solver="rk4", dt=awp.H,  # noqa: B023
                                                         record=["arm.q"]), 1)
            t_run[s] = min(t_run[s], t)
            err[s] = float(np.abs(res["arm.q"] - ref).max())
    t_eval = {s: eval_us(d) for s, d in diagrams.items()}
    figures = {"monolithic_numpy_s": t_mono}
    for s in STYLES:
        figures[s] = {"eval_us": t_eval[s], "run_s": t_run[s], "over_numpy": t_run[s] / t_mono,
                      "max_abs_diff_vs_numpy_rad": err[s]}
    print(f"block_styles: arm_wall_pd's plant and controller written six ways, interpreted, 20 s RK4 1 ms "
          f"(best CPU time of {repeat}; load {os.getloadavg()[0]:.1f})")
    print(f"  monolithic numpy RK4 loop : {t_mono * 1e3:8.1f} ms   (baseline)")
    for s in STYLES:
        f = figures[s]
        print(f"  {s:16s}: {f['eval_us']:6.1f} us per evaluation   run {f['run_s'] * 1e3:8.1f} ms   "
              f"ratio {f['over_numpy']:5.2f} x baseline   max |q - q_numpy| {f['max_abs_diff_vs_numpy_rad']:.1e}")
    return figures


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
