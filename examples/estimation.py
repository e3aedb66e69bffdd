"""
Parameter estimation and response optimization
===============================================

Left: m, k, c of a mass-spring-damper estimated from 201 noisy samples of its position
(``blocks.estimate``: Levenberg-Marquardt on the exact residual Jacobian through the fused run), the
fitted response and its 95 % confidence band (``J Cov J^T`` from the local sensitivities of the
fit). Right: a PID around ``1/(s+1)^3`` tuned for the least ISE (``blocks.optimize``) with at most
5 % overshoot, rise by 3 s, settling by 8 s and ``|u| <= 10``; the response of the rk45 re-run inside
the envelope.

Run: python examples/estimation.py [OUT_DIR]   (default docs/figures; writes estimation.png)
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
from blocks import requirements as R  # noqa: E402


class MassSpringDamper(blocks.Block):
    """m x'' + c x' + k x = f, y = x [m]; m [kg], k [N/m], c [N s/m] positive."""

    def __init__(self, m=1.0, k=4.0, c=0.5, *, name=None):
        super().__init__(name)
        self.declare_input("f")
        self.declare_state(shape=(2,), initial=np.array([1.0, 0.0]))
        for n, v in (("m", m), ("k", k), ("c", c)):
            self.declare_parameter(n, v, check=blocks.positive)
        self.declare_output("y", (), self.calc_y, feedthrough=())

    def calc_y(self, ctx):
        return ctx.x[0]

    def derivatives(self, ctx):
        x, p = ctx.x, ctx.p
        return ctx.xp.stack([x[1], (ctx.u["f"] - p["k"] * x[0] - p["c"] * x[1]) / p["m"]])


def msd() -> blocks.Diagram:
    b = blocks.DiagramBuilder()
    b.add(MassSpringDamper(name="msd"))
    b.add(L.Sine(amplitude=1.0, frequency=0.3, name="f"))
    b.connect("f.y", "msd.f")
    return b.build()


def pid_loop() -> blocks.Diagram:
    b = blocks.DiagramBuilder()
    b.add(L.Step(step_time=0.0, name="r"))
    b.add(L.PID(P=1.0, I=0.5, D=0.2, N=20.0, name="pid"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), name="plant"))
    b.connect("r.y", "pid.r"), b.connect("plant.y", "pid.y"), b.connect("pid.u", "plant.u")
    return b.build()


def estimation():
    d = msd()
    t = np.linspace(0.0, 10.0, 201)
    truth = blocks.simulate(d, 10.0, dt=0.01, record=["msd.y"])["msd.y"][::5]
    y = truth + 0.01 * np.random.default_rng(0).standard_normal(t.size)
    est = blocks.estimate(d, {"msd.y": (t, y)}, {"msd.m": 2.0, "msd.k": 2.0, "msd.c": 1.0}, noise=0.01)
    # the confidence band of the fitted response: the local sensitivities at the estimate and the covariance
    ctx = blocks.Context.default(d)
    for k, v in est.params.items():
        ctx.set_parameter(k, v)
    s = blocks.sensitivity(d, list(est.params), t_final=10.0, record=["msd.y"], dt=0.01, context=ctx)
    S = s.dy_dp["msd.y"]
    band = 1.96 * np.sqrt(np.einsum("ti,ij,tj->t", S, est.covariance, S))
    return d, t, y, est, s, band


def tuning():
    d = pid_loop()
    env = R.StepResponse("plant.y", overshoot=5.0, rise_time=3.0, settling_time=8.0)
    des = blocks.optimize(d, {"pid.P": (1.0, 0.0, 20.0), "pid.I": (0.5, 0.0, 20.0), "pid.D": (0.2, 0.0, 5.0)},
                          R.ISE("plant.y", reference=1.0), [env, R.Bound("pid.u", -10.0, 10.0)],
                          t_final=12.0, dt=0.01)
    return d, env, des


def main(out_dir: str = "docs/figures") -> dict:
    d, t, y, est, s, band = estimation()
    _, env, des = tuning()
    start = blocks.simulate(pid_loop(), 12.0, dt=0.01, record=["plant.y"])
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col", gridspec_kw={"height_ratios": [2, 1]})
    ax, bx = axs[0], axs[1]
    fit = s.values["msd.y"].ravel()
    ax[0].plot(t, y, ".", ms=3, color="C0", label="data (noise sigma = 0.01 m)")
    ax[0].plot(s.times, fit, color="C1", lw=1.2, label="fit")
    txt = "\n".join(f"{k.split('.')[1]} = {est.values[k]:.4f} +- {est.std_errors[k]:.4f}" for k in est.params)
    ax[0].text(0.98, 0.97, txt + "\n(truth 1, 4, 0.5)", transform=ax[0].transAxes, ha="right", va="top",
               fontsize=8, family="monospace")
    ax[0].set(ylabel="x [m]", title="blocks.estimate: m, k, c of a mass-spring-damper")
    ax[0].legend(loc="lower right", fontsize=8)
    # the band is a few mm wide: shown around the fit, with the data's deviation from the fit
    bx[0].fill_between(s.times, -band, band, color="C1", alpha=0.4, label="95 % confidence band of the fit")
    bx[0].plot(t, y - fit[::5], ".", ms=3, color="C0", label="data - fit")
    bx[0].set(xlabel="t [s]", ylabel="[m]")
    bx[0].legend(loc="lower right", fontsize=8, ncol=2)
    tc = des.check.t
    lo, hi = env.envelope(tc)
    ax[1].fill_between(tc, np.where(np.isfinite(hi), hi, 1.3), 1.3, color="0.85", step="post")
    ax[1].fill_between(tc, -0.1, np.where(np.isfinite(lo), lo, -0.1), color="0.85", step="post",
                       label="step-response envelope")
    ax[1].plot(start.t, start["plant.y"].ravel(), "--", color="0.4", lw=1, label="initial gains")
    ax[1].plot(tc, des.check["plant.y"].ravel(), color="C2", label="tuned (rk45 re-run)")
    P, I, D = (float(np.ravel(des.params[k])[0]) for k in ("pid.P", "pid.I", "pid.D"))
    ax[1].set(ylabel="y", ylim=(-0.1, 1.3), title=f"blocks.optimize: PID P={P:.3f} I={I:.3f} D={D:.3f}, least ISE")
    ax[1].legend(loc="lower right", fontsize=8)
    bx[1].axhspan(10.0, 12.0, color="0.85")
    bx[1].plot(tc, des.check["pid.u"].ravel(), color="C2")
    bx[1].set(xlabel="t [s]", ylabel="u", ylim=(-2.0, 12.0))
    bx[1].text(11.8, 10.5, "|u| <= 10", ha="right", fontsize=8)
    fig.tight_layout()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "estimation.png", dpi=120)
    plt.close(fig)
    return {"estimate": est, "design": des, "band": band}


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/figures")
