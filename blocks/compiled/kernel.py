"""The compiled kernel: the fused step of one symbolic diagram as C, with the loops over steps and runs.

:func:`batch_kernel` builds it as a one-way pipeline, each stage taking the previous one's output:

1. the declaration key (:func:`.declaration.declaration_key`, known without fusing): a kernel
   compiled before for the same declaration and code is loaded from its disk entry, and nothing
   below runs (a warm start);
2. the fused system (:func:`fused_system`: :func:`blocks.fuse`, kept on the diagram);
3. the step parts (:func:`step_parts`): the step (:func:`blocks.symbolic.step.step_function`:
   discrete updates due at a step's start, then one step of a fixed-step scheme of
   :mod:`blocks.schemes`) reduced to the recorded signals and the event guards, with its
   parameter-only parts computed once per run;
4. the C source (:func:`c_source`): CasADi's C of the step (after common-subexpression
   elimination, which changes no value) and the C loops of :mod:`.batch_driver` (one run at a
   time) or :mod:`.simd_lanes` (4 or 8 runs in vector lanes);
5. the loaded library (:func:`load_library`): compiled into one shared library, cached on disk
   under a hash of the source, its entry point loaded through the table of :mod:`.abi`.

:mod:`.kernel_runs` runs it (:func:`~blocks.compiled.kernel_runs.batch_simulate`,
:func:`~blocks.compiled.kernel_runs.run_context`);
the run's per-run constants come from the context's flat vectors (:func:`blocks.context.flat_params`),
not from the fused system.

A right-hand side with call nodes (functions that are never inlined, such as the switches on
the active slots of the BFNN networks) takes the structured step of
:func:`blocks.symbolic.step.structured_parts` instead, the step written in C around them
(:mod:`.stages`): one right-hand side called at each stage, the stages combined in one loop each,
each update evaluated only at its hits, on its block's slot. Same IEEE operations as the flat
step; on the paper loop (168 states, 342 discrete entries, three 16-slot networks) its C is
about 0.5 MB instead of 1.6 MB and the compiler takes 3-4 s of CPU instead of 20 s.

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

import pickle
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import casadi as ca
import numpy as np

from . import abi
from .batch_driver import CROSSED, DRIVER, LANE_DRIVER
from ..context import Context, flat_inputs, flat_params
from ..errors import BlocksError, SymbolicUnsupportedError
from .compile import cache_dir, compile_source, generate_c, library_intact, optimisation_flags
from .declaration import declaration_key
from ..files import atomic_write
from ..sim.recorder import resolve_signals
from .simd_lanes import lane_source, simd_target
from .stages import functions_of, step_source
from ..symbolic.fusion import fuse
from ..symbolic.step import StructuredParts, has_calls, parametric_parts, step_function, structured_parts

__all__ = ["BatchKernel", "batch_kernel", "flat_step", "Loop", "KernelLayout", "StepParts", "CSource",
           "fused_system", "step_parts", "signal_rows", "c_source", "load_library"]


@dataclass(frozen=True)
class Loop:
    """What running a kernel needs of the fused system it was generated from (known without fusing).

    Attributes
    ----------
    nx, nz : int
        Sizes of the continuous and discrete state.
    updates : tuple of (period, offset, path, None)
        The periodic updates, in the order of the step's flags.
    guards : tuple of (path, EventSpec, None)
        The event guards, in the order of their rows.
    """

    nx: int
    nz: int
    updates: tuple
    guards: tuple

    @classmethod
    def of(cls, fs: Any) -> "Loop":
        return cls(fs.x.numel(), fs.z.numel(), tuple((a, b, c, None) for a, b, c, _ in fs.updates),
                   tuple((path, ev, None) for path, ev, _ in fs.guards))


@dataclass
class BatchKernel:
    """A compiled batch kernel of one diagram, method and set of recorded signals.

    Attributes
    ----------
    loop : Loop
        Sizes, updates and guards of the fused closed loop the kernel was generated from (known
        without fusing: a warm start does not fuse).
    signals : dict of str to (slice, shape)
        Rows of each recorded signal in a sample column, and its port shape.
    n_rows : int
        Rows per sample column: recorded signals, then one per event guard.
    library : str
        Path of the shared library; ``compile_s`` is 0 when it came from the cache.
    lanes : int
        Runs evaluated together in SIMD lanes (1: the scalar kernel, bit-identical to the fused path).
    """

    loop: Loop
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
    return replace(k, compile_s=0.0, cached=True)


# -- the pipeline: declaration key -> fused system -> step parts -> C source -> loaded library ----------------
# Each stage takes the previous stage's output (and the options: method, recorded signals, SIMD target), and
# the cache is consulted at each boundary: the declaration's disk entry (a warm start skips every later
# stage), the fused system kept on the diagram (blocks.fuse), the library under a hash of its C source.


def _build_kernel(diagram: Any, method: str, chosen: dict[str, tuple[str, str]], simd: bool) -> BatchKernel:
    target = simd_target() if simd else None
    key = declaration_key(diagram, "batch kernel", method, tuple(chosen.items()), target)
    entry = cache_dir() / f"decl_{key}.pkl" if key is not None else None
    warm = _load_entry(diagram, entry) if entry is not None and entry.exists() else None
    if warm is not None:
        return warm
    k = load_library(c_source(step_parts(fused_system(diagram), method, chosen), target))
    if entry is not None:
        _save_entry(k, entry)
    return k


def fused_system(diagram: Any) -> Any:
    """Stage 2: the diagram's fused closed loop (:func:`blocks.fuse`), checked for what C cannot run.

    Raises
    ------
    SymbolicUnsupportedError
        For an event with a reset map.
    """
    fs = fuse(diagram)
    for path, ev, _ in fs.guards:
        if ev.reset is not None:
            raise SymbolicUnsupportedError(
                f"event '{ev.name}' of block '{path}' has a reset map, which the compiled paths do not support; "
                f"run interpreted (fused=False, or a sweep with executor=None or 'processes')", block=path)
    return fs


@dataclass(frozen=True)
class KernelLayout:
    """What running a kernel needs besides its library: known at the step parts, kept in the disk entry.

    Attributes
    ----------
    name : str
        The diagram's name (for messages).
    loop : Loop
        Sizes, updates and guards of the fused loop.
    signals : dict of str to (slice, shape)
        Rows of each recorded signal in a sample column, and its port shape.
    n_rows : int
        Rows per sample column: recorded signals, then one per event guard.
    constants : casadi.Function
        ``constants(u, p) -> e``: the step's parameter-only values, computed once per run (``u``
        and ``p`` as :func:`blocks.context.flat_inputs` and :func:`blocks.context.flat_params`).
    """

    name: str
    loop: Loop
    signals: dict
    n_rows: int
    constants: Any


@dataclass(frozen=True)
class StepParts:
    """Stage 3: the step of the fused loop as CasADi functions, and the kernel's layout.

    ``flat`` is the step as one SX function (:func:`flat_step`); a right-hand side with call nodes
    takes ``structured`` instead (:func:`blocks.symbolic.step.structured_parts`, written in C by
    :mod:`.stages`).
    """

    layout: KernelLayout
    method: str
    flat: Any = None
    structured: StructuredParts | None = None


def signal_rows(fs: Any, chosen: dict[str, tuple[str, str]]) -> tuple[list[int], dict]:
    """Rows of :func:`blocks.symbolic.step.signals_and_guards` for the recorded signals, then the guards.

    Returns the rows and, per recorded name, its slice of a sample column and its port shape.
    """
    rows: list[int] = []
    signals: dict[str, tuple[slice, tuple[int, ...]]] = {}
    leaves = fs.diagram.flat.leaves
    for name, (leaf, port) in chosen.items():
        sl = fs.signal_slices[f"{leaf}.{port}"]
        signals[name] = (slice(len(rows), len(rows) + sl.stop - sl.start),
                         tuple(leaves[leaf].output_ports[port].shape))
        rows += list(range(sl.start, sl.stop))
    n_sig = sum(e.numel() for e in fs.signals.values())
    rows += [n_sig + g for g in range(len(fs.guards))]
    return rows, signals


def step_parts(fs: Any, method: str, chosen: dict[str, tuple[str, str]]) -> StepParts:
    """Stage 3: the step of fused system ``fs`` reduced to the recorded signals and the guards."""
    rows, signals = signal_rows(fs, chosen)
    if has_calls(fs.f):
        # call nodes (switches of active slots...) rule out SIMD lanes and make the flat step huge:
        # the step, in C, calls one right-hand side per stage and combines the stages in loops
        parts = structured_parts(fs, rows)
        layout = KernelLayout(fs.diagram.name, Loop.of(fs), signals, len(rows), parts.constants)
        return StepParts(layout, method, structured=parts)
    fn, constants = flat_step(fs, method, rows)
    return StepParts(KernelLayout(fs.diagram.name, Loop.of(fs), signals, len(rows), constants), method, flat=fn)


@dataclass(frozen=True)
class CSource:
    """Stage 4: the kernel's C, scalar and (where the target allows) in SIMD lanes, with its flags."""

    layout: KernelLayout
    scalar: str
    flags: tuple[str, ...]
    lanes: str | None = None
    target: Any = None


