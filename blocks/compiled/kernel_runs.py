"""Running the compiled kernel: a batch of parameter sets, or one run from a context (the fused path).

:func:`batch_simulate` runs the kernel of :func:`blocks.compiled.kernel.batch_kernel` for a batch of
parameter sets: runs are split into blocks, one kernel call each, evaluated in parallel on threads
(the call releases the GIL); buffers are numpy arrays passed through :func:`blocks.compiled.abi.call`.
:func:`run_context` runs it once from a context, which is what ``blocks.simulate(..., fused=True)``
does. Both assemble each run's :class:`~blocks.Result` the same way.

Semantics: a run whose state becomes non-finite ends at its last finite sample with a
:class:`NonFiniteError`; a terminal event ends it at the first sample after the crossing, with
the error its event declares (:func:`blocks.errors.terminal_event_error`).
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time as _time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Sequence

import numpy as np

from . import abi
from ..context import Context, layout_of
from ..errors import (BlocksError, NonFiniteError, RunLimitError, SimulationInterrupted, SolverConfigError,
                      SymbolicUnsupportedError, terminal_event_error)
from .kernel import BatchKernel, batch_kernel
from ..result import EventRecord, Result
from ..sim.excursion import excursion_time, excursions
from ..solver_config import SolverConfig

__all__ = ["batch_simulate", "run_context", "grid"]

#: Columns per call of the scalar kernel at least, in a run cut into calls (Ctrl-C is seen between calls).
CALL_COLUMNS = 4096


def batch_simulate(diagram: Any, params_list: Sequence[dict[str, Any]], t_final: float, *, solver: str = "rk4",
                   dt: float | None = None, record: Sequence[str] | None = None, record_dt: float | None = None,
                   record_states: bool = False, inputs: dict[str, Any] | None = None, threads: int | None = None,
                   runs_per_call: int = 8, simd: bool = True, progress: Any = False) -> list[Result | BlocksError]:
    """Simulate ``diagram`` once per parameter set through one compiled kernel.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic-capable.
    params_list : sequence of dict
        Parameter overrides per run (``{"wall.k_w": 500.0}``), as ``params`` of :func:`blocks.simulate`.
    t_final : float
        End time [s] (every run starts at t = 0 from its default context).
    solver : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ``"heun"``, ...).
    dt : float, optional
        Step [s] (default 1e-3).
    record : list of str, optional
        Output ports to keep; default every output (memory: runs x samples x rows x 8 bytes).
    record_dt : float, optional
        Interval between the samples a result keeps [s], a multiple of ``dt`` (default: every step):
        the samples ``blocks.simulate(..., record_dt=...)`` keeps, and the final instant. The
        kernel still computes every step (witness events are located from them).
    record_states : bool
        Also keep ``result.x`` and ``result.z``.
    inputs : dict, optional
        Constant values of top-level diagram inputs.
    threads : int, optional
        Threads evaluating blocks of runs (default: the CPU count).
    runs_per_call : int
        Runs per call of the kernel (progress granularity; rounded up to the SIMD lanes).
    simd : bool
        Evaluate runs in SIMD lanes where the CPU allows (see :func:`batch_kernel`); False gives the
        scalar kernel, bit-identical to ``blocks.simulate(..., fused=True)``.
    progress : bool or progress bar
        Show a progress bar over runs (tqdm), or advance this one (any object with ``update(n)``).

    Returns
    -------
    list of Result or BlocksError
        One entry per parameter set, in order: the result (as ``blocks.simulate(..., fused=True)``
        would return it; its signals are views into one shared buffer), or the error that run
        raised (:class:`ParameterError`, :class:`NonFiniteError`, :class:`TerminalEventError`,
        with ``.result`` holding the samples up to the stop where the run started).
    """
    cfg = SolverConfig(solver=solver, dt=dt, record_dt=record_dt, fused=True)
    t_final = float(t_final)
    if not (t_final >= 0.0 and math.isfinite(t_final)):
        raise SolverConfigError(f"t_final must be a finite time >= 0 s, got {t_final}", parameter="t_final")
    if inputs:
        bad = [k for k, v in inputs.items() if callable(v)]
        if bad:
            raise SymbolicUnsupportedError(f"diagram input '{bad[0]}' is a function of time; the batch path takes "
                                           f"constant inputs (use a source block inside the diagram)", port=bad[0])
    started = _time.perf_counter()
    kernel = batch_kernel(diagram, cfg.solver, record, simd)
    runs_per_call = max(1, -(-runs_per_call // kernel.lanes) * kernel.lanes)
    loop = kernel.loop
    out: list[Result | BlocksError | None] = [None] * len(params_list)
    ctxs: list[Context] = []
    index: list[int] = []
    for i, params in enumerate(params_list):
        try:
            ctx = Context.default(diagram)
            for path, value in (params or {}).items():
                ctx.set_parameter(path, value)
            if params:
                ctx.check_parameters()
            if inputs:
                ctx.inputs.update({k: np.asarray(v, dtype=float) for k, v in inputs.items()})
        except BlocksError as e:
            out[i] = e
            continue
        ctxs.append(ctx)
        index.append(i)
    times, hs, flags = grid(loop, t_final, cfg.dt)
    times, hs, flags, kept, report = with_switches(times, hs, flags, known_switches(diagram, ctxs, 0.0, t_final))
    n_cols = len(times)
    n = len(ctxs)
    nx, nz = loop.nx, loop.nz
    nup, ng, nrow = len(loop.updates), len(loop.guards), kernel.n_rows
    X0 = np.array([c.x for c in ctxs], dtype=float).reshape(n, nx)
    Z0 = np.array([c.z for c in ctxs], dtype=float).reshape(n, nz)
    P = kernel.run_constants(diagram, ctxs)  # the compiled step takes these in place of u and p
    _check_buffer(n * n_cols * (nrow + (nx + nz if record_states else 0)), n * n_cols, t_final - ctxs[0].t
                  if ctxs else t_final, cfg.dt, "batch_simulate")
    S = np.empty((n, n_cols, nrow))
    XS = np.empty((n, n_cols, nx)) if record_states else None
    ZS = np.empty((n, n_cols, nz)) if record_states else None
    x_last, z_last, x_bad = np.empty((n, nx)), np.empty((n, nz)), np.empty((n, nx))
    n_done, first_bad = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    term = _terminal_codes(loop)
    flags_c = np.ascontiguousarray(flags.T) if nup else np.zeros(1)  # one column of flags per sample
    args = dict(n_cols=n_cols, nx=nx, nz=nz, np_=P.shape[1], nup=nup, nrow=nrow, ng=ng, times=times, hs=hs,
                flags=flags_c, term=term, X0=X0, Z0=Z0, P=P, S=S, XS=XS, ZS=ZS, x_last=x_last, z_last=z_last,
                x_bad=x_bad, n_done=n_done, first_bad=first_bad)

    def call(r0: int, r1: int) -> int:
        abi.call(kernel.fn, abi.BATCH, r0=r0, r1=r1, **args)
        return r1 - r0

    t_run = _time.perf_counter()
    blocks_of_runs = [(a, min(a + runs_per_call, n)) for a in range(0, n, max(1, runs_per_call))]
    bar, own_bar = None, False
    if hasattr(progress, "update"):
        bar = progress
    elif progress:
        from tqdm.auto import tqdm
        bar, own_bar = tqdm(total=n, unit="run"), True
    workers = max(1, min(threads or os.cpu_count() or 1, len(blocks_of_runs) or 1))
    with ThreadPoolExecutor(workers) as pool:
        for done in pool.map(lambda ab: call(*ab), blocks_of_runs):
            if bar is not None:
                bar.update(done)
    if own_bar:
        bar.close()
    del args
    run_s = _time.perf_counter() - t_run
    info = {"compile_s": kernel.compile_s, "cached": kernel.cached, "run_s": run_s, "batch_runs": n,
            "lanes": kernel.lanes,
            "setup_s": t_run - started}
    for j, i in enumerate(index):
        out[i] = _assemble(kernel, cfg, ctxs[j], report, flags, S[j], None if XS is None else XS[j],
                           None if ZS is None else ZS[j], x_last[j], z_last[j], x_bad[j], int(n_done[j]),
                           int(first_bad[j]),
                           info, started, kept=kept)
    return out  # type: ignore[return-value]


def grid(loop: Any, t_final: float, h: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times from ``t0``, step lengths (0 after the last sample) and update flags, on the step grid."""
    n_steps = int(math.floor((t_final - t0) / h + 1e-9))
    rest = (t_final - t0) - n_steps * h
    times = t0 + h * np.arange(n_steps + 1)
    hs = np.full(n_steps, h)
    if rest > 1e-12 * max(1.0, abs(t_final)):
        times = np.append(times, t_final)
        hs = np.append(hs, rest)
    hs = np.append(hs, 0.0)
    flags = np.zeros((len(loop.updates), len(times)))
    for k, (period, offset, path, _) in enumerate(loop.updates):
        m = (times - offset) / period
        flags[k] = (np.abs(m - np.round(m)) * period <= 1e-9 * max(1.0, h)) & (m >= -1e-9)
        hits = offset + period * np.arange(0, int((t_final - offset) / period) + 1)
        hits = hits[hits >= t0 - 1e-12]
        if not np.all(np.abs((hits - t0) / h - np.round((hits - t0) / h)) <= 1e-6):
            raise SymbolicUnsupportedError(f"the compiled paths need update periods on the step grid; block "
                                           f"'{path}' samples every {period} s with dt = {h} s", block=path)
    return times, hs, flags


