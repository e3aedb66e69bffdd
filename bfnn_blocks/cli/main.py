"""The ``bfnn`` command: ``paper``, ``check``, ``export-fmu`` and ``sweep``.

Each subcommand lives in its own module with ``add_arguments(parser)`` and
``run(args) -> int``; this file only assembles them.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

from blocks.errors import BlocksError

SUBCOMMANDS = {
    "paper": ("bfnn_blocks.cli.paper", "simulate Section IV and write figures, signals.csv and metrics.json"),
    "check": ("bfnn_blocks.cli.check", "check the paper's stability claims symbolically and along trajectories"),
    "export-fmu": ("bfnn_blocks.cli.export_fmu", "export the two-link arm as a Python-free FMU (FMI 2 or 3)"),
    "sweep": ("bfnn_blocks.cli.sweep", "sweep parameters (k_w, Gamma, ...) locally or on a Dask cluster"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bfnn", description="bfnn-cosim: the BFNN impedance controller of the "
                                     "paper as block diagrams, FMUs and stability checks.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ImportError as e:  # a subcommand whose module is missing is reported, not hidden
            p = sub.add_parser(name, help=f"{help_text} (unavailable: {e})")
            p.set_defaults(_run=lambda args, e=e: _unavailable(e))
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _unavailable(e: Exception) -> int:
    print(f"bfnn: this command is unavailable: {e}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # the engine says what takes time before a run starts (a first compilation of the fused loop)
    logging.basicConfig(level=logging.INFO, format="bfnn: %(message)s", stream=sys.stderr)
    logging.getLogger("distributed").setLevel(logging.WARNING)
    try:
        return int(args._run(args) or 0)
    except BlocksError as e:  # our typed errors: a clear message, no traceback
        print(f"bfnn {args.command}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