def c_source(parts: StepParts, target: Any) -> CSource:
    """Stage 4: the C of the step (CasADi's, with the stages of :mod:`.stages` around call nodes) and the loops."""
    if parts.structured is not None:
        sp, loop = parts.structured, parts.layout.loop
        c_src = generate_c(*functions_of(sp)) + step_source(sp, parts.method, loop.nx, loop.nz)
        # the size the compiler sees: statements of the C; the stage loops in the exact operation order
        flags = optimisation_flags(c_src.count(";")) + ("-ffp-contract=off",)
        target = None
    else:
        c_src = generate_c(parts.flat)
        flags = optimisation_flags(parts.flat.n_instructions())
    lane_src = lane_source(c_src, target) if target else None
    return CSource(parts.layout, c_src + CROSSED + DRIVER, flags,
                   None if lane_src is None else c_src + CROSSED + lane_src + LANE_DRIVER, target)


def load_library(src: CSource) -> BatchKernel:
    """Stage 5: the compiled library (from the cache under a hash of its source, or compiled), loaded."""
    name, lanes = src.layout.name, 1
    lib = None
    if src.lanes is not None:
        try:
            # no FMA contraction: each lane does exactly the scalar kernel's roundings
            lib, compile_s, cached = compile_source(src.lanes, src.flags + (src.target[2], "-ffp-contract=off"),
                                                    ("-lmvec",), "batch", f"the SIMD batch kernel of diagram '{name}'")
            lanes = src.target[0]
        except BlocksError:  # no libmvec or no vector ISA support in this toolchain: the scalar kernel
            lib = None
    if lib is None:
        lib, compile_s, cached = compile_source(src.scalar, src.flags, (), "batch", f"the C loop of diagram '{name}'")
    lay = src.layout
    return BatchKernel(lay.loop, lay.signals, lay.n_rows, lib, compile_s, cached, abi.load(lib, abi.BATCH), lanes,
                       lay.constants)