def known_switches(diagram: Any, ctxs: Sequence[Context], t0: float, t1: float) -> np.ndarray:
    """The known switch times in ``(t0, t1)`` of the blocks that declare them, for any of ``ctxs`` [s], sorted.

    A batch whose parameter sets move a switch cuts every run's steps at every set's switch
    times (a cut changes a smooth step by rounding only)."""
    from ..backend import NUMPY
    from ..block import LocalContext
    found: set[float] = set()
    for path, block in diagram.flat.leaves.items():
        fn = block.switch_times
        if fn is None:
            continue
        for ctx in ctxs:
            c = LocalContext(path, NUMPY, t0, p={n: (float(v) if np.ndim(v) == 0 else np.asarray(v))
                                                  for n, v in ctx.params.get(path, {}).items()})
            s = float(fn(c))
            while s < t1:
                found.add(s)
                c.t = s
                s = float(fn(c))
    return np.array(sorted(found))


def with_switches(times: np.ndarray, hs: np.ndarray, flags: np.ndarray, switches: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """The grid cut at the known switch times, as the interpreted fixed-step driver cuts its steps.

    A switch within the hit tolerance of a grid time is that grid time: the kernel gets the switch
    time there (the step starting there decides its modes at it), the result the grid time. Any
    other switch is a column of its own, without updates, that no result keeps.

    Returns
    -------
    times, hs, flags
        The kernel's columns (times, step lengths, update flags).
    kept : ndarray of bool or None
        Which columns are grid columns (None: all).
    report : ndarray
        The time each column reports.
    """
    if not len(switches):
        return times, hs, flags, None, times
    t0, t1 = float(times[0]), float(times[-1])
    tol = 1e-12 * max(1.0, abs(t1))
    report = times.copy()
    times = times.copy()
    extra = []
    for s in switches:
        j = int(np.searchsorted(times, s))
        near = [i for i in (j - 1, j) if 0 <= i < len(times) and abs(times[i] - s) <= tol]
        if near:
            times[near[0]] = max(times[near[0]], s)
        elif t0 + tol < s < t1 - tol:
            extra.append(s)
    if not extra:
        return times, hs, flags, None, report
    on = np.concatenate([np.ones(len(times), bool), np.zeros(len(extra), bool)])
    order = np.argsort(np.concatenate([report, extra]), kind="stable")
    kernel_t = np.concatenate([times, extra])[order]
    report = np.concatenate([report, extra])[order]
    on = on[order]
    new_hs = np.append(np.diff(report), 0.0)
    # a grid step left whole keeps its length h (what the kernel always took), a cut one the differences
    grid_h = np.concatenate([hs, np.zeros(len(extra))])[order]
    whole = on & np.append(on[1:], False)
    new_hs[whole] = grid_h[whole]
    new_flags = np.concatenate([flags, np.zeros((flags.shape[0], len(extra)))], axis=1)[:, order]
    return kernel_t, new_hs, new_flags, on, report


def run_context(kernel: BatchKernel, diagram: Any, ctx: Context, t_final: float, cfg: SolverConfig, *,
                record_states: bool = False, progress: bool = False) -> Result | BlocksError | SimulationInterrupted:
    """One run of the scalar kernel from ``ctx`` (its time, state and parameters): the fused path.

    A context whose ``updates_done_at`` is its time (a continued run) does not apply the updates of
    its start instant again. With ``progress`` the grid is run in about 200 calls, each continuing
    from the last (the updates of a call's first instant were applied by the call before), with the
    same arithmetic as one call; so it is with ``cfg.max_wall_time``, looked at between calls.
    ``cfg.max_steps`` runs that many steps; either limit returns a :class:`RunLimitError` carrying
    the result so far, as the interpreted drivers raise it. ``cfg.record_dt`` keeps the samples
    of the interpreted fixed-step driver. A long run is cut into calls of at least
    :data:`CALL_COLUMNS` columns, so that Ctrl-C (seen when a call returns) ends it with
    :class:`SimulationInterrupted` carrying the run so far.

    Returns
    -------
    Result or BlocksError or SimulationInterrupted
        As an entry of :func:`batch_simulate`, or the interrupted run.
    """
    if kernel.lanes != 1:
        raise ValueError("run_context needs the scalar kernel (batch_kernel(..., simd=False))")
    started = _time.perf_counter()
    with _HeldInterrupt() as held:  # Ctrl-C while the grid and buffers are made: the run stops after its first call
        return _run_context(kernel, diagram, ctx, t_final, cfg, record_states, progress, started, held)


class _HeldInterrupt:
    """Holds a Ctrl-C that comes before the compiled loop starts (Python's own SIGINT handler, main thread
    only); the loop then stops after its first call, with that call's samples, as for a Ctrl-C during it,
    so that a Ctrl-C during the set-up of a long run also returns the run so far."""

    def __init__(self) -> None:
        self.hit = False
        self._previous = None

    def __enter__(self) -> "_HeldInterrupt":
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._note)
        return self

    def _note(self, signum, frame) -> None:
        self.hit = True

    def release(self) -> None:
        """Python's handler back: from here on a Ctrl-C raises KeyboardInterrupt where it lands."""
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def __exit__(self, *exc) -> None:
        self.release()


