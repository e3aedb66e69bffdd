"""Benchmark: a two-link arm against a wall under Cartesian PD control, 20 s, RK4 h = 1 ms.

The same equations three ways, timed in one run:

1. the interpreted engine, as four blocks (reference, controller, plant, wall);
2. the fused path (the whole loop compiled to C; its one-time compile reported apart);
3. a monolithic numpy RK4 loop, the baseline;
4. the same loop compiled by numba (``@njit``, its JIT compile excluded), the compiled baseline the fused
   path is measured against (when numba is installed: it is in the ``test`` extra, not a dependency).

Plant: m = 10 kg, l = 1 m, I = 0.83 kg m^2 about the centre of mass at l/2, g = 9.8 m/s^2,
in a vertical plane. Wall: f = [k_w max(0, x1 - 1.1), 0], k_w = 1000 N/m, entering as -J^T f.
Reference: x_d = [1 - 0.3 cos t, 1 + 0.3 sin t]. Controller:
tau = J^T (Kp (x_d - x) + Kd (xdot_d - J qdot)) + G(q), Kp = 400, Kd = 40.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

import blocks
from blocks import Block

M, L, LC, INERTIA, GRAV = 10.0, 1.0, 0.5, 0.83, 9.8
Q0 = (0.58 * math.pi, -0.58 * math.pi)
T_FINAL, H = 20.0, 1e-3


def arm_terms(xp, q1, q2, qd1, qd2, p):
    """Mass matrix, Coriolis product, gravity and Jacobian of the two-link arm (shared by all three runs)."""
    m, l, lc, I, g = p["m"], p["l"], p["lc"], p["I"], p["g"]
    c1, s1 = xp.cos(q1), xp.sin(q1)
    c2, s2 = xp.cos(q2), xp.sin(q2)
    # angle-sum identities: one sine/cosine pair fewer, which is most of the compiled loop's time
    c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
    d22 = m * lc * lc + I
    d12 = d22 + m * l * lc * c2
    d11 = d12 + m * l * l + m * lc * lc + I + m * l * lc * c2
    hh = -m * l * lc * s2
    cq1 = hh * qd2 * qd1 + hh * (qd1 + qd2) * qd2
    cq2 = -hh * qd1 * qd1
    g2 = m * lc * g * c12
    g1 = (m * lc + m * l) * g * c1 + g2
    j11, j12 = -l * s1 - l * s12, -l * s12
    j21, j22 = l * c1 + l * c12, l * c12
    return d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, c1, s1, c12, s12


class Reference(Block):
    def __init__(self, name="ref"):
        super().__init__(name)
        self.declare_output("xd", (4,), self.calc, feedthrough=())

    def calc(self, c):
        xp, t = c.xp, c.t
        ct, st = xp.cos(t), xp.sin(t)
        return xp.stack([1.0 - 0.3 * ct, 1.0 + 0.3 * st, 0.3 * st, 0.3 * ct])


class Arm(Block):
    """The plant. Its kinematics come out as two ports, ``x`` (the end-effector position, which the wall
    reads) and ``kin`` = [J11, J12, J21, J22, G1, G2] (the Jacobian row-major and the gravity torque,
    which only the controller reads), all computed once per evaluation in a cache entry.

    Why a bundle rather than a (2, 2) port ``J`` and a port ``G``: on the numeric path every port
    value is one small numpy array, built by the producer and indexed by the consumer; that costs
    about half a microsecond however few its elements, so signals always read together travel
    together (as a bus does in Simulink).
    """

    def __init__(self, name="arm"):
        super().__init__(name)
        self.declare_input("tau", (2,))
        self.declare_input("f", (2,))
        for k, v in dict(m=M, l=L, lc=LC, I=INERTIA, g=GRAV).items():
            self.declare_parameter(k, v)
        self.declare_state((4,), [Q0[0], Q0[1], 0.0, 0.0])
        self.declare_cache("terms", self.calc_terms)
        self.declare_output("q", (4,), lambda c: c.x, feedthrough=())
        self.declare_output("x", (2,), lambda c: c.cache["terms"][1], feedthrough=())
        self.declare_output("kin", (6,), lambda c: c.cache["terms"][2], feedthrough=())

    def calc_terms(self, c):
        xp, x, l = c.xp, c.x, c.p["l"]
        t = arm_terms(xp, x[0], x[1], x[2], x[3], c.p)
        d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, c1, s1, c12, s12 = t
        return t, xp.stack([l * c1 + l * c12, l * s1 + l * s12]), xp.stack([j11, j12, j21, j22, g1, g2])

    def derivatives(self, c):
        xp, x = c.xp, c.x
        d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, *_ = c.cache["terms"][0]
        tau, f = c.u["tau"], c.u["f"]
        f1, f2 = f[0], f[1]
        r1 = tau[0] - (j11 * f1 + j21 * f2) - cq1 - g1
        r2 = tau[1] - (j12 * f1 + j22 * f2) - cq2 - g2
        det = d11 * d22 - d12 * d12
        return xp.stack([x[2], x[3], (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det])


class Wall(Block):
    def __init__(self, name="wall"):
        super().__init__(name)
        self.declare_input("x", (2,))
        self.declare_parameter("k_w", 1000.0)
        self.declare_parameter("x_w", 1.1)
        self.declare_output("f", (2,), self.calc)

    def calc(self, c):
        xp = c.xp
        return xp.stack([c.p["k_w"] * xp.maximum(0.0, c.u["x"][0] - c.p["x_w"]), 0.0])


class PD(Block):
    """Cartesian PD with gravity compensation, on the plant's kinematic outputs."""

    def __init__(self, name="ctrl"):
        super().__init__(name)
        for port, shape in (("q", 4), ("x", 2), ("kin", 6), ("xd", 4)):
            self.declare_input(port, shape)
        self.declare_parameter("Kp", 400.0)
        self.declare_parameter("Kd", 40.0)
        self.declare_output("tau", (2,), self.calc)

    def calc(self, c):
        u, p = c.u, c.p
        q, x, xd, k = u["q"], u["x"], u["xd"], u["kin"]
        j11, j12, j21, j22, g1, g2 = k[0], k[1], k[2], k[3], k[4], k[5]
        Kp, Kd, qd1, qd2 = p["Kp"], p["Kd"], q[2], q[3]
        fx = Kp * (xd[0] - x[0]) + Kd * (xd[2] - (j11 * qd1 + j12 * qd2))
        fy = Kp * (xd[1] - x[1]) + Kd * (xd[3] - (j21 * qd1 + j22 * qd2))
        return c.xp.stack([j11 * fx + j21 * fy + g1, j12 * fx + j22 * fy + g2])


