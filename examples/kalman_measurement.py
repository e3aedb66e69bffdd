"""
Kalman-filtered measurement
===========================

A noisy position measurement of a randomly accelerated mass, filtered by a steady-state Kalman filter.

Run: python examples/kalman_measurement.py [OUT_DIR]   (writes OUT_DIR/kalman_measurement.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import control as ct
import numpy as np

import blocks
from blocks import library as L

TS, QN, RN = 0.05, 4.0, 0.01                 # sample period [s]; acceleration and sensor noise variances
A = np.array([[1.0, TS], [0.0, 1.0]])        # position, velocity
G = np.array([[0.5 * TS * TS], [TS]])
C = np.array([[1.0, 0.0]])


def build():
    b = blocks.DiagramBuilder()
    b.add(L.WhiteNoise(np.sqrt(QN), period=TS, seed=1, name="accel"))
    b.add(L.WhiteNoise(np.sqrt(RN), period=TS, seed=2, name="sensor"))
    b.add(L.DiscreteStateSpace(A, G, np.eye(2), np.zeros((2, 1)), TS, name="mass"))
    b.add(L.Gain(C, name="pos")); b.add(L.Sum("++", name="meas"))
    b.add(L.KalmanFilter(ct.ss(A, np.zeros((2, 1)), C, 0, TS), G, [[QN]], [[RN]], name="kf"))
    b.add(L.Constant(0.0, name="no_input"))
    b.connect("accel.y", "mass.u"); b.connect("mass.y", "pos.u"); b.connect("pos.y", "meas.u0")
    b.connect("sensor.y", "meas.u1"); b.connect("meas.y", "kf.y"); b.connect("no_input.y", "kf.u")
    return b.build()


def simulate(t_final=500.0):
    return blocks.simulate(build(), t_final, dt=TS, fused=True, record=["mass.y", "meas.y", "kf.x_hat"])


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    k = res.t <= 10.0
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(res.t[k], res["meas.y"][k], ".", ms=3, color="0.6", label="measured position")
    ax[0].plot(res.t[k], res["mass.y"][k, 0], label="true position")
    ax[0].plot(res.t[k], res["kf.x_hat"][k, 0], "--", label="Kalman estimate")
    ax[0].set_ylabel("position [m]"); ax[0].legend(fontsize="small"); ax[0].grid(alpha=0.3)
    ax[1].plot(res.t[k], res["mass.y"][k, 1], label="true velocity")
    ax[1].plot(res.t[k], res["kf.x_hat"][k, 1], "--", label="Kalman estimate")
    ax[1].set_ylabel("velocity [m/s]"); ax[1].set_xlabel("t [s]"); ax[1].legend(fontsize="small")
    ax[1].grid(alpha=0.3)
    ax[0].set_title(f"steady-state Kalman filter at {TS * 1000:g} ms: sensor noise std {RN ** 0.5:g} m, "
                    f"acceleration noise std {QN ** 0.5:g} m/s^2", fontsize="medium")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "kalman_measurement.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
