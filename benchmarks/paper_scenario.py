r"""Benchmark: the 20 s scenario of Section IV (BFNN mode, sgn, RK4 h = 1 ms, node growth every step).

The same closed loop three ways, timed in one run:

1. the interpreted engine on :func:`bfnn_blocks.paper_diagram` (nine blocks);
2. the fused path (the whole loop compiled to C; the one-time compile reported apart);
3. :func:`monolithic`, a plain numpy/Python RK4 loop of the same equations written
   independently of the blocks (it imports nothing from ``bfnn_blocks``), the baseline;
4. the same loop written by hand in C (``benchmarks/c/paper_loop.c``, :mod:`hand_c`: the networks and
   RK4 over the active nodes only, ``cc -O2``), the compiled limit the fused path is measured against.

The monolithic loop is also the independent check of the blocks: its trajectory
must agree with the engine's (``tests/bfnn/test_monolithic_reference.py`` does
this for 1 s; this benchmark reports the difference over the whole 20 s).

Equations (numbers of the paper):

* plant (1) in joint space, two uniform rods (centre of mass at l/2), gravity along -y,
  ``D qddot + c(q, qdot) + G = J^T (tau_x - f_e)``;
* wall (32) ``f_e = [k_w max(0, x_1 - x_w), 0]``;
* circle (33) ``x_d = [1 - 0.3 cos t, 1 + 0.3 sin t]``;
* impedance reference (5) ``D_m (xddot_r - xddot_d) + C_m (xdot_r - xdot_d) + G_m (x_r - x_d) = -f_e``
  (diagonal gains, so per axis);
* BLF virtual control (15)-(20): ``z1 = x - x_r``, ``phi = mu^2/(2 pi z1) sin(pi z1^2/mu^2)``,
  ``alpha1 = xdot_r - K1 phi``, ``z2 = xdot - alpha1``, ``rho = z1 / cos^2(pi z1^2/(2 mu^2))``,
  ``alpha1dot = xddot_r - K1 phi'(z1) (xdot - xdot_r)``;
* three growing normalised Gaussian networks (10)-(14) for D_x (input q), C_x (q, qdot),
  G_x (q); a node is added at the current input when the nearest centre is farther
  than Theta, its weight set to the current output (kept as an offset on top of the
  integrated weights, so the integrated state never jumps); adaptive law (26)
  ``d/dt W_j = -Gamma (vartheta_j z2 a^T + delta W_j)``;
* control law (21) ``tau_x = -rho + D_hat alpha1dot + C_hat alpha1 + G_hat - Kp z2 - Kr sgn(z2) + f_e``.

Growth runs at every grid instant ``k h`` (including t = 0) after the step that
reaches it, from the values at that instant, as the engine's periodic updates do.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any

import numpy as np

T_FINAL, H = 20.0, 1e-3

# Section IV and Table I, written out here on purpose (not imported from bfnn_blocks)
M1 = M2 = 10.0
L1 = L2 = 1.0
I1 = I2 = 0.83
GRAV = 9.8
Q0 = (0.58 * math.pi, -0.58 * math.pi)
DM, CM, GM = 0.1, 20.0, 100.0                 # diagonal target impedance, per axis
K1 = (40.0, 60.0)
KR = (20.0, 20.0)
KP = (80.0, 80.0)
MU = (0.5, 0.5)
CENTER, RADIUS, OMEGA = (1.0, 1.0), 0.3, 1.0
THETA = {"D": 0.3, "C": 0.5, "G": 0.2}
DELTA = {"D": 1.5, "C": 1.5, "G": 2.0}
GAMMA = 1.0


class GrowingNetwork:
    """A normalised Gaussian network with at most ``n_max`` nodes, grown at the current input.

    ``centres`` (n_max, n_in), ``offsets`` (n_max, n_out) and ``k`` (active nodes) change only
    in :meth:`grow`; the integrated weights X (n_max, n_out) live in the RK4 state vector and
    the network's weights are ``X + offsets``.
    """

    def __init__(self, name: str, c0: np.ndarray, n_out: int, theta: float, delta: float, n_max: int) -> None:
        self.name = name
        self.centres = np.zeros((n_max, c0.size))
        self.centres[0] = c0
        self.offsets = np.zeros((n_max, n_out))
        self.k = 1
        self.theta = theta
        self.eta2 = theta * theta          # membership width eta = Theta
        self.delta = delta
        self.n_max = n_max

    def regressor(self, xi: np.ndarray) -> np.ndarray:
        """vartheta over the active nodes (k,); shifted by the nearest distance so the sum is >= 1."""
        diff = self.centres[:self.k] - xi
        d2 = (diff * diff).sum(axis=1)
        s = np.exp((d2.min() - d2) / self.eta2)
        return s / s.sum()

    def grow(self, xi: np.ndarray, X: np.ndarray, t: float) -> None:
        k = self.k
        diff = self.centres[:k] - xi
        d2min = (diff * diff).sum(axis=1).min()
        if not d2min > self.theta * self.theta:
            return
        if k == self.n_max:
            raise RuntimeError(f"network {self.name} needs node {k + 1} at t = {t:.4f} s but n_max = {self.n_max}")
        f_here = self.regressor(xi) @ (X[:k] + self.offsets[:k])
        self.centres[k] = xi
        self.offsets[k] = f_here - X[k]
        self.k = k + 1


def monolithic(t_final: float = T_FINAL, h: float = H, sign: str = "sgn", eps: float = 0.01,
               k_w: float = 1000.0, x_w: float = 1.1, n_max: int = 16) -> dict[str, Any]:
    """The Section IV closed loop in one RK4 loop (numpy for the networks, floats for the rest).

    Parameters
    ----------
    t_final : float
        End time [s].
    h : float
        RK4 step [s].
    sign : {"sgn", "tanh"}
        Switching term of (21): ``sgn(z2)`` or ``tanh(z2/eps)``.
    eps : float
        Boundary layer [m/s] of ``sign="tanh"``.
    k_w : float
        Wall stiffness [N/m].
    x_w : float
        Wall position [m].
    n_max : int
        Node capacity of each network.

    Returns
    -------
    dict
        ``t`` (n+1,), ``q``, ``qdot``, ``x`` (n+1, 2) [rad, rad/s, m], ``nodes`` (n+1, 3) (D, C, G),
        ``weights`` {"D", "C", "G"}: final effective weights (n_max, n_out), ``state``: final RK4 state.
    """
    lc1, lc2 = 0.5 * L1, 0.5 * L2
    d22 = M2 * lc2 * lc2 + I2
    d11_0 = M1 * lc1 * lc1 + I1 + M2 * (L1 * L1 + lc2 * lc2) + I2
    b = M2 * L1 * lc2
    g1c, g2c = (M1 * lc1 + M2 * L1) * GRAV, M2 * lc2 * GRAV
    k1x, k1y = K1
    mux2, muy2 = MU[0] * MU[0], MU[1] * MU[1]
    cx, cy = CENTER
    pi = math.pi
    use_tanh = sign == "tanh"
    if sign not in ("sgn", "tanh"):
        raise ValueError(f"sign must be 'sgn' or 'tanh', got {sign!r}")

    q0 = np.array(Q0)
    nets = {"D": GrowingNetwork("D", q0, 4, THETA["D"], DELTA["D"], n_max),
            "C": GrowingNetwork("C", np.concatenate([q0, np.zeros(2)]), 4, THETA["C"], DELTA["C"], n_max),
            "G": GrowingNetwork("G", q0, 2, THETA["G"], DELTA["G"], n_max)}
    net_d, net_c, net_g = nets["D"], nets["C"], nets["G"]
    # state: q (2), qdot (2), x_r (2), xdot_r (2), then the integrated weights of D, C, G
    iD, iC, iG = 8, 8 + 4 * n_max, 8 + 8 * n_max
    n_state = 8 + 10 * n_max
    s = np.zeros(n_state)
    s[0:2] = Q0
    s[4:8] = (cx - RADIUS, cy, 0.0, RADIUS * OMEGA)   # x_r(0) = x_d(0), xdot_r(0) = xdot_d(0)

    def phi_dphi(z: float, mu2: float) -> tuple[float, float]:
        """phi of (20) and its derivative; phi(0) = 0, phi'(0) = 1/2 (removable singularity)."""
        if z == 0.0:
            return 0.0, 0.5
        u = pi * z * z / mu2
        su = math.sin(u)
        return mu2 / (2.0 * pi * z) * su, math.cos(u) - su / (2.0 * u)

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        q1, q2, w1, w2, xr, yr, vxr, vyr = s[0:8].tolist()
        # trajectory (33)
        wt = OMEGA * t
        cw, sw = math.cos(wt), math.sin(wt)
        xd, yd = cx - RADIUS * cw, cy + RADIUS * sw
        vxd, vyd = RADIUS * OMEGA * sw, RADIUS * OMEGA * cw
        axd, ayd = RADIUS * OMEGA * OMEGA * cw, -RADIUS * OMEGA * OMEGA * sw
        # kinematics
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        j11, j12 = -L1 * s1 - L2 * s12, -L2 * s12
        j21, j22 = L1 * c1 + L2 * c12, L2 * c12
        x, y = L1 * c1 + L2 * c12, L1 * s1 + L2 * s12
        vx, vy = j11 * w1 + j12 * w2, j21 * w1 + j22 * w2
        # wall (32)
        fx = k_w * (x - x_w) if x > x_w else 0.0
        # impedance reference (5)
        axr = axd - (fx + CM * (vxr - vxd) + GM * (xr - xd)) / DM
        ayr = ayd - (CM * (vyr - vyd) + GM * (yr - yd)) / DM
        # BLF virtual control (15)-(20)
        ex, ey = x - xr, y - yr
        phx, dphx = phi_dphi(ex, mux2)
        phy, dphy = phi_dphi(ey, muy2)
        a1x, a1y = vxr - k1x * phx, vyr - k1y * phy
        z2x, z2y = vx - a1x, vy - a1y
        cbx, cby = math.cos(pi * ex * ex / (2.0 * mux2)), math.cos(pi * ey * ey / (2.0 * muy2))
        rhox, rhoy = ex / (cbx * cbx), ey / (cby * cby)
        a1dx = axr - k1x * dphx * (vx - vxr)
        a1dy = ayr - k1y * dphy * (vy - vyr)
        # networks (10)-(14)
        xq = s[0:2]
        th_d = net_d.regressor(xq)
        th_c = net_c.regressor(s[0:4])
        th_g = net_g.regressor(xq)
        kd, kc, kg = net_d.k, net_c.k, net_g.k
        wd = s[iD:iD + 4 * kd].reshape(kd, 4) + net_d.offsets[:kd]
        wc = s[iC:iC + 4 * kc].reshape(kc, 4) + net_c.offsets[:kc]
        wg = s[iG:iG + 2 * kg].reshape(kg, 2) + net_g.offsets[:kg]
        dh11, dh12, dh21, dh22 = (th_d @ wd).tolist()
        ch11, ch12, ch21, ch22 = (th_c @ wc).tolist()
        gh1, gh2 = (th_g @ wg).tolist()
        # control law (21)
        if use_tanh:
            sgx, sgy = math.tanh(z2x / eps), math.tanh(z2y / eps)
        else:
            sgx = 1.0 if z2x > 0.0 else (-1.0 if z2x < 0.0 else 0.0)
            sgy = 1.0 if z2y > 0.0 else (-1.0 if z2y < 0.0 else 0.0)
        tx = (dh11 * a1dx + dh12 * a1dy + ch11 * a1x + ch12 * a1y + gh1
              - rhox - KP[0] * z2x - KR[0] * sgx + fx)
        ty = (dh21 * a1dx + dh22 * a1dy + ch21 * a1x + ch22 * a1y + gh2
              - rhoy - KP[1] * z2y - KR[1] * sgy)
        # plant (1): D qddot + c + G = J^T (tau_x - f_e)
        c2, s2 = math.cos(q2), math.sin(q2)
        d12 = d22 + b * c2
        d11 = d11_0 + 2.0 * b * c2
        hh = b * s2
        r1 = j11 * (tx - fx) + j21 * ty + hh * (2.0 * w1 + w2) * w2 - g1c * c1 - g2c * c12
        r2 = j12 * (tx - fx) + j22 * ty - hh * w1 * w1 - g2c * c12
        det = d11 * d22 - d12 * d12
        ds = np.zeros(n_state)
        ds[0:8] = (w1, w2, (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det, vxr, vyr, axr, ayr)
        # adaptive laws (26)
        ds[iD:iD + 4 * kd] = (-GAMMA * (np.outer(th_d, (z2x * a1dx, z2x * a1dy, z2y * a1dx, z2y * a1dy))
                                        + DELTA["D"] * wd)).ravel()
        ds[iC:iC + 4 * kc] = (-GAMMA * (np.outer(th_c, (z2x * a1x, z2x * a1y, z2y * a1x, z2y * a1y))
                                        + DELTA["C"] * wc)).ravel()
        ds[iG:iG + 2 * kg] = (-GAMMA * (np.outer(th_g, (z2x, z2y)) + DELTA["G"] * wg)).ravel()
        return ds

    def grow_all(t: float) -> None:
        net_d.grow(s[0:2].copy(), s[iD:iC].reshape(n_max, 4), t)
        net_c.grow(s[0:4].copy(), s[iC:iG].reshape(n_max, 4), t)
        net_g.grow(s[0:2].copy(), s[iG:].reshape(n_max, 2), t)

    n = int(round(t_final / h))
    states = np.empty((n + 1, 4))
    nodes = np.empty((n + 1, 3))
    grow_all(0.0)
    states[0] = s[0:4]
    nodes[0] = (net_d.k, net_c.k, net_g.k)
    h2, h6 = 0.5 * h, h / 6.0
    for i in range(n):
        t = i * h
        k1 = rhs(t, s)
        k2 = rhs(t + h2, s + h2 * k1)
        k3 = rhs(t + h2, s + h2 * k2)
        k4 = rhs(t + h, s + h * k3)
        s = s + h6 * (k1 + 2.0 * (k2 + k3) + k4)
        if not math.isfinite(s.sum()):
            raise FloatingPointError(f"monolithic loop: non-finite state at t = {(i + 1) * h:.4f} s")
        grow_all((i + 1) * h)
        states[i + 1] = s[0:4]
        nodes[i + 1] = (net_d.k, net_c.k, net_g.k)
    q1, q2 = states[:, 0], states[:, 1]
    pos = np.stack([L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L1 * np.sin(q1) + L2 * np.sin(q1 + q2)], axis=1)
    weights = {"D": s[iD:iC].reshape(n_max, 4) + net_d.offsets, "C": s[iC:iG].reshape(n_max, 4) + net_c.offsets,
               "G": s[iG:].reshape(n_max, 2) + net_g.offsets}
    return {"t": np.arange(n + 1) * h, "q": states[:, 0:2], "qdot": states[:, 2:4], "x": pos, "nodes": nodes,
            "weights": weights, "state": s, "centres": {k: v.centres[:v.k].copy() for k, v in nets.items()}}


RECORD = ["arm.q", "arm.qdot", "arm.x", "est_D.nodes", "est_C.nodes", "est_G.nodes"]


def engine_trajectory(res: Any, diagram: Any) -> dict[str, Any]:
    """The engine's recorded signals and final effective weights, in :func:`monolithic`'s layout."""
    from blocks.backend import NUMPY
    from blocks.context import layout_of
    lay = layout_of(diagram)
    weights = {}
    for key in "DCG":
        path = f"est_{key}"
        xs, zs = lay.x_slots[path], lay.z_slots[path]
        net = diagram.flat.leaves[path].layout              # how the block stores centres and offsets in z
        weights[key] = net.weights(NUMPY, res.context.x[xs.start:xs.stop], res.context.z[zs.start:zs.stop])
    nodes = np.stack([res["est_D.nodes"], res["est_C.nodes"], res["est_G.nodes"]], axis=1)
    return {"t": res.t, "q": res["arm.q"], "qdot": res["arm.qdot"], "x": res["arm.x"], "nodes": nodes,
            "weights": weights}


def compare(eng: dict[str, Any], mono: dict[str, Any], upto: float | None = None) -> dict[str, Any]:
    """Largest differences engine - monolithic: positions [m], joint angles/rates, node counts, weights."""
    n = len(mono["t"]) if upto is None else int(round(upto / (mono["t"][1] - mono["t"][0]))) + 1
    if len(eng["t"]) != len(mono["t"]) or np.abs(eng["t"] - mono["t"]).max() > 1e-9:
        raise AssertionError("engine and monolithic sample times differ")
    out = {"x_m": float(np.abs(eng["x"][:n] - mono["x"][:n]).max()),
           "q_rad": float(np.abs(eng["q"][:n] - mono["q"][:n]).max()),
           "qdot_rad_s": float(np.abs(eng["qdot"][:n] - mono["qdot"][:n]).max()),
           "nodes_equal": bool(np.array_equal(eng["nodes"][:n], mono["nodes"][:n]))}
    if upto is None:
        out["weights"] = float(max(np.abs(eng["weights"][k] - mono["weights"][k]).max() for k in "DCG"))
    return out


def _best_of(fns: list, repeat: int) -> list[tuple[float, float, Any]]:
    """``(best wall time, best CPU time of this process, last value)`` of each function.

    The functions run interleaved, ``repeat`` rounds of one call each, so that a
    change of the machine's load affects all of them alike (the machine is shared).
    """
    best = [[math.inf, math.inf, None] for _ in fns]
    for _ in range(repeat):
        for b, fn in zip(best, fns):
            w0, c0 = time.perf_counter(), time.process_time()
            b[2] = fn()
            b[0] = min(b[0], time.perf_counter() - w0)
            b[1] = min(b[1], time.process_time() - c0)
    return [tuple(b) for b in best]


def _callgrind_child(t_final: float) -> None:
    """Under callgrind: regions ``fused`` (one fused run, compiled before) and ``hand_c`` (the C loop)."""
    import blocks
    from bfnn_blocks import paper_diagram
    from hand_c import hand_c
    from instructions import region
    d = paper_diagram()
    blocks.simulate(d, t_final, solver="rk4", dt=H, record=RECORD, fused=True)
    this = sys.modules[__name__]
    hand_c(t_final, H, this)
    with region("fused"):
        blocks.simulate(d, t_final, solver="rk4", dt=H, record=RECORD, fused=True)
    with region("hand_c"):
        hand_c(t_final, H, this)


def instructions_fused_and_hand_c(t_final: float) -> dict | None:
    """Instructions (callgrind) of one fused run and of the hand-written C loop, or None without valgrind."""
    import instructions
    if not instructions.available():
        return None
    c = instructions.count(__file__, ["--callgrind-child", str(t_final)])
    return {"fused": c["fused"], "hand_c": c["hand_c"], "ratio": c["fused"] / c["hand_c"]}


def main(repeat: int = 3, t_final: float = T_FINAL, count_instructions: bool = True) -> dict:
    """Time the scenario three ways, check the trajectories agree, print and return the figures."""
    import blocks
    from bfnn_blocks import paper_diagram

    load0 = os.getloadavg()
    d = paper_diagram()
    run = lambda **kw: blocks.simulate(d, t_final, solver="rk4", dt=H, record=RECORD, **kw)  # noqa: E731
    w0 = time.perf_counter()
    first = run(fused=True)
    t_first = time.perf_counter() - w0
    (t_mono, c_mono, mono), (t_eng, c_eng, res) = _best_of([lambda: monolithic(t_final), run], repeat)
    loops: list[float] = []

    def fused_run():
        r = run(fused=True)
        loops.append(r.stats["run_s"])
        return r

    from hand_c import hand_c
    this = sys.modules[__name__]
    hand_c(t_final, H, this)  # compiled once, before the timing
    (t_fused, c_fused, fres), (t_hand, c_hand, hand) = _best_of([fused_run, lambda: hand_c(t_final, H, this)],
                                                               max(repeat, 5))
    load1 = os.getloadavg()

    eng = engine_trajectory(res, d)
    diff = compare(eng, mono)
    diff_fused = compare(engine_trajectory(fres, d), mono)
    diff_hand = compare({**hand, "weights": mono["weights"]}, mono)
    figures: dict[str, Any] = {
        "t_final_s": t_final, "steps": int(round(t_final / H)), "repeat": repeat,
        "loadavg_before": list(load0), "loadavg_after": list(load1), "cpus": os.cpu_count(),
        "monolithic_s": t_mono, "monolithic_cpu_s": c_mono,
        "engine_s": t_eng, "engine_cpu_s": c_eng,
        "engine_over_monolithic": t_eng / t_mono, "engine_over_monolithic_cpu": c_eng / c_mono,
        "fused_s": t_fused, "fused_cpu_s": c_fused, "fused_run_only_s": min(loops),
        "fused_over_monolithic": t_fused / t_mono,
        "hand_c_s": t_hand, "hand_c_cpu_s": c_hand, "fused_over_hand_c": t_fused / t_hand,
        "hand_c_vs_monolithic": {k: v for k, v in diff_hand.items() if k != "weights"},
        "fused_first_call_s": t_first, "fused_compile_s": first.stats["compile_s"],
        "fused_first_call_cached_on_disk": first.stats["cached"],
        "engine_vs_monolithic": diff, "fused_vs_monolithic": diff_fused,
        "nodes_final": dict(zip("DCG", mono["nodes"][-1].astype(int).tolist())),
        "target_engine_ratio": 1.2, "target_fused_over_hand_c": 1.25,
    }
    if not (diff["x_m"] <= 1e-9 and diff["nodes_equal"]):
        # a discontinuous sgn can amplify rounding differences: check the start and the smooth variant
        figures["engine_vs_monolithic_first_2s"] = compare(eng, mono, upto=min(2.0, t_final))
        d_tanh = paper_diagram(sign="tanh")
        r_tanh = blocks.simulate(d_tanh, t_final, solver="rk4", dt=H, record=RECORD)
        figures["engine_vs_monolithic_tanh"] = compare(engine_trajectory(r_tanh, d_tanh),
                                                       monolithic(t_final, sign="tanh"))
    figures["engine_ratio_met"] = figures["engine_over_monolithic_cpu"] <= 1.2
    figures["fused_target_met"] = c_fused <= 1.25 * c_hand
    ir = instructions_fused_and_hand_c(t_final) if count_instructions else None
    figures["instructions"] = ir

    def yes(ok: bool) -> str:
        return "met" if ok else "NOT met"

    print(f"paper_scenario: Section IV, {t_final:g} s, RK4 h = 1 ms, BFNN mode, sgn, growth every step "
          f"(final nodes D/C/G = {'/'.join(str(v) for v in figures['nodes_final'].values())})")
    print(f"  machine: {os.cpu_count()} CPUs, load average {load0[0]:.2f} before, {load1[0]:.2f} after; "
          f"best of {repeat} interleaved (fused: {max(repeat, 5)}), wall [CPU of this process]")
    print(f"  monolithic numpy/Python : {t_mono * 1e3:9.1f} ms [{c_mono * 1e3:9.1f}]   (baseline)")
    print(f"  interpreted engine      : {t_eng * 1e3:9.1f} ms [{c_eng * 1e3:9.1f}]   ratio {t_eng / t_mono:5.2f} x "
          f"[{c_eng / c_mono:5.2f}]   target <= 1.2 x (CPU): {yes(figures['engine_ratio_met'])}")
    print(f"  fused compiled path     : {t_fused * 1e3:9.2f} ms [{c_fused * 1e3:9.2f}]   ratio "
          f"{t_fused / t_mono:7.4f} x   (loop only {min(loops) * 1e3:.2f} ms)")
    print(f"  hand-written C loop     : {t_hand * 1e3:9.2f} ms [{c_hand * 1e3:9.2f}]   (benchmarks/c/paper_loop.c, "
          f"active nodes only, cc -O2: the compiled limit); x vs monolithic {diff_hand['x_m']:.1e} m, node counts "
          f"{'equal' if diff_hand['nodes_equal'] else 'DIFFER'}")
    print(f"    fused / hand C        : {t_fused / t_hand:.2f} x wall, {c_fused / c_hand:.2f} x CPU   target <= 1.25 x "
          f"(CPU): {yes(figures['fused_target_met'])}")
    if ir:
        print(f"    instructions          : fused {ir['fused'] / 1e6:.1f} M, hand C {ir['hand_c'] / 1e6:.1f} M: "
              f"{ir['ratio']:.2f} x (callgrind, one run each)")
    print(f"    one-time compile      : {first.stats['compile_s']:9.2f} s    (first call {t_first:.2f} s, "
          f"library already on disk: {first.stats['cached']})")
    print(f"  max |engine - monolithic| over {t_final:g} s: x {diff['x_m']:.2e} m, q {diff['q_rad']:.2e} rad, "
          f"qdot {diff['qdot_rad_s']:.2e} rad/s, weights {diff['weights']:.2e}, node counts "
          f"{'equal' if diff['nodes_equal'] else 'DIFFER'}")
    print(f"  max |fused - monolithic|  over {t_final:g} s: x {diff_fused['x_m']:.2e} m, weights "
          f"{diff_fused['weights']:.2e}, node counts {'equal' if diff_fused['nodes_equal'] else 'DIFFER'}")
    for key, label in (("engine_vs_monolithic_first_2s", "first 2 s, sgn"), ("engine_vs_monolithic_tanh",
                                                                               f"{t_final:g} s, tanh")):
        if key in figures:
            v = figures[key]
            print(f"  max |engine - monolithic| {label}: x {v['x_m']:.2e} m, nodes "
                  f"{'equal' if v['nodes_equal'] else 'DIFFER'}")
    return figures


def targets(figures: dict) -> list:
    """The paper-loop targets: the fused run (<= 1.25 x the hand-written C loop of the same run, 20 s
    simulated), its cold compile (<= 3 s: the first fused call in this run, fusion, C generation, compiler
    and one run, against the monolithic numpy/Python loop of the same run) and the interpreted run (<= 1.2 x
    that monolithic loop, CPU time)."""
    import targets as T
    base = dict(baseline=figures["monolithic_s"], baseline_label=f"monolithic loop, {figures['t_final_s']:g} s")
    agree = (f"x vs monolithic {figures['fused_vs_monolithic']['x_m']:.1e} m, node counts "
             f"{'equal' if figures['fused_vs_monolithic']['nodes_equal'] else 'DIFFER'}")
    cached = "; the library was already on disk" if figures["fused_first_call_cached_on_disk"] else ""
    rows = [T.Target(T.COLD_COMPILE_PAPER, figures["fused_first_call_s"], 3.0, "s",
                     note=f"first fused call; compiler {figures['fused_compile_s']:.2f} s of it{cached}", **base)]
    if figures["t_final_s"] == T_FINAL:
        # the limits are multiples of the baseline measured in this run
        ir = figures.get("instructions")
        counted = f"; instructions {ir['ratio']:.2f} x (callgrind)" if ir else ""
        rows.append(T.Target(T.PAPER_FUSED, figures["fused_cpu_s"] * 1e3, 1.25 * figures["hand_c_cpu_s"] * 1e3, "ms",
                             baseline=figures["hand_c_cpu_s"] * 1e3, baseline_label="the same loop written by hand in C",
                             note=f"CPU; limit 1.25 x the baseline{counted}; {agree}"))
        eng = figures["engine_vs_monolithic"]
        rows.append(T.Target(T.PAPER_INTERPRETED, figures["engine_cpu_s"], 1.2 * figures["monolithic_cpu_s"], "s",
                             baseline=figures["monolithic_cpu_s"], baseline_label="monolithic numpy/Python loop",
                             note=f"CPU; limit 1.2 x the baseline; x vs monolithic {eng['x_m']:.1e} m, node counts "
                                  f"{'equal' if eng['nodes_equal'] else 'DIFFER'}"))
    return rows


if __name__ == "__main__":
    if sys.argv[1:2] == ["--callgrind-child"]:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        _callgrind_child(float(sys.argv[2]))
    elif sys.argv[1:2] == ["--callgrind"]:
        print(instructions_fused_and_hand_c(float(sys.argv[2]) if len(sys.argv) > 2 else T_FINAL))
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 3, float(sys.argv[2]) if len(sys.argv) > 2 else T_FINAL)
