"""
Cart-pole balanced by LQR
=========================

Cart-pole balanced by LQR designed on the exact linearization of the nonlinear block (blocks.linearize).

Run: python examples/cartpole_lqr.py [OUT_DIR]   (writes OUT_DIR/cartpole_lqr.png; default out/gallery)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import blocks
from blocks import library as L

M, m, l, g = 1.0, 0.3, 0.5, 9.81        # cart [kg], pole tip mass [kg], pole length [m], gravity [m/s^2]
Q, R = np.diag([1.0, 10.0, 1.0, 1.0]), np.array([[0.1]])
X0 = [0.0, 0.3, 0.0, 0.0]               # x [m], theta from upright [rad], their rates


class CartPole(blocks.Block):
    """Cart on a rail with a pole pivoted on it; input: force F [N]; output: the state [x, th, xdot, thdot]."""

    def __init__(self, x0=X0, *, name="cartpole"):
        super().__init__(name)
        self.declare_input("F", ())
        self.declare_state(4, initial=x0)
        self.declare_output("x", 4, lambda ctx: ctx.x, feedthrough=())

    def derivatives(self, ctx):
        xp, x, F = ctx.xp, ctx.x, ctx.u["F"]
        th, v, w = x[1], x[2], x[3]
        s, c = xp.sin(th), xp.cos(th)
        a = (F - m * g * s * c + m * l * w * w * s) / (M + m * s * s)
        return xp.stack([v, w, a, (g * s - a * c) / l])


def design():
    b = blocks.DiagramBuilder("design")
    b.add(CartPole(x0=[0, 0, 0, 0]))
    b.export_input("cartpole.F", "F"); b.export_output("cartpole.x", "x")
    return L.LQR(b.build(), Q, R, name="lqr")   # linearized exactly at the upright equilibrium


def simulate(t_final=6.0):
    lqr = design()
    b = blocks.DiagramBuilder()
    b.add(CartPole()); b.add(lqr)
    b.connect("cartpole.x", "lqr.x"); b.connect("lqr.u", "cartpole.F")   # (1,) to a scalar: a ShapeCast
    return blocks.simulate(b.build(), t_final, solver="rk45", rtol=1e-10, atol=1e-12, record_dt=0.01), lqr


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res, lqr = simulate()
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(res.t, res["cartpole.x"][:, 0], label="cart x [m]")
    ax[0].plot(res.t, res["cartpole.x"][:, 1], label="pole angle [rad]")
    ax[0].set_ylabel("state"); ax[0].legend(); ax[0].grid(alpha=0.3)
    ax[1].plot(res.t, res["lqr.u"][:, 0], color="C3"); ax[1].set_ylabel("force [N]"); ax[1].grid(alpha=0.3)
    ax[1].set_xlabel("t [s]")
    fig.suptitle(f"cart-pole from 0.3 rad, LQR on blocks.linearize: K = {np.round(lqr.K, 2).tolist()[0]}")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "cartpole_lqr.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
