"""The ``bfnn`` command: ``paper``, ``check``, ``export-fmu``, ``sweep`` and ``study``.

Each subcommand lives in its own module with ``add_arguments(parser)`` and
``run(args) -> int``; this file only assembles them and turns what goes wrong into one line on
stderr and an exit code: 0 success, 1 failure (a run that fails, a file that cannot be written),
2 usage (a bad option or value; the subcommand's usage is printed), 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM during a sweep, which keeps its rows as on Ctrl-C).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import re
import sys
from typing import Sequence

from blocks.errors import BlocksError, ParameterError, SolverConfigError, Terminated, UnknownNameError

__all__ = ["main", "build_parser", "positive_int", "EXIT_FAILURE", "EXIT_USAGE", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED"]

EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 2, 130, 143
_USAGE_ERRORS = (ParameterError, UnknownNameError, SolverConfigError)  # bad input given on the command line

SUBCOMMANDS = {
    "paper": ("bfnn_blocks.cli.paper", "simulate Section IV and write figures, signals.csv and metrics.json"),
    "check": ("bfnn_blocks.cli.check", "check the paper's stability claims symbolically and along trajectories"),
    "export-fmu": ("bfnn_blocks.cli.export_fmu", "export the two-link arm as a Python-free FMU (FMI 2 or 3)"),
    "sweep": ("bfnn_blocks.cli.sweep", "sweep parameters (k_w, Gamma, ...) locally or on a Dask cluster"),
    "study": ("bfnn_blocks.cli.study", "map the paper's scenario over (Gamma, delta) in one batch: heat maps, CSV"),
}


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1.

    Parameters
    ----------
    text : str
        The option's value as typed.

    Raises
    ------
    argparse.ArgumentTypeError
        For anything else (argparse prints it with the usage and exits with code 2).
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("bfnn-cosim")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown"


# a value such as -5, -5e3 or -5:5:lin:3 after an option is a value, not an unknown flag
_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def build_parser() -> argparse.ArgumentParser:
    """The ``bfnn`` parser, its subcommand parsers in ``parser.subcommands`` (name -> parser)."""
    parser = argparse.ArgumentParser(prog="bfnn", description="bfnn-cosim: the BFNN impedance controller of the "
                                     "paper as block diagrams, FMUs and stability checks.")
    parser.add_argument("--version", action="version", version=f"bfnn (bfnn-cosim) {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.subcommands = {}
    for name, (module, help_text) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ImportError as e:  # a subcommand whose module is missing is reported, not hidden
            p = sub.add_parser(name, help=f"{help_text} (unavailable: {e})")
            p.set_defaults(_run=lambda args, e=e: _unavailable(e))
            parser.subcommands[name] = p
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        p._negative_number_matcher = _NEGATIVE_VALUE  # argparse alone takes only -5 and -0.5 as values
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
        parser.subcommands[name] = p
    return parser


def _unavailable(e: Exception) -> int:
    print(f"bfnn: this command is unavailable: {e}", file=sys.stderr)
    return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bfnn`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``bfnn``.

    Returns
    -------
    int
        0 success, 1 failure, 2 usage error, 130 interrupted, 143 terminated (SIGTERM).
    """
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # said by the subcommand, with its own usage, not the top-level one
            parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except KeyboardInterrupt:
        print("bfnn: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    # the engine says what takes time before a run starts (a first compilation of the fused loop)
    logging.basicConfig(level=logging.INFO, format="bfnn: %(message)s", stream=sys.stderr)
    logging.getLogger("distributed").setLevel(logging.WARNING)
    where = f"bfnn {args.command}"
    try:
        return int(args._run(args) or 0)
    except Terminated:
        print(f"\n{where}: terminated (SIGTERM); files already written are complete, nothing else was written",
              file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"\n{where}: interrupted; files already written are complete, nothing else was written",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except _USAGE_ERRORS as e:  # our typed errors: a clear message, no traceback
        print(f"{where}: {type(e).__name__}: {e} (see bfnn {args.command} --help)", file=sys.stderr)
        return EXIT_USAGE
    except BlocksError as e:
        print(f"{where}: {type(e).__name__}: {e}", file=sys.stderr)
        return EXIT_FAILURE
    except OSError as e:  # a file or device problem outside our writers: still one line
        print(f"{where}: {e.strerror or e}" + (f": '{e.filename}'" if e.filename else ""), file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