def _save_entry(k: BatchKernel, entry: Path) -> None:
    data = {"library": Path(k.library).name, "signals": k.signals, "n_rows": k.n_rows, "lanes": k.lanes,
            "constants": k.constants.serialize(), "nx": k.loop.nx, "nz": k.loop.nz,
            "updates": [u[:3] for u in k.loop.updates], "guards": [(p, ev.name) for p, ev, _ in k.loop.guards]}
    try:
        atomic_write(entry, lambda fh: pickle.dump(data, fh, protocol=4))
    except BlocksError:  # an unwritable cache costs the next process a fusion, nothing else
        pass


def _load_entry(diagram: Any, entry: Path) -> BatchKernel | None:
    """Stage 1's cache: the kernel of a declaration already compiled (no fusion, no C), or None."""
    try:
        data = pickle.loads(entry.read_bytes())
        lib = entry.parent / data["library"]
        if not library_intact(lib):  # missing or damaged: compiled again (compile_source says so)
            return None
        leaves = diagram.flat.leaves
        guards = tuple((p, next(ev for ev in leaves[p].events if ev.name == name), None) for p, name in data["guards"])
        loop = Loop(data["nx"], data["nz"], tuple((a, b, c, None) for a, b, c in data["updates"]), guards)
        constants = ca.Function.deserialize(data["constants"])
        fn = abi.load(str(lib), abi.BATCH)
    except Exception:  # an entry of another version, a damaged file, a library that does not load: rebuild it
        return None
    return BatchKernel(loop, data["signals"], data["n_rows"], str(lib), 0.0, True, fn, data["lanes"], constants)


def flat_step(fs: Any, method: str, rows: list[int]) -> tuple[Any, Any]:
    """The step as one SX function (the form the SIMD lanes rewrite), and the per-run constants."""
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
    return ca.Function("bstep", ins[:5] + [e], [xn, zn, sel]), constants

