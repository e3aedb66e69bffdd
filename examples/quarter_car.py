"""
Quarter-car over a bump
=======================

A quarter-car suspension over a bump, with a measured (lookup-table) damper curve.

Run: python examples/quarter_car.py [OUT_DIR]   (writes OUT_DIR/quarter_car.png; default out/gallery)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import blocks
from blocks import library as L

MS, MU, KS, KT = 300.0, 40.0, 2.0e4, 2.0e5          # sprung, unsprung mass [kg]; spring, tyre [N/m]
V_TAB = np.array([-1.0, -0.3, -0.1, 0.0, 0.1, 0.3, 1.0])          # damper speed [m/s] (extension > 0)
F_TAB = np.array([-900.0, -450.0, -200.0, 0.0, 400.0, 1000.0, 2200.0])   # damper force [N]
T_ROAD = np.array([0.0, 0.5, 0.6, 0.7, 0.8, 3.0])
Z_ROAD = np.array([0.0, 0.0, 0.05, 0.05, 0.0, 0.0])  # a 5 cm bump [m]


class QuarterCar(blocks.Block):
    """States [zs, vs, zu, vu]; inputs road height zr [m] and damper force fd [N]; outputs the heights and
    the damper extension speed vs - vu [m/s]."""

    def __init__(self, *, name="car"):
        super().__init__(name)
        self.declare_input("zr", ())
        self.declare_input("fd", ())
        self.declare_state(4, initial=0.0)
        self.declare_output("z", 2, lambda ctx: ctx.xp.stack([ctx.x[0], ctx.x[2]]), feedthrough=())
        self.declare_output("dv", (), lambda ctx: ctx.x[1] - ctx.x[3], feedthrough=())

    def derivatives(self, ctx):
        zs, vs, zu, vu = (ctx.x[i] for i in range(4))
        fs, fd = KS * (zs - zu), ctx.u["fd"]
        return ctx.xp.stack([vs, (-fs - fd) / MS, vu, (fs + fd - KT * (zu - ctx.u["zr"])) / MU])


def build():
    b = blocks.DiagramBuilder()
    b.add(L.FromData(T_ROAD, Z_ROAD, name="road"))
    b.add(QuarterCar())
    b.add(L.LookupTable1D(V_TAB, F_TAB, extrapolation="extrapolate", name="damper"))
    b.connect("road.y", "car.zr"); b.connect("car.dv", "damper.u"); b.connect("damper.y", "car.fd")
    return b.build()


def simulate(t_final=3.0):
    return blocks.simulate(build(), t_final, solver="rk4", dt=2e-4, record_dt=2e-3)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
    ax[0].plot(res.t, res["road.y"], "k:", label="road")
    ax[0].plot(res.t, res["car.z"][:, 0], label="body")
    ax[0].plot(res.t, res["car.z"][:, 1], label="wheel")
    ax[0].set_xlabel("t [s]"); ax[0].set_ylabel("height [m]"); ax[0].legend(); ax[0].grid(alpha=0.3)
    ax[1].plot(V_TAB, F_TAB, "o-", color="C3"); ax[1].set_xlabel("damper speed [m/s]")
    ax[1].set_ylabel("force [N]"); ax[1].set_title("damper table (extension > 0)"); ax[1].grid(alpha=0.3)
    ax[0].set_title("5 cm bump at 0.6 s"); fig.tight_layout()
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "quarter_car.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
