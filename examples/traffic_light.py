"""
A traffic light as a counter and logic
======================================

A state machine built from Simulink's logic blocks: a limited counter ticks every second through a 60 s
cycle; comparisons with constants give the phase (green 0-29 s, yellow 30-34 s, red 35-59 s); a logical
operator raises a pedestrian "walk" signal while the button (a pulse, sampled each second) is pressed during
red, and a multiport switch routes the lamp level of the phase.

Run: python examples/traffic_light.py [OUT_DIR]   (writes OUT_DIR/traffic_light.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import blocks
from blocks import library as L

TICK, CYCLE = 1.0, 60            # one count per second, a 60 s cycle
GREEN_END, YELLOW_END = 30, 35   # green for counts 0..29, yellow 30..34, red 35..59
BRIGHTNESS = (1.0, 0.6, 0.3)     # lamp level of green, yellow, red
REQUEST = dict(amplitude=1.0, period=45.0, duty=0.1, delay=10.0)   # a button pressed every 45 s, 4.5 s long


def build():
    b = blocks.DiagramBuilder()
    b.add(L.Counter(TICK, limit=CYCLE - 1, name="count"))
    b.add(L.CompareToConstant(">=", GREEN_END, name="past_green"))
    b.add(L.CompareToConstant(">=", YELLOW_END, name="past_yellow"))
    b.add(L.Sum("+++", name="phase"))                     # 1 + past_green + past_yellow: 1 green, 2 yellow, 3 red
    b.add(L.Constant(1.0, name="one"))
    b.add(L.Pulse(**REQUEST, name="button"))
    b.add(L.ZeroOrderHold(TICK, name="sampled"))
    b.add(L.LogicalOperator("AND", name="walk"))
    for k, level in enumerate(BRIGHTNESS, start=1):
        b.add(L.Constant(level, name=f"level{k}"))
    b.add(L.MultiportSwitch(3, name="lamp"))
    for a, c in (("count.y", "past_green.u"), ("count.y", "past_yellow.u"), ("one.y", "phase.u0"),
                 ("past_green.y", "phase.u1"), ("past_yellow.y", "phase.u2"), ("button.y", "sampled.u"),
                 ("sampled.y", "walk.u0"), ("past_yellow.y", "walk.u1"), ("phase.y", "lamp.c"),
                 ("level1.y", "lamp.u1"), ("level2.y", "lamp.u2"), ("level3.y", "lamp.u3")):
        b.connect(a, c)
    return b.build()


def simulate(t_final=150.0):
    return blocks.simulate(build(), t_final, dt=TICK / 2, record=["count.y", "phase.y", "walk.y", "lamp.y"],
                           record_dt=TICK)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    ax[0].step(res.t, res["count.y"], where="post"); ax[0].set_ylabel("counter")
    ax[1].step(res.t, res["phase.y"], where="post", color="C2"); ax[1].set_yticks([1, 2, 3], ["green", "yellow", "red"])
    ax[2].step(res.t, res["lamp.y"], where="post", label="lamp level")
    ax[2].step(res.t, res["walk.y"], where="post", color="C3", label="walk")
    ax[2].set_xlabel("t [s]"); ax[2].legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("A traffic light from a counter, comparisons, logic and a multiport switch")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "traffic_light.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])

