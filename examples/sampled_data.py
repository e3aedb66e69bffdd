"""
Sampled-data and multirate loops
================================

Sampled-data and multirate loops: a discrete PI around a continuous plant, and a two-rate loop.

``r -> (r - y) -> ZeroOrderHold(Ts) -> PI (control.c2d(..., "tustin"), D != 0) -> plant 1/((s+1)(s+2))``.
At a hit the blocks run in data-flow order, so the controller applies u_k = C x_k + D e_k with the
error sampled at t_k: the plant output at the samples equals python-control's discrete closed loop
``feedback(series(C, c2d(P, Ts)), 1)``. With a UnitDelay before the controller (a one-sample delay
on purpose) the loop is the other one a Drake-style update order gives. The second panel adds a
measurement filter at Ts / 5 (the controller reads it at its own hits: fast to slow).

Run: python examples/sampled_data.py [OUT_DIR]   (default docs/figures; writes sampled_data.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import blocks  # noqa: E402
from blocks import library as L  # noqa: E402

TS = 0.1
PLANT = ct.tf([1.0], [1.0, 3.0, 2.0])
PI = ct.c2d(ct.tf([2.0, 1.0], [1.0, 0.0]), TS, "tustin")
FILTER = ct.c2d(ct.tf([1.0], [0.2, 1.0]), TS / 5, "tustin")


def loop(delay: bool = False, filtered: bool = False) -> blocks.Diagram:
    """The PI loop; ``delay`` puts a UnitDelay after the hold, ``filtered`` a 5x faster filter on y."""
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.ZeroOrderHold(TS, shape=(1,), name="zoh"))
    b.add(L.TransferFunction(PI, name="ctrl"))
    b.add(L.TransferFunction(PLANT, name="plant"))
    b.connect("r.y", "e.u0")
    b.connect("e.y", "zoh.u")
    if delay:
        b.add(L.UnitDelay(shape=(1,), name="delay"))
        b.connect("zoh.y", "delay.u")
        b.connect("delay.y", "ctrl.u")
    else:
        b.connect("zoh.y", "ctrl.u")
    b.connect("ctrl.y", "plant.u")
    if filtered:
        b.add(L.ZeroOrderHold(TS / 5, shape=(1,), name="adc"))
        b.add(L.TransferFunction(FILTER, name="filt"))
        b.connect("plant.y", "adc.u")
        b.connect("adc.y", "filt.u")
        b.connect("filt.y", "e.u1")
    else:
        b.connect("plant.y", "e.u1")
    return b.build()


def main(out: Path) -> None:
    t_final, n = 6.0, int(round(6.0 / TS))
    tk = np.arange(n + 1) * TS
    truth = ct.forced_response(ct.feedback(ct.series(ct.ss(PI), ct.c2d(ct.ss(PLANT), TS)), 1), tk,
                               np.ones(n + 1)).outputs
    runs = {}
    for key, kw in {"textbook": {}, "delayed": {"delay": True}, "two-rate": {"filtered": True}}.items():
        d = loop(**kw)
        runs[key] = (blocks.simulate(d, t_final, solver="rk4", dt=1e-3, record=["plant.y", "ctrl.y"]),
                     blocks.simulate(d, t_final, solver="rk4", dt=1e-3, record=["plant.y", "ctrl.y"], fused=True))
    res = runs["textbook"][0]
    idx = np.searchsorted(res.t, tk - 1e-9)
    err = np.max(np.abs(res["plant.y"][idx, 0] - truth))
    err_fused = np.max(np.abs(runs["textbook"][1]["plant.y"][idx, 0] - truth))
    print(f"plant output at the {n + 1} samples vs python-control's closed loop: interpreted {err:.1e}, "
          f"fused {err_fused:.1e}")

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for key, style in (("textbook", "C0-"), ("delayed", "C3--"), ("two-rate", "C2-.")):
        r = runs[key][0]
        ax1.plot(r.t, r["plant.y"][:, 0], style, lw=1.2, label={
            "textbook": "ZOH -> PI -> plant", "delayed": "ZOH -> UnitDelay -> PI -> plant",
            "two-rate": f"with a filter at {TS / 5:g} s"}[key])
        ax2.step(r.t, r["ctrl.y"][:, 0], style, where="post", lw=1.0)
    ax1.plot(tk, truth, "ko", ms=3, mfc="none", label="python-control feedback(C, c2d(P))")
    ax1.set_ylabel("plant output y")
    ax1.legend(fontsize=8, loc="lower right")
    ax2.set_ylabel("controller output u (held)")
    ax2.set_xlabel("t [s]")
    ax1.set_title(f"sampled-data PI at Ts = {TS:g} s (tustin, D = {float(np.asarray(ct.ss(PI).D).squeeze()):.3g})")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "sampled_data.png", dpi=110)
    print(f"wrote {out / 'sampled_data.png'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "docs" / "figures")
