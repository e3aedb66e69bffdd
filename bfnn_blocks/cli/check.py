"""``bfnn check``: the stability claims of Section III checked symbolically and along trajectories.

Prints a readable report (each claim HOLDS / FAILS with its kind, worst
margin and where) and writes ``DIR/stability.json``, a report for a person,
``DIR/stability_summary.md`` (one verdict line, each claim in plain words with
its equation, what failed and why), and one figure per case,
``DIR/stability_<gains>_<model>.png``. The exit code is 1 only if a
``property`` fails (a property that must hold for a correct model and
implementation); a claim of the paper that fails is reported, not an error.
Without ``--K1/--Kp/--Kr`` two gain sets are checked: the paper's and the
same with Kp = diag(1000, 1000); with any of them, one set (the others at the
paper's values). ``--region`` adds a proof (not samples) of a region of
attraction of the arm under (21) with the exact model, regulating to a fixed
point (:mod:`bfnn_blocks.stability.region`), printed and written to
``DIR/region.txt``.
"""

from __future__ import annotations

import argparse
import sys
import time

from blocks.files import atomic_write, ensure_folder

from ..stability.report import GAIN_SETS, run_stability_checks

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bfnn check``."""
    parser.add_argument("--out", default="out/check", metavar="DIR", help="output folder (default out/check)")
    for g, help_text in (("K1", "virtual-control gain diag(a, b) [1/s]"), ("Kp", "feedback gain diag(a, b) [N s/m]"),
                         ("Kr", "robust gain diag(a, b) [N]")):
        parser.add_argument(f"--{g}", nargs=2, type=float, metavar=("A", "B"), default=None,
                            help=f"{help_text}; default: the paper's and a high-gain set")
    parser.add_argument("--model", choices=("bfnn", "true"), default=None,
                        help="controller mode to check (default: both)")
    parser.add_argument("--sign", choices=("sgn", "tanh"), default="sgn", help="switching term of (21) (default sgn)")
    parser.add_argument("--t-final", type=float, default=3.0, help="simulated time per case [s] (default 3)")
    parser.add_argument("--dt", type=float, default=1e-3, help="fixed RK4 step [s] (default 1e-3)")
    parser.add_argument("--points", type=int, default=200, help="random states per family (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random states")
    parser.add_argument("--region", action="store_true",
                        help="also prove a region of attraction of the arm under (21) with the exact model, "
                             "regulating to a fixed point (blocks.stability; about a minute)")


def run(args: argparse.Namespace) -> int:
    """Run the checks, print the report, write ``stability.json`` and ``stability_summary.md``.

    Returns 1 if a ``property`` fails, 2 on bad options, else 0.
    """
    for name in ("t_final", "dt"):
        v = getattr(args, name)
        if not v > 0:
            print(f"bfnn check: --{name.replace('_', '-')} must be > 0, got {v}", file=sys.stderr)
            return 2
    if args.points < 1:
        print(f"bfnn check: --points must be >= 1, got {args.points}", file=sys.stderr)
        return 2
    out = ensure_folder(args.out)  # before the checks: a bad folder is reported at once
    custom = {g: tuple(getattr(args, g)) for g in ("K1", "Kp", "Kr") if getattr(args, g) is not None}
    gains = {**GAIN_SETS["paper"], **custom}
    named = [n for n, g in GAIN_SETS.items() if {k: tuple(v) for k, v in g.items()} == gains]
    sets = {(named[0] if named else "custom"): gains} if custom else None
    models = (args.model,) if args.model else ("true", "bfnn")
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg} ...", file=sys.stderr, flush=True)

    report = run_stability_checks(gain_sets=sets, models=models, sign=args.sign, t_final=args.t_final, dt=args.dt,
                                  n_points=args.points, seed=args.seed, progress=progress)
    print(report.format())
    path = report.write_json(out / "stability.json")
    figures = report.write_figures(out)
    md = out / "stability_summary.md"
    text = report.markdown_summary(figures) + "\n"
    atomic_write(md, lambda fh: fh.write(text.encode()))
    print(f"wrote {path}, {md} and {len(figures)} figures ({time.perf_counter() - t0:.1f} s)")
    print(text.splitlines()[2].strip("*"))  # the verdict
    if args.region:
        from ..stability.region import certified_region
        progress("proving a region of attraction of the regulation loop")
        region = certified_region()
        print(region.format())
        atomic_write(out / "region.txt", lambda fh: fh.write((region.format() + "\n").encode()))
    return report.exit_code
