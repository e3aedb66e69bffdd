"""Instruction counts of regions of a Python run, under ``valgrind --tool=callgrind`` (a shared machine's
wall and CPU times follow its load; instruction counts do not).

:func:`count` runs a child Python script under callgrind with collection off; the script wraps each region
it measures in ``region(name)`` (from this module), and the instructions executed inside it (Python,
numpy, compiled kernels: everything in the process) are returned by name. ``benchmarks/c/callgrind_regions.c``
issues the client requests; it is compiled once per process with the project's C compiler, and without
valgrind's header or valgrind itself :func:`available` is False and the caller reports no count.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

_SOURCE = Path(__file__).with_name("c") / "callgrind_regions.c"


@functools.lru_cache(maxsize=None)
def _library():
    from blocks.compiled.compile import c_compiler
    tmp = tempfile.mkdtemp(prefix="bfnn_callgrind_")
    atexit.register(shutil.rmtree, tmp, True)
    out = Path(tmp) / "regions.so"
    proc = subprocess.run([*c_compiler(), "-O1", "-fPIC", "-shared", str(_SOURCE), "-o", str(out)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return None
    lib = ctypes.CDLL(str(out))
    lib.region_stop.argtypes = [ctypes.c_char_p]
    return lib


def available() -> bool:
    """valgrind on PATH and the client-request helper compiled."""
    return shutil.which("valgrind") is not None and _library() is not None


@contextlib.contextmanager
def region(name: str):
    """Count the instructions of the ``with`` body as region ``name`` (a no-op outside valgrind)."""
    lib = _library()
    if lib is not None:
        lib.region_start()
    try:
        yield
    finally:
        if lib is not None:
            lib.region_stop(name.encode())


def count(script: str, args: list[str], timeout: float = 1800) -> dict[str, int]:
    """Run ``python script args`` under callgrind; instructions (Ir) of each region it marked, by name."""
    with tempfile.TemporaryDirectory(prefix="bfnn_callgrind_out_") as tmp:
        cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no", "--instr-atstart=no",
               f"--callgrind-out-file={tmp}/cg.out", sys.executable, script, *args]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"callgrind run of {script} failed:\n{proc.stderr[-3000:]}")
        counts: dict[str, int] = {}
        for f in sorted(Path(tmp).glob("cg.out*")):
            text = f.read_text(errors="replace")
            trigger = re.search(r"^desc: Trigger: Client Request: (.+)$", text, re.M)
            total = re.search(r"^(?:summary|totals): (\d+)", text, re.M)
            if trigger and total:
                counts[trigger.group(1).strip()] = int(total.group(1))
        return counts