def diagram():
    b = blocks.DiagramBuilder("arm_wall_pd")
    b.add(Reference())
    b.add(Arm())
    b.add(Wall())
    b.add(PD())
    b.connect("ref.xd", "ctrl.xd")
    b.connect("arm.q", "ctrl.q")
    b.connect("arm.x", "ctrl.x")
    b.connect("arm.kin", "ctrl.kin")
    b.connect("arm.x", "wall.x")
    b.connect("wall.f", "arm.f")
    b.connect("ctrl.tau", "arm.tau")
    return b.build()


P = dict(m=M, l=L, lc=LC, I=INERTIA, g=GRAV)


def monolithic(t_final=T_FINAL, h=H, k_w=1000.0):
    """The baseline: the same equations in one numpy RK4 loop."""
    xp = blocks.backend.NUMPY
    p = P
    Kp, Kd, x_w, l = 400.0, 40.0, 1.1, L

    def rhs(t, s):
        q1, q2, qd1, qd2 = s
        d11, d12, d22, cq1, cq2, g1, g2, j11, j12, j21, j22, c1, s1, c12, s12 = arm_terms(xp, q1, q2, qd1, qd2, p)
        ct, st = np.cos(t), np.sin(t)
        x = l * c1 + l * c12
        y = l * s1 + l * s12
        fx = Kp * (1.0 - 0.3 * ct - x) + Kd * (0.3 * st - (j11 * qd1 + j12 * qd2))
        fy = Kp * (1.0 + 0.3 * st - y) + Kd * (0.3 * ct - (j21 * qd1 + j22 * qd2))
        fw = k_w * np.maximum(0.0, x - x_w)
        r1 = j11 * fx + j21 * fy + g1 - j11 * fw - cq1 - g1
        r2 = j12 * fx + j22 * fy + g2 - j12 * fw - cq2 - g2
        det = d11 * d22 - d12 * d12
        return np.array([qd1, qd2, (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det])

    n = int(round(t_final / h))
    s = np.array([Q0[0], Q0[1], 0.0, 0.0])
    out = np.empty((n + 1, 4))
    out[0] = s
    t = 0.0
    for k in range(n):
        k1 = rhs(t, s)
        k2 = rhs(t + h / 2, s + h / 2 * k1)
        k3 = rhs(t + h / 2, s + h / 2 * k2)
        k4 = rhs(t + h, s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (k + 1) * h
        out[k + 1] = s
    return out


def numba_loop():
    """The monolithic loop in plain scalar code compiled by numba, or None without numba.

    Returns a function ``(t_final, h, k_w) -> states (n+1, 4)``; the first call compiles it.
    """
    try:
        from numba import njit
    except ImportError:
        return None
    m, l, lc, inertia, g = M, L, LC, INERTIA, GRAV
    Kp, Kd, x_w = 400.0, 40.0, 1.1

    @njit(cache=False, fastmath=False)
    def rhs(t, s, k_w, out):
        q1, q2, qd1, qd2 = s[0], s[1], s[2], s[3]
        c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
        c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
        d22 = m * lc * lc + inertia
        d12 = d22 + m * l * lc * c2
        d11 = d12 + m * l * l + m * lc * lc + inertia + m * l * lc * c2
        hh = -m * l * lc * s2
        cq1 = hh * qd2 * qd1 + hh * (qd1 + qd2) * qd2
        cq2 = -hh * qd1 * qd1
        g2 = m * lc * g * c12
        g1 = (m * lc + m * l) * g * c1 + g2
        j11, j12, j21, j22 = -l * s1 - l * s12, -l * s12, l * c1 + l * c12, l * c12
        ct, st = math.cos(t), math.sin(t)
        x, y = l * c1 + l * c12, l * s1 + l * s12
        fx = Kp * (1.0 - 0.3 * ct - x) + Kd * (0.3 * st - (j11 * qd1 + j12 * qd2))
        fy = Kp * (1.0 + 0.3 * st - y) + Kd * (0.3 * ct - (j21 * qd1 + j22 * qd2))
        fw = k_w * max(0.0, x - x_w)
        r1 = j11 * fx + j21 * fy + g1 - j11 * fw - cq1 - g1
        r2 = j12 * fx + j22 * fy + g2 - j12 * fw - cq2 - g2
        det = d11 * d22 - d12 * d12
        out[0], out[1] = qd1, qd2
        out[2], out[3] = (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det

    @njit(cache=False, fastmath=False)
    def run(t_final, h, k_w):
        n = int(round(t_final / h))
        s = np.array([Q0[0], Q0[1], 0.0, 0.0])
        out = np.empty((n + 1, 4))
        out[0] = s
        k1, k2, k3, k4, tmp = np.empty(4), np.empty(4), np.empty(4), np.empty(4), np.empty(4)
        t = 0.0
        for k in range(n):
            rhs(t, s, k_w, k1)
            for i in range(4):
                tmp[i] = s[i] + h / 2 * k1[i]
            rhs(t + h / 2, tmp, k_w, k2)
            for i in range(4):
                tmp[i] = s[i] + h / 2 * k2[i]
            rhs(t + h / 2, tmp, k_w, k3)
            for i in range(4):
                tmp[i] = s[i] + h * k3[i]
            rhs(t + h, tmp, k_w, k4)
            for i in range(4):
                s[i] = s[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
            t = (k + 1) * h
            out[k + 1] = s
        return out

    return run


def best_of(fn, repeat):
    """Best CPU time of ``repeat`` calls: CPU time is what the run costs, wall time also counts the other
    processes of a shared machine."""
    best, value = math.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        value = fn()
        best = min(best, time.process_time() - t0)
    return best, value


def machinery_overhead(d, n: int = 20000, repeat: int = 3) -> tuple[float, float]:
    """CPU time [us] of one engine evaluation and of the same block functions called directly.

    The difference is what the engine adds beyond the blocks' own math (context time, value
    stores, calls through the generated plan), measured on the derivative evaluation RK4 uses.
    """
    from blocks.sim.evaluator import Evaluator
    ctx = d.create_context()
    ev = Evaluator(d, ctx, record=set())
    np.copyto(ev.E, ctx.x)
    D = np.zeros(ev.layout.nx)
    c = ev.ctxs
    leaves = d.flat.leaves
    ref, arm, wall, ctrl = (leaves[k] for k in ("ref", "arm", "wall", "ctrl"))
    ca_, cr, cw, cc = c["arm"], c["ref"], c["wall"], c["ctrl"]
    q_port, x_port, k_port = (arm.output_ports[n].calc for n in ("q", "x", "kin"))

    def direct(t):
        ca_.cache["terms"] = arm.calc_terms(ca_)
        xd = ref.calc(cr)
        q, x, kin = q_port(ca_), x_port(ca_), k_port(ca_)
        f = wall.calc(cw)
        tau = ctrl.calc(cc)
        return arm.derivatives(ca_), xd, q, x, kin, f, tau

    def loop(fn):
        t0 = time.process_time()
        for k in range(n):
            fn(1e-3 * k)
        return (time.process_time() - t0) / n * 1e6

    eng = min(loop(lambda t: ev.eval_deriv(t, D)) for _ in range(repeat))
    dir_ = min(loop(direct) for _ in range(repeat))
    return eng, dir_


class _Stub(Block):
    """The ports, state, caches and feedthrough of ``block``, with functions that return preallocated
    arrays: a diagram of stubs costs the engine's work per evaluation and no block math at all."""

    def __init__(self, block: Block):
        super().__init__(block.name)
        for name, port in block.input_ports.items():
            self.declare_input(name, port.shape)
        if block.state_shape is not None:
            self.declare_state(block.state_shape, 0.0)
            zero_x = np.zeros(block.state_shape)
            self.derivatives = lambda c: zero_x
        for name in block.caches:
            self.declare_cache(name, lambda c: None)
        for name, port in block.output_ports.items():
            zero = np.zeros(port.shape)
            self.declare_output(name, port.shape, lambda c, v=zero: v, feedthrough=port.feedthrough)


def engine_floor(d, n: int = 20000, repeat: int = 7) -> float:
    """CPU time [us] of one derivative evaluation of ``d`` with every block replaced by its stub.

    That is the engine's own cost (the planned calls, value stores and context time) for this
    port structure; the rest of an evaluation is the blocks' code.
    """
    from blocks.sim.evaluator import Evaluator
    b = blocks.DiagramBuilder("stubs")
    for block in d.flat.leaves.values():
        b.add(_Stub(block))
    for (dst, port), (src, out) in d.flat.sources.items():
        b.connect(f"{src}.{out}", f"{dst}.{port}")
    stubs = b.build()
    ev = Evaluator(stubs, stubs.create_context(), record=set())
    D = np.zeros(ev.layout.nx)
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for k in range(n):
            ev.eval_deriv(1e-3 * k, D)
        best = min(best, (time.process_time() - t0) / n * 1e6)
    return best


def main(repeat: int = 3) -> dict:
    d = diagram()
    engine = lambda: blocks.simulate(d, T_FINAL, solver="rk4", dt=H, record=["arm.q"])  # noqa: E731
    t_mono, t_eng = math.inf, math.inf
    for _ in range(repeat):  # interleaved, so a burst of load hits both alike
        tm, ref = best_of(monolithic, 1)
        te, res = best_of(engine, 1)
        t_mono, t_eng = min(t_mono, tm), min(t_eng, te)
    c0 = time.perf_counter()
    first = blocks.simulate(d, T_FINAL, solver="rk4", dt=H, record=["arm.q"], fused=True)
    t_first = time.perf_counter() - c0
    fused_runs = [best_of(lambda: blocks.simulate(d, T_FINAL, solver="rk4", dt=H, record=["arm.q"], fused=True), 1)
                  for _ in range(max(repeat, 5))]
    t_fused, fres = min(fused_runs, key=lambda r: r[0])
    loop_fused = min(r.stats["run_s"] for _, r in fused_runs)
    nb = numba_loop()
    t_numba = t_fused_vs = math.inf
    err_numba = math.nan
    if nb is not None:
        nb(0.01, H, 1000.0)  # the JIT compile, not timed
        for _ in range(max(repeat, 5)):  # interleaved with fused runs: the ratio is of the same moments
            tn, nres = best_of(lambda: nb(T_FINAL, H, 1000.0), 1)
            tf, _ = best_of(lambda: blocks.simulate(d, T_FINAL, solver="rk4", dt=H, record=["arm.q"], fused=True), 1)
            t_numba, t_fused_vs = min(t_numba, tn), min(t_fused_vs, tf)
        err_numba = float(np.abs(nres - ref).max())
    err_eng = np.abs(res["arm.q"] - ref).max()
    err_fused = np.abs(fres["arm.q"] - ref).max()
    n_evals = 4 * int(round(T_FINAL / H))
    per_block_us = (t_eng - t_mono) / n_evals / 4 * 1e6
    eval_us, direct_us = machinery_overhead(d)
    machinery_us = (eval_us - direct_us) / 4
    floor_us = engine_floor(d)
    figures = {
        "monolithic_numpy_s": t_mono, "engine_s": t_eng, "engine_over_numpy": t_eng / t_mono,
        "engine_minus_numpy_per_block_eval_us": per_block_us,
        "engine_eval_us": eval_us, "direct_block_calls_us": direct_us,
        "engine_machinery_per_block_eval_us": machinery_us,
        "engine_floor_eval_us": floor_us, "engine_floor_per_block_eval_us": floor_us / 4,
        "fused_s": t_fused, "fused_run_only_s": loop_fused,
        "fused_first_call_s": t_first, "fused_compile_s": first.stats["compile_s"],
        "fused_first_call_cached": bool(first.stats["cached"]),
        "fused_over_numpy": t_fused / t_mono,
        "numba_s": t_numba, "fused_beside_numba_s": t_fused_vs, "fused_over_numba": t_fused_vs / t_numba,
        "max_abs_diff_numba_vs_numpy": err_numba,
        "max_abs_diff_engine_vs_numpy": float(err_eng), "max_abs_diff_fused_vs_numpy": float(err_fused),
    }
    print(f"arm_wall_pd: 20 s, RK4 h = 1 ms, 4 blocks (best CPU time of {repeat}; load {os.getloadavg()[0]:.1f})")
    print(f"  monolithic numpy RK4 loop : {t_mono * 1e3:9.1f} ms   (baseline)")
    print(f"  interpreted engine        : {t_eng * 1e3:9.1f} ms   ratio {t_eng / t_mono:5.2f} x baseline"
          f"   ({per_block_us:+.2f} us per block evaluation more than the monolithic loop)")
    print(f"    one evaluation          : {eval_us:9.2f} us  engine, {direct_us:.2f} us the same block functions "
          f"called directly: the engine adds {machinery_us:.2f} us per block evaluation")
    print(f"    engine alone            : {floor_us:9.2f} us  per evaluation of the same ports with stub blocks "
          f"({floor_us / 4:.2f} us per block evaluation)")
    print(f"  fused compiled path       : {t_fused * 1e3:9.2f} ms   ratio {t_fused / t_mono:7.4f} x baseline"
          f"   (loop only {loop_fused * 1e3:.2f} ms)")
    print(f"    one-time compile        : {first.stats['compile_s']:9.2f} s    (first call {t_first:.2f} s, "
          f"cached: {first.stats['cached']})")
    if nb is not None:
        print(f"  numba loop (@njit)        : {t_numba * 1e3:9.2f} ms   fused beside it {t_fused_vs * 1e3:.2f} ms: "
              f"fused / numba = {t_fused_vs / t_numba:.2f} x (target <= 1.2 x; interleaved, best of {max(repeat, 5)})")
    else:
        print("  numba loop                : not measured (numba is not installed: pip install numba)")
    print(f"  max |q - q_numpy|         : engine {err_eng:.2e}, fused {err_fused:.2e}, numba {err_numba:.2e}")
    return figures


def targets(figures: dict) -> list:
    """The cold compile of arm-wall-pd (<= 0.3 s): the first fused call in this run (fusion, C
    generation, compiler, one run), against the monolithic numpy loop of the same run."""
    import targets as T
    cached = "" if not figures["fused_first_call_cached"] else "; the library was already on disk"
    rows = [T.Target(T.COLD_COMPILE_ARM_WALL_PD, figures["fused_first_call_s"], 0.3, "s",
                     baseline=figures["monolithic_numpy_s"], baseline_label="monolithic numpy loop, 20 s",
                     note=f"first fused call; compiler {figures['fused_compile_s']:.2f} s of it{cached}")]
    if math.isfinite(figures["numba_s"]):
        # the limit is 1.2 x the numba loop of this run: the row's figure and limit are both in ms
        rows.append(T.Target(T.ARM_WALL_PD_VS_NUMBA, figures["fused_beside_numba_s"] * 1e3,
                             1.2 * figures["numba_s"] * 1e3, "ms", baseline=figures["numba_s"] * 1e3,
                             baseline_label="the same loop under numba @njit",
                             note=f"limit 1.2 x the baseline; numba vs numpy loop "
                                  f"{figures['max_abs_diff_numba_vs_numpy']:.1e} rad"))
    return rows


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
