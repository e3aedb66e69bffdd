"""The compiled kernel: the fused step of one symbolic diagram as C, with the loops over steps and runs.

:func:`batch_kernel` builds it: the step (:func:`blocks.symbolic.step.step_function`: discrete
updates due at a step's start, then one RK4 or Euler step), reduced to the recorded signals and
the event guards and with its parameter-only parts computed once per run, is generated as C by
CasADi (after common-subexpression elimination, which changes no value); the C loops of
:mod:`.batch_driver` (one run at a time) or :mod:`.simd_lanes` (4 or 8 runs in vector lanes) are
compiled with it into one shared library, cached on disk under a hash of the source, and its
entry point is loaded through the table of :mod:`.abi`. :mod:`.run` runs it
(:func:`~blocks.compiled.run.batch_simulate`, :func:`~blocks.compiled.run.run_context`).

On CPUs with AVX2/AVX-512 the batch kernel evaluates 4 or 8 runs at once in vector lanes: the
CasADi statements are rewritten lane-wise (same IEEE operations per run) and sin/cos/exp/log come
from glibc's libmvec, within 4 ulp of libm; the scalar kernel (``simd=False``) is the fused path's,
so its results are the fused path's bit for bit.

Why not ``Function.map`` of a ``mapaccum`` chunk function: measured on the arm-wall-pd benchmark
(20 s, RK4 h = 1 ms, 256 runs), the mapped chunk evaluated through CasADi's Python interface was
dominated by numpy <-> DM conversion of the trajectories and by the nested accumulation, several
times slower than the C loop; for one run the plain C loop is also faster than ``mapaccum``, which
stacks the whole state at every step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np

from . import abi
from .batch_driver import CROSSED, DRIVER, LANE_DRIVER
from ..context import Context
from ..errors import BlocksError, SymbolicUnsupportedError
from .compile import compile_source, generate_c, optimisation_flags
from ..sim.recorder import resolve_signals
from .simd_lanes import lane_source, simd_target
from ..symbolic.step import parametric_parts, step_function
from ..symbolic.fusion import flat_inputs, flat_params, fuse

__all__ = ["BatchKernel", "batch_kernel"]


@dataclass
class BatchKernel:
    """A compiled batch kernel of one diagram, method and set of recorded signals.

    Attributes
    ----------
    fs : FusedSystem
        The fused closed loop the kernel was generated from.
    signals : dict of str to (slice, shape)
        Rows of each recorded signal in a sample column, and its port shape.
    n_rows : int
        Rows per sample column: recorded signals, then one per event guard.
    library : str
        Path of the shared library; ``compile_s`` is 0 when it came from the cache.
    lanes : int
        Runs evaluated together in SIMD lanes (1: the scalar kernel, bit-identical to the fused path).
    """

    fs: Any
    signals: dict[str, tuple[slice, tuple[int, ...]]]
    n_rows: int
    library: str
    compile_s: float
    cached: bool
    fn: Any = None
    lanes: int = 1
    constants: Any = None

    def run_constants(self, diagram: Any, ctxs: Sequence[Context]) -> np.ndarray:
        """The step's parameter-only values for each context, (runs, n): computed once per run."""
        n = self.constants.size1_out(0)
        out = np.empty((len(ctxs), n))
        for i, c in enumerate(ctxs):
            out[i] = np.array(self.constants(flat_inputs(diagram, c), flat_params(diagram, c)), dtype=float).ravel()
        return out