def _run_context(kernel: BatchKernel, diagram: Any, ctx: Context, t_final: float, cfg: SolverConfig,
                 record_states: bool, progress: bool, started: float,
                 held: _HeldInterrupt) -> Result | BlocksError | SimulationInterrupted:
    loop = kernel.loop
    t0 = float(ctx.t)
    times, hs, flags = grid(loop, float(t_final), cfg.dt, t0)
    times, hs, flags, kept, report = with_switches(times, hs, flags, known_switches(diagram, [ctx], t0,
                                                                                   float(t_final)))
    nx, nz, nup, ng, nrow = loop.nx, loop.nz, len(loop.updates), len(loop.guards), kernel.n_rows
    if nup and abs(ctx.updates_done_at - t0) <= 1e-12 * max(1.0, abs(t0)):
        flags[:, 0] = 0.0
    n_cols = n_grid = len(times)
    if cfg.max_steps is not None and n_cols - 1 > cfg.max_steps:  # the interpreted drivers' limit: run that many
        n_cols = cfg.max_steps + 1
        times, hs, flags = times[:n_cols].copy(), hs[:n_cols].copy(), flags[:, :n_cols]
        report = report[:n_cols]
        kept = None if kept is None else kept[:n_cols]
        hs[-1] = 0.0
    limited = n_cols < n_grid
    P = kernel.run_constants(diagram, [ctx])
    _check_buffer(n_cols * (nrow + (nx + nz if record_states else 0)), n_cols, float(t_final) - t0, cfg.dt,
                  "the fused path")
    S = np.empty((n_cols, nrow))
    XS = np.empty((n_cols, nx)) if record_states else None
    ZS = np.empty((n_cols, nz)) if record_states else None
    x0 = np.array(ctx.x, dtype=float).ravel()
    z0 = np.array(ctx.z, dtype=float).ravel()
    x_last, z_last, x_bad = np.empty(nx), np.empty(nz), np.empty(nx)
    n_done, first_bad = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    term = _terminal_codes(loop)
    term_h = np.where(term > 0, term | 4, 0).astype(np.intc)  # codes + 4: column -1 of a call exists
    flags_c = np.ascontiguousarray(flags.T) if nup else np.zeros((n_cols, 1))
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=n_cols - 1, unit="step")
    # sorted(set()), not np.unique: that imports numpy.ma, a tenth of a warm start
    # the wall-time limit and Ctrl-C are looked at between calls: a long run is cut into calls of
    # CALL_COLUMNS columns or more (about 200 with a limit or a progress bar)
    calls = 200 if bar is not None or cfg.max_wall_time is not None else (n_cols - 1) // CALL_COLUMNS
    edges = (sorted(set(np.linspace(0, n_cols - 1, max(1, min(200, calls, n_cols - 1)) + 1).round()
                        .astype(int).tolist())) if n_cols > 1 else [0, 0])
    t_run = _time.perf_counter()
    n, bad, over, a = 0, -1, None, 0
    held.release()
    try:
        for a, b in zip(edges[:-1], edges[1:]):
            if cfg.max_wall_time is not None and a > 0 and _time.perf_counter() - started >= cfg.max_wall_time:
                over = "max_wall_time"
                break
            fl = flags_c[a:b + 1]
            if a > 0 and nup:  # the previous call applied the updates of this call's first instant
                fl = fl.copy()
                fl[0] = 0.0
            n_done[0] = -1  # stays so if Ctrl-C comes before the call
            # after the first call, the column before a call's first is there: the excursion test may use it
            abi.call(kernel.fn, abi.BATCH, r0=0, r1=1, n_cols=b - a + 1, nx=nx, nz=nz, np_=P.shape[1], nup=nup,
                     nrow=nrow, ng=ng, times=times[a:], hs=hs[a:], flags=fl, term=term_h if a > 0 else term,
                     X0=x0, Z0=z0, P=P,
                     S=S[a:], XS=None if XS is None else XS[a:], ZS=None if ZS is None else ZS[a:], x_last=x_last,
                     z_last=z_last, x_bad=x_bad, n_done=n_done, first_bad=first_bad)
            n = a + int(n_done[0])
            if held.hit:
                raise KeyboardInterrupt
            if first_bad[0] >= 0:
                bad = a + int(first_bad[0])
                break
            if n < b + 1 or (b > a and _terminal_crossed(kernel, S[b - 2:b + 1] if b >= 2 else S[b - 1:b + 1],
                                                         times[b - 2:b + 1] if b >= 2 else times[b - 1:b + 1],
                                                         term)):
                break  # a terminal event: the call stopped at it, or at its last instant
            x0, z0 = x_last.copy(), z_last.copy()
            if bar is not None:
                bar.update(int(b - a))
    except KeyboardInterrupt:  # a call that had started finished (C does not look at signals): keep it
        if n_done[0] >= 0:
            n = a + int(n_done[0])
        over = "interrupted"
    finally:
        if bar is not None:
            bar.close()
    info = {"compile_s": kernel.compile_s, "cached": kernel.cached, "run_s": _time.perf_counter() - t_run,
            "setup_s": t_run - started}
    out = _assemble(kernel, cfg, ctx, report, flags, S, XS, ZS, x_last, z_last, x_bad, n, bad, info, started,
                    engine="fused", kept=kept)
    if over is None and limited and n == n_cols and isinstance(out, Result) and out.status == "ok":
        over = "max_steps"
    if over == "interrupted":
        res = out.result if isinstance(out, BlocksError) else out
        res.status, res.message = "interrupted", "interrupted (Ctrl-C)"
        return SimulationInterrupted(f"interrupted (Ctrl-C) at t = {res.t[-1]:.9g} s of t_final = {t_final:g} s "
                                     f"after {n - 1} steps (fused path); the run so far is attached as err.result",
                                     time=float(res.t[-1]), result=res)
    if over is None or not isinstance(out, Result):
        return out
    what = (f"{n - 1} steps (max_steps={cfg.max_steps})" if over == "max_steps" else
            f"{_time.perf_counter() - started:.3g} s of wall time (max_wall_time={cfg.max_wall_time:g})")
    out.status, out.message = "error", f"stopped at {over}"
    return RunLimitError(f"the run stopped after {what} at t = {out.t[-1]:.9g} s of t_final = {t_final:g} s "
                         f"(fused path). The result so far is attached as err.result.", limit=over,
                         time=float(out.t[-1]), result=out)


