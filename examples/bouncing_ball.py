"""
Bouncing ball
=============

A bouncing ball: a falling mass whose velocity is reversed (times e) by a located zero-crossing event.

Run: python examples/bouncing_ball.py [OUT_DIR]   (writes OUT_DIR/bouncing_ball.png; default out/gallery)
"""

from __future__ import annotations

import sys
from pathlib import Path

import blocks

G, E, H0 = 9.81, 0.8, 1.0                 # gravity [m/s^2], restitution, drop height [m]


class Ball(blocks.Block):
    """Height and velocity [m, m/s]; an event at h = 0 (falling) sets v <- -e v."""

    def __init__(self, *, name="ball"):
        super().__init__(name)
        self.declare_state(2, initial=[H0, 0.0])
        self.declare_parameter("e", E, check=blocks.positive)
        self.declare_output("h", (), lambda ctx: ctx.x[0], feedthrough=())
        self.declare_event("bounce", lambda ctx: ctx.x[0], direction=-1,
                           reset=lambda ctx: (ctx.xp.stack([0.0, -ctx.p["e"] * ctx.x[1]]), None))

    def derivatives(self, ctx):
        return ctx.xp.stack([ctx.x[1], -G])


def simulate(t_final=3.5):
    b = blocks.DiagramBuilder()
    b.add(Ball())
    return blocks.simulate(b.build(), t_final, solver="rk45", rtol=1e-10, atol=1e-12, record_dt=0.005)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(res.t, res["ball.h"])
    for ev in res.events:
        ax.axvline(ev.time, color="0.8", lw=0.7, zorder=0)
    ax.set_xlabel("t [s]"); ax.set_ylabel("height [m]"); ax.grid(alpha=0.3)
    ax.set_title(f"bouncing ball, e = {E}: {len(res.events)} bounces located")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "bouncing_ball.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
