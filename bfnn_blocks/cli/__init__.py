"""The ``bfnn`` command line: one module per subcommand, assembled by :mod:`.main`."""

from .main import main

__all__ = ["main"]
