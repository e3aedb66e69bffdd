"""
PID with anti-windup and dead time
==================================

PID with output limits and back-calculation anti-windup around a first-order lag with 1 s dead time.

Four blocks, four wires, no shape arguments. Run: python examples/pid_dead_time.py [OUT_DIR]
(writes OUT_DIR/pid_dead_time.png; default out/gallery)
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct

import blocks
from blocks import library as L

P, I, KB, LO, HI, DELAY = 0.8, 0.6, 1.0, -0.5, 1.1, 1.0
DT = 5e-3                                   # solver step and delay buffer period [s]


def build(anti_windup="back_calculation"):
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, final=1.0, name="r"))
    b.add(L.PID(P, I, lower=LO, upper=HI, anti_windup=anti_windup, tracking_gain=KB, name="pid"))
    b.add(L.TransportDelay(DELAY, period=DT, name="dead"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="lag"))
    b.connect("r.y", "pid.r"); b.connect("lag.y", "pid.y")
    b.connect("pid.u", "dead.u"); b.connect("dead.y", "lag.u")
    return b


def simulate(t_final=12.0, anti_windup="back_calculation"):
    return blocks.simulate(build(anti_windup).build(), t_final, dt=DT, record_dt=0.02)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for mode, style in (("back_calculation", "-"), ("none", "--")):
        res = simulate(anti_windup=mode)
        label = "back-calculation anti-windup" if mode == "back_calculation" else "no anti-windup"
        ax[0].plot(res.t, res["lag.y"][:, 0], style, label=label)
        ax[1].plot(res.t, res["pid.u"][:, 0], style, label=label)
    ax[0].axhline(1.0, color="0.6", lw=0.8, ls=":", label="set-point")
    ax[0].set_ylabel("plant output y"); ax[0].legend(fontsize="small"); ax[0].grid(alpha=0.3)
    for lim in (LO, HI):
        ax[1].axhline(lim, color="C3", lw=0.7, ls=":")
    ax[1].set_ylabel("control u (limited)"); ax[1].legend(fontsize="small"); ax[1].grid(alpha=0.3)
    ax[1].set_xlabel("t [s]")
    fig.suptitle(f"PI (P = {P:g}, I = {I:g}) with limits [{LO:g}, {HI:g}] around 1/(s+1) with {DELAY:g} s dead time")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "pid_dead_time.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
