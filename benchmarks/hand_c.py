"""The paper loop written by hand in C (``benchmarks/c/paper_loop.c``): the compiled-limit baseline.

:func:`hand_c` compiles it once per process (``cc -O2``, in a temporary folder) and runs the Section IV
scenario with the constants of :mod:`paper_scenario` (the numpy ``monolithic`` loop's), returning the same
record as ``monolithic`` so the two can be compared.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from blocks.toolchain import c_compiler  # $CC read as on every compile path

_SOURCE = Path(__file__).with_name("c") / "paper_loop.c"


@functools.lru_cache(maxsize=None)
def _library() -> Any:
    tmp = tempfile.mkdtemp(prefix="bfnn_hand_c_")
    atexit.register(shutil.rmtree, tmp, True)
    out = Path(tmp) / "paper_loop.so"
    subprocess.run([*c_compiler(), "-O2", "-fPIC", "-shared", str(_SOURCE), "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    D = ctypes.POINTER(ctypes.c_double)
    lib.paper_loop.argtypes = [D, D, D, D, ctypes.c_double, ctypes.c_long, D, D]
    lib.paper_loop.restype = ctypes.c_int
    return lib


def hand_c(t_final: float, h: float, constants: Any) -> dict[str, Any]:
    """Run the hand-written loop; ``constants`` is the :mod:`paper_scenario` module (its Section IV values)."""
    c = constants
    p = np.array([c.M1, c.M2, c.L1, c.L2, c.I1, c.I2, c.GRAV, c.DM, c.CM, c.GM, *c.K1, *c.KR, *c.KP, *c.MU,
                  *c.CENTER, c.RADIUS, c.OMEGA, c.GAMMA,
                  1000.0, 1.1])  # k_w [N/m] and x_w [m]: the defaults of monolithic()
    theta = np.array([c.THETA[k] for k in "DCG"])
    delta = np.array([c.DELTA[k] for k in "DCG"])
    n = int(round(t_final / h))
    states, nodes = np.empty((n + 1, 4)), np.empty((n + 1, 3))
    D = ctypes.POINTER(ctypes.c_double)
    status = _library().paper_loop(*(v.ctypes.data_as(D) for v in (p, theta, delta, np.array(c.Q0))), h, n,
                                   states.ctypes.data_as(D), nodes.ctypes.data_as(D))
    if status:
        raise RuntimeError(f"the hand-written C loop failed with status {status} (1: out of nodes, 2: non-finite)")
    q1, q2 = states[:, 0], states[:, 1]
    pos = np.stack([c.L1 * np.cos(q1) + c.L2 * np.cos(q1 + q2), c.L1 * np.sin(q1) + c.L2 * np.sin(q1 + q2)], axis=1)
    return {"t": np.arange(n + 1) * h, "q": states[:, 0:2], "qdot": states[:, 2:4], "x": pos, "nodes": nodes}