def batch_kernel(diagram: Any, method: str = "rk4", record: Sequence[str] | None = None,
                 simd: bool = True) -> BatchKernel:
    """Compile (or load from the disk cache) the batch kernel; kept on the diagram for reuse.

    With ``simd`` (and an AVX2 or AVX-512 CPU, gcc and glibc's libmvec), runs are evaluated 4 or 8 at a
    time in vector lanes: the same IEEE arithmetic per run, but sin, cos, exp and log from libmvec,
    within 4 ulp of libm's, so results differ from the fused path by rounding (about 1e-15 relative
    here). Without it, the scalar kernel reproduces the fused path bit for bit.

    Raises
    ------
    SymbolicUnsupportedError
        For a numeric-only block or an event with a reset map (as the fused path).
    """
    chosen = resolve_signals(diagram, record)
    key = (method, tuple((name, ref) for name, ref in chosen.items()), bool(simd))
    fresh: list[BatchKernel] = []

    def build() -> BatchKernel:
        fresh.append(_build_kernel(diagram, method, chosen, simd))
        return fresh[0]

    k = diagram.cached(("batch_kernel",) + key, build)
    if fresh:
        return k
    return BatchKernel(k.fs, k.signals, k.n_rows, k.library, 0.0, True, k.fn, k.lanes, k.constants)


def _build_kernel(diagram: Any, method: str, chosen: dict[str, tuple[str, str]], simd: bool) -> BatchKernel:
    fs = fuse(diagram)
    for path, ev, _ in fs.guards:
        if ev.reset is not None:
            raise SymbolicUnsupportedError(
                f"event '{ev.name}' of block '{path}' has a reset map, which the compiled paths do not support; "
                f"run interpreted (fused=False, or a sweep with executor=None or 'processes')", block=path)
    rows: list[int] = []
    signals: dict[str, tuple[slice, tuple[int, ...]]] = {}
    for name, (leaf, port) in chosen.items():
        sl = fs.signal_slices[f"{leaf}.{port}"]
        signals[name] = (slice(len(rows), len(rows) + sl.stop - sl.start),
                         tuple(diagram.flat.leaves[leaf].output_ports[port].shape))
        rows += list(range(sl.start, sl.stop))
    n_sig = sum(e.numel() for e in fs.signals.values())
    rows += [n_sig + g for g in range(len(fs.guards))]
    step = step_function(fs, method)
    ins = [ca.SX.sym(f"i{i}", step.sparsity_in(i)) for i in range(step.n_in())]
    xn, zn, out = step(*ins)
    sel = out[rows] if rows else ca.SX(0, 1)
    xn, zn, sel = ca.cse([xn, zn, sel])
    # what depends on parameters and constant inputs only is computed once per run, not at every stage;
    # the compiled step takes those values in place of u and p
    (xn, zn, sel), symbols, parametric = parametric_parts([xn, zn, sel], ca.vertcat(ins[5], ins[6]))
    e = ca.vertcat(*symbols) if symbols else ca.SX.sym("e", 0)
    constants = ca.Function("constants", [ins[5], ins[6]], [ca.vertcat(*parametric) if parametric else ca.SX(0, 1)])
    fn = ca.Function("bstep", ins[:5] + [e], [xn, zn, sel])
    flags = optimisation_flags(fn.n_instructions())
    c_src = generate_c(fn)
    target = simd_target() if simd else None
    lane_src = lane_source(c_src, target) if target else None
    lanes = 1
    if lane_src is not None:
        try:
            # no FMA contraction: each lane does exactly the scalar kernel's roundings
            lib, compile_s, cached = compile_source(c_src + CROSSED + lane_src + LANE_DRIVER,
                                                    flags + (target[2], "-ffp-contract=off"), ("-lmvec",), "batch",
                                                    f"the SIMD batch kernel of diagram '{diagram.name}'")
            lanes = target[0]
        except BlocksError:  # no libmvec or no vector ISA support in this toolchain: the scalar kernel
            lane_src = None
    if lane_src is None:
        lib, compile_s, cached = compile_source(c_src + CROSSED + DRIVER, flags, (), "batch",
                                                f"the C loop of diagram '{diagram.name}'")
    return BatchKernel(fs, signals, len(rows), lib, compile_s, cached, abi.load(lib, abi.BATCH), lanes, constants)
