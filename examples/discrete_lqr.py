"""
Discrete LQR of a sampled double integrator
===========================================

A mass on a frictionless rail (a double integrator) under a state-feedback gain designed by ``DiscreteLQR``
on its zero-order-hold discretisation at 0.2 s: the continuous plant, a sampler of its state, the gain, and
the held force (Simulink's Zero-Order Hold and a Discrete LQR design).

Run: python examples/discrete_lqr.py [OUT_DIR]   (writes OUT_DIR/discrete_lqr.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct
import numpy as np

import blocks
from blocks import library as L

MASS, TS = 2.0, 0.2                                        # [kg], sample period [s]
PLANT = ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / MASS]], np.eye(2), np.zeros((2, 1)))
Q, R = np.diag([10.0, 1.0]), [[0.1]]
X0 = [1.0, 0.0]                                            # 1 m off, at rest


def build():
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace(PLANT, x0=X0, name="rail"))
    b.add(L.ZeroOrderHold(TS, shape=2, name="sampler"))
    b.add(L.DiscreteLQR(ct.c2d(PLANT, TS, "zoh"), Q, R, name="lqr"))
    b.connect("rail.y", "sampler.u"); b.connect("sampler.y", "lqr.x"); b.connect("lqr.u", "rail.u")
    return b.build()


def simulate(t_final=6.0):
    # RK4 is exact here: between samples the force is constant and the position a quadratic in t
    return blocks.simulate(build(), t_final, solver="rk4", dt=TS / 4, record=["rail.y", "lqr.u"], record_dt=TS / 4)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(res.t, res["rail.y"][:, 0], label="position [m]")
    ax[0].plot(res.t, res["rail.y"][:, 1], label="velocity [m/s]")
    ax[0].legend(); ax[0].grid(alpha=0.3)
    ax[1].step(res.t, res["lqr.u"][:, 0], where="post", color="C3"); ax[1].set_ylabel("force [N] (held)")
    ax[1].set_xlabel("t [s]"); ax[1].grid(alpha=0.3)
    fig.suptitle(f"Discrete LQR at {TS:g} s of a {MASS:g} kg double integrator")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "discrete_lqr.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