def _check_buffer(n_values: int, n_steps: int, span: float, dt: float, where: str) -> None:
    """Refuse, before allocating, a buffer of every step that needs more than half of the machine's memory.

    The compiled loop writes every step's recorded signals and guards (``record_dt`` thins them after
    the run), so the interpreted driver's check of the kept samples is not enough here."""
    from ..sim.guards import memory_bytes
    need = 8.0 * n_values
    if need <= memory_bytes() / 2:
        return
    raise SolverConfigError(
        f"{where} keeps every one of the {n_steps} steps until the run ends ({need / 2**30:.1f} GiB), more than "
        f"half of this machine's memory: shorten the run (t_final = {span:g} s at dt = {dt:g} s) or split it, "
        f"record fewer signals (record=['block.port', ...]), or run it interpreted (fused=False) with record_dt, "
        f"which keeps only the recorded samples", parameter="t_final")


def _terminal_codes(loop: Any) -> np.ndarray:
    """Per guard, what the C driver stops on: 0 never (a witness), else direction + 2 (1 falling, 2 either, 3 rising)."""
    return np.array([(ev.direction + 2) if ev.terminal else 0 for _, ev, _ in loop.guards] or [0], dtype=np.intc)


def _terminal_crossed(kernel: BatchKernel, cols: np.ndarray, t: np.ndarray, term: np.ndarray) -> bool:
    """Whether a terminal guard crossed, or went through zero and back, in the step between the last two
    of the sample columns ``cols`` (two or three, at times ``t``): the C driver's rule."""
    ng = len(kernel.loop.guards)
    for g in range(ng):
        if term[g]:
            i = kernel.n_rows - ng + g
            a, b = cols[-2, i], cols[-1, i]
            rise, fall = a < 0 <= b and a != b, a > 0 >= b and a != b
            if (rise, rise or fall, fall)[3 - (int(term[g]) & 3)]:
                return True
            if len(cols) == 3 and excursion_time(t[:1], cols[:1, i], t[1], cols[1:2, i], t[2], cols[2:3, i]) is not None:
                return True
    return False


