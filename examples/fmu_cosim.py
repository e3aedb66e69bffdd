"""
The paper's controller around an arm FMU
========================================

Co-simulation: the paper's controller (Section IV) closed around the arm exported as an FMU.

Exports the two-link arm with ``bfnn export-fmu arm``, imports it as a co-simulation block
(communication step h), closes the paper's loop around it, and compares it with the same loop
with the native arm in the same co-simulation coupling (and, for scale, with the continuous loop).

Run: python examples/fmu_cosim.py [OUT_DIR] [--h 0.005] [--t-final 5] [--fmi 2|3] [--model true|bfnn]
Writes OUT_DIR/fmu_cosim.png (default OUT_DIR: out).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import blocks  # noqa: E402
from bfnn_blocks import cli  # noqa: E402
from bfnn_blocks.scenario.cosim import cosim_diagram, native_sampled_diagram  # noqa: E402
from bfnn_blocks.diagram import PAPER_DEFAULTS, paper_diagram  # noqa: E402

SIGNALS = ["arm.x", "arm.q", "arm.qdot", "arm.xdot", "traj.x_d", "imp.x_r", "ctrl.tau_x", "wall.f"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="The paper's controller closed around the arm exported as an FMU.")
    ap.add_argument("out", nargs="?", default="out", help="output folder (default out)")
    ap.add_argument("--h", type=float, default=0.005, help="communication step [s] (default 0.005)")
    ap.add_argument("--t-final", type=float, default=5.0, help="simulated time [s] (default 5)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the arm FMU")
    ap.add_argument("--model", choices=("true", "bfnn"), default="true",
                    help="model in the control law: exact ('true') or the growing BFNN estimators")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fmu_path = out / f"arm_fmi{args.fmi}.fmu"
    cli.main(["export-fmu", "arm", str(fmu_path), "--fmi", str(args.fmi), "--step", "1e-3"])

    runs = {}
    for label, diagram in (("FMU", cosim_diagram(fmu_path, args.h, model=args.model)),
                           ("native sampled", native_sampled_diagram(args.h, model=args.model)),
                           ("native continuous", paper_diagram(model=args.model))):
        t0 = time.perf_counter()
        runs[label] = blocks.simulate(diagram, args.t_final, solver="rk4", dt=1e-3, record=SIGNALS)
        print(f"{label:>17}: {time.perf_counter() - t0:5.1f} s")
    fm, ns, nc = runs["FMU"], runs["native sampled"], runs["native continuous"]
    print(f"max |FMU loop - native sampled loop| over {args.t_final:g} s (h = {args.h:g} s, FMI {args.fmi}, "
          f"model={args.model}):")
    for s in SIGNALS:
        print(f"  {s:<11} {np.max(np.abs(fm[s] - ns[s])):.3e}")

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    xd = fm["traj.x_d"]
    ax1.plot(xd[:, 0], xd[:, 1], "k--", lw=1, label="desired $x_d$ (33)")
    ax1.plot(fm["imp.x_r"][:, 0], fm["imp.x_r"][:, 1], color="tab:green", lw=1, label="impedance reference $x_r$")
    ax1.plot(fm["arm.x"][:, 0], fm["arm.x"][:, 1], color="tab:blue", lw=2, label="tip $x$, FMU arm")
    ax1.plot(ns["arm.x"][::50, 0], ns["arm.x"][::50, 1], "o", ms=3, mfc="none", color="tab:orange",
             label="tip $x$, native arm (sampled)")
    ax1.axvline(float(PAPER_DEFAULTS["x_w"]), color="tab:red", lw=2, label=f"wall $x_w$ = {PAPER_DEFAULTS['x_w']} m")
    ax1.set_xlabel("x [m]")
    ax1.set_ylabel("y [m]")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_title(f"Tip path, {args.t_final:g} s, h = {1e3 * args.h:g} ms")
    ax1.legend(loc="lower left", fontsize=8)

    floor = 1e-17  # exact agreement (difference 0) drawn at the floor of the log axis
    d_ns = np.max(np.abs(fm["arm.x"] - ns["arm.x"]), axis=1)
    # the FMU block shows x(t_k) on [t_k, t_{k+1}): compare it with the continuous loop on the
    # communication grid, so the curve shows the sampled-data effect of h, not the hold
    grid = np.flatnonzero(np.isclose(np.round(fm.t / args.h) * args.h, fm.t, atol=1e-9, rtol=0))
    d_nc = np.max(np.abs(fm["arm.x"][grid] - nc["arm.x"][grid]), axis=1)
    print(f"max |FMU loop - continuous loop| arm.x at communication points: {np.max(d_nc):.3e} m "
          f"(the sampled-data effect of h, largest at t = {fm.t[grid][np.argmax(d_nc)]:.3g} s)")
    print("peak wall force: " + ", ".join(f"{k} {np.max(r['wall.f'][:, 0]):.2f} N" for k, r in runs.items()))
    exact = " (exactly 0)" if not np.any(d_ns) else ""
    ax2.semilogy(fm.t, np.maximum(d_ns, floor), color="tab:orange", label=f"FMU vs native sampled{exact}")
    ax2.semilogy(fm.t[grid], np.maximum(d_nc, floor), color="tab:gray",
                 label="FMU vs native continuous (at communication points)")
    ax2.axhline(1e-6, color="tab:red", ls=":", label="required agreement 1e-6 m")
    contact = fm.t[fm["wall.f"][:, 0] > 0]
    if contact.size:
        ax2.axvspan(contact[0], contact[-1], color="tab:red", alpha=0.08, label="in contact with the wall")
    ax2.set_ylim(floor / 3, 1.0)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(r"$\max_i |x_i^{FMU} - x_i^{ref}|$ [m]")
    ax2.set_title("Tip position difference")
    ax2.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    png = out / "fmu_cosim.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    main()
