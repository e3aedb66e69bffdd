"""
DC motor with a discrete PI
===========================

A DC motor speed loop closed by a discrete PI controller sampled at 10 ms (Simulink's sampled-data loop).

Run: python examples/dc_motor_discrete_pi.py [OUT_DIR]   (writes OUT_DIR/dc_motor_discrete_pi.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct

import blocks
from blocks import library as L

J, B, KT, R, IND = 0.01, 0.1, 0.01, 1.0, 0.5     # inertia, friction, torque/back-emf constant, resistance, inductance
MOTOR = ct.tf([KT], [J * IND, J * R + B * IND, B * R + KT * KT])   # speed [rad/s] per volt
TS, KP, KI = 0.01, 100.0, 200.0


def build():
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, final=1.0, name="ref"))
    b.add(L.DiscretePID(KP, KI, period=TS, method="forward_euler", name="pi"))
    b.add(L.TransferFunction(MOTOR, name="motor"))
    b.connect("ref.y", "pi.r"); b.connect("motor.y", "pi.y"); b.connect("pi.u", "motor.u")
    return b.build()


def simulate(t_final=2.0):
    return blocks.simulate(build(), t_final, dt=TS / 10)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(res.t, res["motor.y"][:, 0], label="motor speed")
    ax[0].axhline(1.0, color="0.6", lw=0.8, ls="--", label="reference")
    ax[0].set_ylabel("speed [rad/s]"); ax[0].legend(); ax[0].grid(alpha=0.3)
    ax[1].step(res.t, res["pi.u"], where="post", color="C3"); ax[1].set_ylabel("voltage [V] (held)")
    ax[1].set_xlabel("t [s]"); ax[1].grid(alpha=0.3)
    fig.suptitle(f"DC motor speed loop, discrete PI (Kp = {KP:g}, Ki = {KI:g}) at {TS * 1000:g} ms")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "dc_motor_discrete_pi.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