def _kept_columns(cfg: SolverConfig, n: int, kept: np.ndarray | None = None) -> slice | np.ndarray:
    """Indices of the ``n`` columns done that a result keeps: every ``record_dt / dt``-th and the last.

    The interpreted fixed-step driver's rule (samples on the grid ``t0 + k record_dt``, and the
    instant the run ended at), so both paths give the same samples. ``kept`` marks the grid
    columns among columns cut at known switch times (None: every column is one).
    """
    every = int(round(cfg.record_dt / cfg.dt)) if cfg.record_dt else 1
    if kept is not None:
        on = np.flatnonzero(kept[:n])
        keep = on[::every]
        if n and (not keep.size or keep[-1] != n - 1):
            keep = np.append(keep, n - 1)
        return keep
    if every == 1:
        return slice(0, n)  # a view: the batch's signals stay views into its one buffer
    keep = np.arange(0, n, every)
    if n and keep[-1] != n - 1:
        keep = np.append(keep, n - 1)
    return keep


def _assemble(kernel, cfg, ctx, times, flags, S, XS, ZS, x_last, z_last, x_bad, n, first_bad, info, started,
              engine="batch", kept=None):
    """One run's Result from its sample columns; ``engine`` ("batch", "fused") names the caller."""
    loop = kernel.loop
    t = times[:n]
    G = S[:n, kernel.n_rows - len(loop.guards):]
    events: list[EventRecord] = []
    stop_ev = None
    for k, (path, ev, _) in enumerate(loop.guards):
        a, b = G[:-1, k], G[1:, k]
        for i in np.flatnonzero(((a < 0) & (b >= 0) & (a != b)) | ((a > 0) & (b <= 0) & (a != b))):
            d = 1 if b[i] > a[i] else -1
            if ev.direction not in (0, d):
                continue
            te = t[i] + (t[i + 1] - t[i]) * a[i] / (a[i] - b[i])
            events.append(EventRecord(float(te), path, ev.name, d))
            if ev.terminal and i + 1 == n - 1 and first_bad < 0 and stop_ev is None:
                stop_ev = (events[-1], ev)
        # a guard through zero and back within a step: both roots of the parabola through three columns
        for i, t_up, t_back, d in excursions(t, G[:, k]):
            for te, dd in ((t_up, d), (t_back, -d)):
                if ev.direction in (0, dd):
                    events.append(EventRecord(float(te), path, ev.name, dd))
                    if ev.terminal and i + 1 == n - 1 and first_bad < 0 and stop_ev is None:
                        stop_ev = (events[-1], ev)
    events.sort(key=lambda e: e.time)
    if stop_ev is not None:
        events = [e for e in events if e.time <= stop_ev[0].time]
    keep = _kept_columns(cfg, n, kept)
    t = t[keep]
    m = len(t)
    signals = {name: S[keep, sl].reshape((m,) + shape) for name, (sl, shape) in kernel.signals.items()}
    if XS is not None:
        XS, ZS = XS[keep], ZS[keep]
    ctx = ctx.copy()
    ctx.t = float(t[-1])
    ctx.x[:] = x_last
    ctx.z[:] = z_last
    stats = {"steps": int(n - 1), "wall_time_s": _time.perf_counter() - started, "path": engine, **info}
    solver = dict(cfg.to_dict(), batch=True) if engine == "batch" else cfg.to_dict()
    res = Result(t.copy(), signals, events, ctx.parameter_dict(), solver, ctx, "ok", "", stats, XS, ZS)
    if len(loop.updates) and np.any(flags[:, n - 1] > 0.5):
        res.context.updates_done_at = float(t[-1])
    if first_bad >= 0:
        block = layout_of(ctx.diagram).nonfinite_block(x_bad)
        res.status, res.message = "error", "non-finite state"
        return NonFiniteError(f"non-finite state in block '{block}' at t = {times[first_bad]:.9g} s ({engine} path); "
                              f"the result up to the last finite state is attached as err.result",
                              time=float(times[first_bad]), result=res, block=block)
    if stop_ev is not None:
        rec, spec = stop_ev
        if spec.error:
            res.status, res.message = "error", spec.error
            return terminal_event_error(spec, f"{spec.error} (event '{rec.name}' of block '{rec.block}' at "
                                        f"t = {rec.time:.9g} s, {engine} path)", time=rec.time, result=res,
                                        block=rec.block)
        res.status, res.message = "terminated", f"terminal event '{rec.block}.{rec.name}'"
    return res
