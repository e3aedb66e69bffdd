"""``bfnn paper``: the Section IV scenario from the command line."""

from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder for figures, signals.csv and metrics.json")
    p.add_argument("--kw", type=float, default=None, help="wall stiffness k_w [N/m] (default 1000)")
    p.add_argument("--t-final", type=float, default=20.0, help="simulated time [s] (default 20)")
    p.add_argument("--sign", choices=("sgn", "tanh"), default="sgn", help="sgn(z2) of (21) or a tanh boundary layer")
    p.add_argument("--eps", type=float, default=None, help="boundary-layer width of --sign tanh [m/s]")
    p.add_argument("--gamma", type=float, default=None, help="adaptation gain Gamma of (26) (default 1)")
    p.add_argument("--model", choices=("bfnn", "true"), default="bfnn",
                   help="BFNN estimates (default) or the exact D_x, C_x, G_x")
    p.add_argument("--solver", default="rk4", help="rk4 (default), another fixed-step scheme of blocks.schemes (euler, heun, ...) or an adaptive solver")
    p.add_argument("--dt", type=float, default=1e-3, help="fixed step [s] (default 1e-3)")
    p.add_argument("--interpreted", action="store_true", help="run the interpreted engine instead of the "
                   "compiled fused path")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..scenario.paper_run import run_paper
    overrides = {"sign": args.sign, "model": args.model}
    if args.kw is not None:
        overrides["k_w"] = args.kw
    if args.eps is not None:
        overrides["eps"] = args.eps
    if args.gamma is not None:
        overrides["gamma"] = args.gamma
    m = run_paper(args.out, t_final=args.t_final, solver=args.solver, dt=args.dt, fused=not args.interpreted,
                  progress=not args.no_progress, **overrides)
    keys = ("free_rms_mm", "free_max_mm", "contact_rms_xr_mm", "max_abs_z1", "first_contact_s",
            "contact_force_peak_N", "contact_impulse_Ns", "nodes_final", "nodes_last_added_s", "torque_peak_Nm",
            "runtime_s")
    print(json.dumps({k: m.get(k) for k in keys}, indent=2))
    print(f"figures, signals.csv and metrics.json written to {args.out}")
    return 0
