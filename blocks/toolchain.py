"""The C compiler every compile path uses: the compiled kernels (:mod:`blocks.compiled`) and FMU export.

One place reads ``$CC``, so a launcher (``CC="ccache gcc"``) works the same for a fused run and an
exported FMU, and a missing compiler is one error with one hint.
"""

from __future__ import annotations

import os
import shlex
import shutil

from .errors import BlocksError

__all__ = ["c_compiler", "compiler_words"]


def c_compiler() -> list[str]:
    """The C compiler command of every compile path (the compiled kernels and FMU export).

    ``$CC`` split as a shell would split it, so a launcher and a compiler (``CC="ccache gcc"``) work;
    ``cc`` when unset or empty.

    Returns
    -------
    list of str
        The command words, to be followed by flags and files.

    Raises
    ------
    BlocksError
        When the command (its first word) is not on ``PATH``.
    """
    command = compiler_words()
    if shutil.which(command[0]) is None:
        raise BlocksError(f"no C compiler: '{command[0]}' (from CC={os.environ.get('CC', '')!r}) is not on PATH; "
                          f"install gcc or clang, or set the CC environment variable to a C compiler (e.g. CC=gcc)")
    return command


def compiler_words() -> list[str]:
    """``$CC`` split as a shell would (``cc`` when unset or empty), not looked up: a cache key's part."""
    return shlex.split(os.environ.get("CC", "").strip() or "cc")
