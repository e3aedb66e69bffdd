"""Diagrams of 10, 30 and 40 blocks for the layout tests of ``Diagram.plot`` (and the figures of the docs)."""

from __future__ import annotations

import blocks
from blocks import library as L


def ten_block_loop() -> blocks.Diagram:
    """A servo loop: reference, prefilter, error, gain, saturation, actuator lag, two integrators, sensor noise."""
    b = blocks.DiagramBuilder("servo")
    for blk in (L.Step(0.1, name="ref"), L.FirstOrderLowPass(0.2, name="prefilter"), L.Sum("+-", name="err"),
                L.Gain(3.0, name="ctrl"), L.Saturation(-1.0, 1.0, name="sat"),
                L.FirstOrderLowPass(0.05, name="actuator"), L.Integrator(name="vel"), L.Integrator(name="pos"),
                L.WhiteNoise(0.01, period=0.01, name="noise"), L.Sum("++", name="sensor")):
        b.add(blk)
    for a, c in (("ref.y", "prefilter.u"), ("prefilter.y", "err.u0"), ("err.y", "ctrl.u"), ("ctrl.y", "sat.u"),
                 ("sat.y", "actuator.u"), ("actuator.y", "vel.u"), ("vel.y", "pos.u"), ("pos.y", "sensor.u0"),
                 ("noise.y", "sensor.u1"), ("sensor.y", "err.u1")):
        b.connect(a, c)
    return b.build()


def filter_bank(n: int = 30) -> blocks.Diagram:
    """``n`` blocks: one source into three filter chains (one with a loop), cross-coupled, summed, fed back."""
    b = blocks.DiagramBuilder(f"bank{n}")
    b.add(L.Sine(1.0, 2.0, name="src"))
    b.add(L.Sum("+-", name="e0"))
    b.add(L.Sum("+++", name="total"))
    b.add(L.Gain(0.5, name="fb"))
    b.connect("src.y", "e0.u0")
    per = [(n - 4) // 3 + (1 if k < (n - 4) % 3 else 0) for k in range(3)]
    last = []
    for c, m in enumerate(per):
        prev = "e0.y" if c == 0 else "src.y"
        for k in range(m):
            name = f"f{c}_{k}"
            b.add(L.Gain(0.9, name=name) if (c + k) % 4 == 1 else L.FirstOrderLowPass(0.1 + 0.05 * k, name=name))
            b.connect(prev, f"{name}.u")
            prev = f"{name}.y"
        last.append(prev)
    for i, p in enumerate(last):
        b.connect(p, f"total.u{i}")
    b.connect("total.y", "fb.u")
    b.connect("fb.y", "e0.u1")
    return b.build()
