"""The C entry points of the compiled kernel, declared once.

Each entry point is one :class:`Entry`: its name and its arguments, each with a kind (a count, an
input or an output buffer of a dtype). From that one table come the C prototype the drivers of
:mod:`blocks.compiled.batch_driver` are written against, the ctypes ``argtypes`` and ``restype``,
and the checks of every call: :func:`call` takes the arguments by name, checks that each buffer
has its declared dtype and is C-contiguous, passes pointers, and turns a non-zero status into a
:class:`~blocks.errors.BlocksError`. (The pattern is FMPy's: the FMI functions' ctypes signatures
are declared in one place and every call goes through one status check.)
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import BlocksError

__all__ = ["Arg", "Entry", "BATCH", "load", "call"]

_C_TYPES = {np.float64: "double", np.intc: "int", np.int64: "long long"}


@dataclass(frozen=True)
class Arg:
    """One argument of a C entry point.

    Attributes
    ----------
    name : str
        Its name in the C prototype and the keyword of :func:`call`.
    kind : {"count", "in", "out", "out?"}
        A ``long long`` count, a read-only buffer, a buffer written by the callee, or an optional
        one (None passes NULL).
    dtype : numpy dtype class
        Element type of a buffer (``np.float64``, ``np.intc``, ``np.int64``).
    """

    name: str
    kind: str
    dtype: Any = np.float64

    @property
    def ctype(self) -> Any:
        return ctypes.c_longlong if self.kind == "count" else ctypes.c_void_p

    @property
    def c_decl(self) -> str:
        if self.kind == "count":
            return f"long long {self.name}"
        const = "const " if self.kind == "in" else ""
        return f"{const}{_C_TYPES[self.dtype]}* {self.name}"


@dataclass(frozen=True)
class Entry:
    """A C entry point: ``int name(args...)`` returning 0 on success.

    Attributes
    ----------
    name : str
        The exported symbol.
    args : tuple of Arg
        The arguments, in C order.
    errors : dict of int to str
        What a non-zero status means.
    """

    name: str
    args: tuple[Arg, ...]
    errors: dict[int, str]

    def prototype(self) -> str:
        """The C definition line (without the body), exported from the shared library."""
        return f"CASADI_SYMBOL_EXPORT int {self.name}({', '.join(a.c_decl for a in self.args)})"


def _counts(*names: str) -> tuple[Arg, ...]:
    return tuple(Arg(n, "count") for n in names)


BATCH = Entry("bfnn_batch", _counts("r0", "r1", "n_cols", "nx", "nz", "np_", "nup", "nrow", "ng") + (
    Arg("times", "in"), Arg("hs", "in"), Arg("flags", "in"), Arg("term", "in", np.intc),
    Arg("X0", "in"), Arg("Z0", "in"), Arg("P", "in"),
    Arg("S", "out"), Arg("XS", "out?"), Arg("ZS", "out?"),
    Arg("x_last", "out"), Arg("z_last", "out"), Arg("x_bad", "out"),
    Arg("n_done", "out", np.int64), Arg("first_bad", "out", np.int64)),
    {1: "out of memory for the work buffers"})
"""Runs ``r0 <= r < r1`` of a batch over ``n_cols`` sample columns (both drivers: scalar and SIMD lanes).

Counts: ``nx``, ``nz`` states, ``np_`` per-run constants (``P``: the step's parameter-only values),
``nup`` periodic updates, ``nrow`` rows per sample column (recorded signals, then ``ng`` guards).
Buffers: ``times``, ``hs`` (step after each column), ``flags`` (updates due, column-major), ``term``
(per guard: 0 witness, else direction + 2), ``X0``, ``Z0``, ``P`` per run; out: the samples ``S``,
the states ``XS``, ``ZS`` (optional), the last states, the first non-finite state, and per run
the number of columns done and the first non-finite column (-1: none)."""


def load(library: str, entry: Entry) -> Any:
    """The C function ``entry`` of shared library ``library``, its ctypes signature set from the table."""
    fn = getattr(ctypes.CDLL(library), entry.name)
    fn.argtypes = [a.ctype for a in entry.args]
    fn.restype = ctypes.c_int
    return fn


def call(fn: Any, entry: Entry, **args: Any) -> None:
    """Call ``fn`` (loaded by :func:`load`) with the arguments of ``entry`` by name.

    Raises
    ------
    BlocksError
        For a missing or unknown argument, a buffer of the wrong dtype or layout (which would be
        read as garbage), or a non-zero status of the callee.
    """
    if args.keys() != {a.name for a in entry.args}:
        missing = sorted({a.name for a in entry.args} - args.keys())
        extra = sorted(args.keys() - {a.name for a in entry.args})
        raise BlocksError(f"{entry.name}: " + "; ".join(([f"missing arguments {missing}"] if missing else [])
                                                       + ([f"unknown arguments {extra}"] if extra else [])))
    values = []
    for a in entry.args:
        v = args[a.name]
        if a.kind == "count":
            values.append(int(v))
        elif v is None:
            if a.kind != "out?":
                raise BlocksError(f"{entry.name}: argument '{a.name}' needs a buffer, got None")
            values.append(None)
        else:
            if v.dtype != a.dtype or not v.flags.c_contiguous or (a.kind != "in" and not v.flags.writeable):
                raise BlocksError(f"{entry.name}: argument '{a.name}' must be a C-contiguous "
                                  f"{np.dtype(a.dtype).name} array{'' if a.kind == 'in' else ' (writable)'}, "
                                  f"got {v.dtype} {'contiguous' if v.flags.c_contiguous else 'strided'}")
            values.append(v.ctypes.data)
    status = fn(*values)
    if status != 0:
        raise BlocksError(f"{entry.name} failed with status {status}: {entry.errors.get(status, 'unknown status')}")
