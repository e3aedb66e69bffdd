"""``bfnn study``: the Section IV scenario over a (Gamma, delta) grid in one compiled batch, as heat maps.

Writes into ``--out``: ``study.csv`` (one row per run: Gamma, the delta scale and the three deltas,
solver, step and horizon, status and error text, every metric, which claims hold), ``study.json``
(solver settings, thresholds, the grid and every parameter of the diagram: enough to repeat any
run) and ``study.png`` (the heat maps). See :mod:`bfnn_blocks.scenario.study` for the metrics and
the thresholds of the claims region.
"""

from __future__ import annotations

import argparse
import math
import time

from .main import positive_int
from .sweep import parse_values

__all__ = ["add_arguments", "run"]


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got '{text}'") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..scenario.study import Claims
    c = Claims()
    p.add_argument("--out", required=True, help="output folder for study.csv, study.json and study.png")
    p.add_argument("--gamma", type=parse_values, default=None, metavar="VALUES",
                   help="adaptation gains Gamma (all three networks): 'start:stop:log:n', 'start:stop:lin:n' or "
                        "'v1,v2,...' (default: 16 quarter decades 0.1 ... 562)")
    p.add_argument("--delta-scale", type=parse_values, default=None, metavar="VALUES",
                   help="scales s of the paper's sigma-modification, delta = s (1.5, 1.5, 2.0) 1/s for D, C, G; "
                        "same forms (default: 0 and 15 quarter decades 0.0032 ... 10)")
    p.add_argument("--t-final", type=_positive, default=20.0, help="simulated time per run [s] (default 20)")
    p.add_argument("--dt", type=_positive, default=1e-3, help="RK4 step [s] (default 1e-3)")
    p.add_argument("--executor", choices=("batch", "serial"), default="batch",
                   help="batch: one compiled kernel for all runs (default); serial: the fused path run after run")
    p.add_argument("--workers", type=positive_int, default=None, help="threads of the batch kernel (default: "
                   "the CPU count)")
    p.add_argument("--max-free-mm", type=_positive, default=c.max_free_mm,
                   help=f"claim 'tracks in free space': RMS error vs x_d [mm] (default {c.max_free_mm:g})")
    p.add_argument("--max-contact-mm", type=_positive, default=c.max_contact_mm,
                   help=f"claim 'fast convergence at contact': RMS error vs x_r [mm] (default {c.max_contact_mm:g})")
    p.add_argument("--max-force-peaks", type=_positive, default=c.max_force_peaks,
                   help="claim 'a few oscillations': wall-force peaks (prominence >= 1 N) in the worst contact "
                        f"(default {c.max_force_peaks:g})")
    p.add_argument("--max-torque", type=_positive, default=c.max_torque_Nm,
                   help=f"claim 'bounded torque': joint-torque peak [N m] (default {c.max_torque_Nm:g})")
    p.add_argument("--no-plot", action="store_true", help="write the table and settings only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..scenario.study import DELTA_SCALE_GRID, GAMMA_GRID, Claims, run_study
    claims = Claims(args.max_free_mm, args.max_contact_mm, args.max_force_peaks, args.max_torque)
    gammas = args.gamma if args.gamma is not None else GAMMA_GRID
    scales = args.delta_scale if args.delta_scale is not None else DELTA_SCALE_GRID
    print(f"bfnn study: {len(gammas)} x {len(scales)} = {len(gammas) * len(scales)} runs of {args.t_final:g} s "
          f"({args.executor})")
    t0 = time.perf_counter()
    result = run_study(args.out, gammas=gammas, delta_scales=scales, t_final=args.t_final, dt=args.dt,
                       executor=args.executor, workers=args.workers, claims=claims, progress=not args.no_progress,
                       plots=not args.no_plot)
    ok = [r for r in result.rows if r["status"] == "ok"]
    failed = [r for r in result.rows if r["status"] != "ok"]
    held = sum(int(r["claims_all"]) for r in result.rows)
    print(f"{len(ok)} ok, {len(failed)} failed, claims hold at {held} points; {time.perf_counter() - t0:.1f} s; "
          f"files study.csv, study.json" + ("" if args.no_plot else ", study.png") + f" in {args.out}")
    for r in failed[:5]:
        print(f"  run {int(r['run'])} (Gamma = {r['gamma']:g}, delta scale = {r['delta_scale']:g}): {r['error'][:200]}")
    return 0 if ok else 1
