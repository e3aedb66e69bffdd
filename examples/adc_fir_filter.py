"""
ADC and FIR filter
==================

A noisy sensor read by a 10-bit ADC every 5 ms (a sample and hold and a quantizer), smoothed by an 8-tap
moving-average FIR filter and differentiated by a discrete derivative: Simulink's Zero-Order Hold, Quantizer,
Discrete FIR Filter and Discrete Derivative blocks.

Run: python examples/adc_fir_filter.py [OUT_DIR]   (writes OUT_DIR/adc_fir_filter.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import blocks
from blocks import library as L

TS = 0.005                       # ADC period [s]
LSB = 2.0 / 2 ** 10              # 10 bits over [-1, 1]
TAPS = np.full(8, 1.0 / 8)       # moving average over 40 ms
F_SIGNAL, F_RIPPLE = 1.0, 60.0   # a 1 Hz signal and 60 Hz ripple [Hz]


def build():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(0.8, 2 * np.pi * F_SIGNAL, name="signal"))
    b.add(L.Sine(0.05, 2 * np.pi * F_RIPPLE, name="ripple"))
    b.add(L.Sum("++", name="sensor"))
    b.add(L.ZeroOrderHold(TS, name="adc"))
    b.add(L.Quantizer(LSB, name="bits"))
    b.add(L.DiscreteFIR(TAPS, name="fir"))
    b.add(L.DiscreteDerivative(1.0, period=TS, name="rate"))
    for a, c in (("signal.y", "sensor.u0"), ("ripple.y", "sensor.u1"), ("sensor.y", "adc.u"), ("adc.y", "bits.u"),
                 ("bits.y", "fir.u"), ("fir.y", "rate.u")):
        b.connect(a, c)
    return b.build()


def simulate(t_final=2.0):
    return blocks.simulate(build(), t_final, solver="rk4", dt=TS, record=["sensor.y", "bits.y", "fir.y", "rate.y"],
                           record_dt=TS)


def main(out="out/gallery"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = simulate()
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(res.t, res["sensor.y"], color="0.7", lw=0.8, label="sensor")
    ax[0].step(res.t, res["bits.y"], where="post", lw=0.8, label="ADC (10 bit)")
    ax[0].step(res.t, res["fir.y"], where="post", label="FIR (8-tap mean)")
    ax[0].set_ylabel("signal"); ax[0].legend(); ax[0].grid(alpha=0.3)
    ax[1].step(res.t, res["rate.y"], where="post", color="C3")
    ax[1].set_ylabel("d/dt of the filtered signal [1/s]"); ax[1].set_xlabel("t [s]"); ax[1].grid(alpha=0.3)
    fig.suptitle(f"ADC at {TS * 1000:g} ms, FIR filter and discrete derivative")
    Path(out).mkdir(parents=True, exist_ok=True)
    fig.savefig(Path(out) / "adc_fir_filter.png", dpi=100, bbox_inches="tight")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:2])
