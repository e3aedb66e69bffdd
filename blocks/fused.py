"""The fused simulation path: the whole fixed-step loop as one compiled CasADi function.

The step of :func:`blocks.symbolic.fuse`'s closed loop (discrete updates due
at the step's start, then one RK4 or Euler step) is accumulated over a chunk
of steps with ``Function.mapaccum``, generated as C by CasADi, compiled with
the system C compiler and cached on disk under a hash of the source, so a
second run (another process, another parameter set) only loads the library.
Parameters are inputs of the compiled function: changing them needs no
recompilation.

Differences from the interpreted path (documented, tested):
* events with a reset map are not supported (:class:`SymbolicUnsupportedError`);
* terminal events and non-finite states are detected at step resolution after
  each chunk; witness events are located by linear interpolation of the guard.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import time as _time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .context import layout_of
from .errors import BlocksError, NonFiniteError, SymbolicUnsupportedError, TerminalEventError
from .result import EventRecord, Result
from .symbolic import FusedSystem, fuse

__all__ = ["compiled_stepper", "simulate_fused", "cache_dir", "compile_function", "generate_c"]

CHUNK = 1000


# Flags that change no result: errno is never read (lets gcc inline sqrt); CasADi's helpers
# (casadi_sq, ...) are exported, and without -fno-semantic-interposition each call goes through the PLT.
NEUTRAL_FLAGS = ("-fno-math-errno", "-fno-semantic-interposition")


def cache_dir() -> Path:
    """Folder of compiled functions: ``$BFNN_CACHE`` or ``~/.cache/bfnn-cosim``."""
    root = os.environ.get("BFNN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "bfnn-cosim")
    p = Path(root)
    p.mkdir(parents=True, exist_ok=True)
    return p


def generate_c(fn: Any) -> str:
    """C source of CasADi Function ``fn`` (CasADi's code generator writes into the working folder)."""
    name = fn.name()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fn)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg.generate()
        finally:
            os.chdir(cwd)
        return _nan_propagating(Path(tmp, f"{name}.c").read_text())


def _nan_propagating(src: str) -> str:
    """C99 fmax/fmin return the other argument for a NaN; numpy's maximum/minimum return NaN.

    The compiled paths must stop on a NaN where the interpreted engine does, so the generated
    helpers are rewritten to propagate it.
    """
    for fn in ("fmax", "fmin"):
        src = src.replace(f"  return {fn}(x, y);\n", f"  return (x != x || y != y) ? x + y : {fn}(x, y);\n")
    return src


def compile_function(fn: Any, flags: tuple[str, ...] | None = None) -> tuple[Any, dict[str, Any]]:
    """Generate C for CasADi Function ``fn``, compile it (cached by source hash) and load it.

    ``flags`` default to ``-O2``, and to ``-O1`` for functions of more than 5000
    instructions: on those gcc's -O2 takes minutes and, measured here, gives no faster code.
    ``-fno-math-errno -fno-semantic-interposition`` are always added (neither changes a result).

    Returns
    -------
    (casadi.Function, info)
        ``info`` holds ``compile_s`` (0 when loaded from the cache), ``cached`` and ``library``.
    """
    name = fn.name()
    if flags is None:
        try:
            size = fn.n_instructions()
        except RuntimeError:  # a Map or MapAccum: size of the function it repeats
            size = fn.n_nodes() if hasattr(fn, "n_nodes") else 0
        flags = ("-O1",) if size > 5000 else ("-O2",)
    flags = flags + NEUTRAL_FLAGS
    src = generate_c(fn).encode()
    cc = os.environ.get("CC", "cc")
    key = hashlib.sha256(src + " ".join((cc,) + flags).encode() + ca.__version__.encode()).hexdigest()[:20]
    lib = cache_dir() / f"{name}_{key}.so"
    info: dict[str, Any] = {"library": str(lib), "cached": lib.exists(), "compile_s": 0.0}
    if not lib.exists():
        if shutil.which(cc) is None:
            raise BlocksError(f"no C compiler '{cc}' found for the fused path; install one (gcc) or set CC")
        t0 = _time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            c_file = Path(tmp, f"{name}.c")
            c_file.write_bytes(src)
            out = Path(tmp, "lib.so")
            proc = subprocess.run([cc, *flags, "-fPIC", "-shared", str(c_file), "-o", str(out), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise BlocksError(f"compiling the fused function failed ({cc}):\n{proc.stderr[-4000:]}")
            tmp_lib = lib.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(out, tmp_lib)
            os.replace(tmp_lib, lib)  # atomic: concurrent processes never load a half-written library
        info["compile_s"] = _time.perf_counter() - t0
    return ca.external(name, str(lib)), info


def _step_function(fs: FusedSystem, method: str) -> Any:
    """(x, z, t, h, flags, u, p) -> (x_next, z_next, signals and guards at t after the updates)."""
    x, z, u, p, t = fs.x, fs.z, fs.u, fs.p, fs.t
    h = ca.SX.sym("h")
    n_up = len(fs.updates)
    flags = ca.SX.sym("flags", n_up)
    # all updates due at t see the values before any of them (Drake semantics)
    z_after = z
    if n_up:
        pieces = [z[i] for i in range(z.numel())]
        z_slots = layout_of(fs.diagram).z_slots
        for k, (_, _, path, znew) in enumerate(fs.updates):
            s = z_slots[path]
            for i in range(s.start, s.stop):
                pieces[i] = ca.if_else(flags[k] > 0.5, znew[i], pieces[i])
        z_after = ca.vertcat(*pieces)
    f = ca.Function("rhs", [t, x, z, u, p], [fs.xdot])
    if method == "euler":
        x_next = x + h * f(t, x, z_after, u, p)
    else:
        k1 = f(t, x, z_after, u, p)
        k2 = f(t + h / 2, x + h / 2 * k1, z_after, u, p)
        k3 = f(t + h / 2, x + h / 2 * k2, z_after, u, p)
        k4 = f(t + h, x + h * k3, z_after, u, p)
        x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    sig = ca.Function("sig", [t, x, z, u, p], [ca.vertcat(ca.vertcat(*fs.signals.values()) if fs.signals
                                                          else ca.SX(0, 1),
                                                          ca.vertcat(*[g for _, _, g in fs.guards]) if fs.guards
                                                          else ca.SX(0, 1))])
    out = sig(t, x, z_after, u, p)
    # the signals and the first RK4 stage are evaluated at the same point: merge what they share
    outs = ca.cse([x_next, z_after, out]) if hasattr(ca, "cse") else [x_next, z_after, out]
    return ca.Function("step", [x, z, t, h, flags, u, p], outs)


def compiled_stepper(diagram: Any, method: str = "rk4", chunk: int = CHUNK, context: Any = None,
                     signals: tuple[tuple[str, str], ...] | None = None):
    """Compile (or load) the chunk function of ``diagram``; returns ``(fs, fn, info, layout, constants)``.

    ``fn(x, z, t_row, h_row, flag_rows, e_rows) -> (X_next, Z_after, S)`` runs ``chunk`` steps, where
    ``e = constants(u, p)`` are the loop's parameter-only subexpressions (evaluated once per run):
    ``X_next`` holds the state after each step, ``Z_after`` the discrete state after the updates at
    each step's start, and ``S`` the chosen signals (leaf output refs; default all) and the event
    guards at each step's start. Signals nobody records are not computed. ``layout`` maps each chosen
    ref to its rows of ``S`` (the guards follow them).
    """
    fs = fuse(diagram, context)
    for path, ev, _ in fs.guards:
        if ev.reset is not None:
            raise SymbolicUnsupportedError(
                f"event '{ev.name}' of block '{path}' has a reset map, which the fused path does not support; "
                f"run with fused=False", block=path)
    refs = tuple(diagram.flat.order) if signals is None else tuple(dict.fromkeys(signals))
    cache = getattr(diagram, "_compiled", {})
    key = (method, chunk, refs)
    rows: list[int] = []
    layout: dict[tuple[str, str], slice] = {}
    for ref in refs:
        sl = fs.signal_slices[f"{ref[0]}.{ref[1]}"]
        layout[ref] = slice(len(rows), len(rows) + sl.stop - sl.start)
        rows += list(range(sl.start, sl.stop))
    n_sig = sum(e.numel() for e in fs.signals.values())
    rows += [n_sig + g for g in range(len(fs.guards))]
    if key in cache:
        fn, info, constants = cache[key]
        return fs, fn, dict(info, cached=True, compile_s=0.0), layout, constants
    step = _step_function(fs, method)
    x, z = ca.SX.sym("x", fs.x.numel()), ca.SX.sym("z", fs.z.numel())
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    fl = ca.SX.sym("fl", len(fs.updates))
    u, p = ca.SX.sym("u", fs.u.numel()), ca.SX.sym("p", fs.p.numel())
    xn, zn, s = step(x, z, t, h, fl, u, p)
    sel = s[rows] if rows else ca.SX(0, 1)
    xn, zn, sel = ca.cse([xn, zn, sel])
    # what depends on parameters and constant inputs only (m l lc, (m1 + m2) g, ...) is computed once
    # per run, not at every RK4 stage: the compiled step takes those values as its last input
    (xn, zn, sel), symbols, parametric = _parametric_parts([xn, zn, sel], ca.vertcat(u, p))
    e = ca.vertcat(*symbols) if symbols else ca.SX(0, 1)
    constants = ca.Function("constants", [u, p], [ca.vertcat(*parametric) if parametric else ca.SX(0, 1)])
    wrapped = ca.Function("wstep", [x, z, t, h, fl, e], [xn, zn, sel])
    acc = wrapped.mapaccum("fused_chunk", chunk, 2)  # accumulated x and z come stacked over the chunk
    fn, info = compile_function(acc, ("-O1",) if wrapped.n_instructions() > 5000 else ("-O2",))
    cache[key] = (fn, info, constants)
    diagram._compiled = cache
    return fs, fn, info, layout, constants


def _parametric_parts(exprs: list[Any], par: Any) -> tuple[list[Any], list[Any], list[Any]]:
    """``casadi.extract_parametric`` with every extracted value written in ``par`` alone.

    CasADi 3.8.2 may return a parametric value in terms of symbols extracted before it (seen when
    one parameter-only argument feeds several call nodes, as the RK4 stages calling one network
    function do); substituting forward until none is left gives values of the parameters only.
    """
    out, symbols, parametric = ca.extract_parametric(exprs, par, {"extract_trivial": True})
    if symbols:
        sym = ca.vertcat(*symbols)
        vals = ca.vertcat(*parametric)
        for _ in range(len(symbols)):
            if not ca.depends_on(vals, sym):
                break
            vals = ca.substitute(vals, sym, vals)
        if ca.depends_on(vals, sym):
            raise BlocksError("could not separate the parameter-only parts of the fused step")
        parametric = [vals[i] for i in range(vals.numel())]
    return out, symbols, parametric


def simulate_fused(diagram, ctx, t_final, cfg, record, record_states, inputs, progress) -> Result:
    """Run the fused path (called by :func:`blocks.simulate` with ``fused=True``)."""
    if inputs:
        bad = [k for k, v in inputs.items() if callable(v)]
        if bad:
            raise SymbolicUnsupportedError(f"diagram input '{bad[0]}' is a function of time; the fused path takes "
                                           f"constant inputs (use a source block inside the diagram)", port=bad[0])
        ctx.inputs.update(inputs)
    started = _time.perf_counter()
    from .recorder import resolve_signals
    chosen = resolve_signals(diagram, record)
    fs, fn, info, layout, constants = compiled_stepper(diagram, cfg.solver, CHUNK, ctx, tuple(chosen.values()))
    wall_compile = _time.perf_counter() - started
    h = cfg.dt
    t0 = ctx.t
    n_steps = int(math.floor((t_final - t0) / h + 1e-9))
    rest = (t_final - t0) - n_steps * h
    times = t0 + h * np.arange(n_steps + 1)
    steps_h = np.full(n_steps, h)
    if rest > 1e-12 * max(1.0, abs(t_final)):
        times = np.append(times, t_final)
        steps_h = np.append(steps_h, rest)
    n_total = len(steps_h)
    # update flags per step, decided numerically at build time (sample hits on the grid)
    n_up = len(fs.updates)
    flags = np.zeros((n_up, n_total + 1))
    for k, (period, offset, _, _) in enumerate(fs.updates):
        m = (times - offset) / period
        hit = (np.abs(m - np.round(m)) * period <= 1e-9 * max(1.0, h)) & (m >= -1e-9)
        flags[k, :] = hit
        off_grid = offset + period * np.arange(0, int((t_final - offset) / period) + 1)
        off_grid = off_grid[off_grid >= t0 - 1e-12]
        if not np.all(np.abs((off_grid - t0) / h - np.round((off_grid - t0) / h)) <= 1e-6):
            raise SymbolicUnsupportedError(f"the fused path needs update periods on the step grid; block "
                                           f"'{fs.updates[k][2]}' samples every {period} s with dt = {h} s",
                                           block=fs.updates[k][2])
    if n_up and abs(ctx.updates_done_at - t0) <= 1e-12 * max(1.0, abs(t0)):
        flags[:, 0] = 0.0  # continued run: z already holds the updates of the start instant
    # evaluate into preallocated numpy memory (CasADi's buffer API): converting DM results costs more
    # than the compiled loop itself. A C-order (steps, n) array is CasADi's column-major (n, steps).
    nx, nz = fs.x.numel(), fs.z.numel()
    n_sig = sum(sl.stop - sl.start for sl in layout.values()) + len(fs.guards)
    n_chunks = int(math.ceil(n_total / CHUNK)) if n_total else 0
    rows = n_chunks * CHUNK
    X_all, Z_all, S_all = np.zeros((rows, nx)), np.zeros((rows, nz)), np.zeros((rows, n_sig))
    x_acc, z_acc = np.zeros((CHUNK, nx)), np.zeros((CHUNK, nz))
    x_in, z_in = np.array(ctx.x, dtype=float), np.array(ctx.z, dtype=float)
    tt, hh, ff = np.zeros(CHUNK), np.zeros(CHUNK), np.zeros((CHUNK, n_up))
    # the map takes the parameter-only values once per step of the chunk
    e_in = np.tile(np.array(constants(fs.u0, fs.p0), dtype=float).ravel(), (CHUNK, 1))
    buf, trigger = fn.buffer()
    for i, arr in enumerate((x_in, z_in, tt, hh, ff, e_in)):
        buf.set_arg(i, memoryview(arr))
    buf.set_res(0, memoryview(x_acc))
    buf.set_res(1, memoryview(z_acc))
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=n_chunks, unit="chunk")
    t_run = _time.perf_counter()
    n_done_steps = 0
    for c in range(n_chunks):
        a = c * CHUNK
        b = min(a + CHUNK, n_total)
        n = b - a
        tt[:n] = times[a:b]; hh[:n] = steps_h[a:b]; ff[:n] = flags[:, a:b].T
        if n < CHUNK:  # pad with zero-length steps that change nothing
            tt[n:] = times[b] if b < len(times) else times[-1]
            hh[n:] = 0.0
            ff[n:] = 0.0
        buf.set_res(2, memoryview(S_all[a:a + CHUNK]))
        X_all[a] = x_in  # the state before each step: the chunk's start, then the accumulated states
        trigger()
        X_all[a + 1:a + CHUNK] = x_acc[:-1]
        Z_all[a:a + CHUNK] = z_acc
        x_in[:] = x_acc[-1]
        z_in[:] = z_acc[-1]
        n_done_steps = b
        Xc = X_all[a:b]
        if not np.all(np.isfinite(x_in)) or not np.all(np.isfinite(Xc)):
            break
        if fs.guards and _terminal_crossed(fs, S_all[max(a - 1, 0):b].T, n_sig - len(fs.guards)):
            break
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    x, z = x_in, z_in
    X_parts = [X_all[:n_done_steps].T]
    Z_parts = [Z_all[:n_done_steps].T]
    S_parts = [S_all[:n_done_steps].T]
    run_s = _time.perf_counter() - t_run
    # final sample: signals at t_final after the updates due there
    X = np.hstack(X_parts + [x.reshape(-1, 1)])
    n_done = X.shape[1]
    t_rec = times[:n_done]
    fin_flags = flags[:, n_done - 1:n_done] if n_up else np.zeros((0, 1))
    _, z_fin, S_fin = _step_once(fs, x, z, t_rec[-1], fin_flags.ravel())
    S_fin = _select(fs, S_fin, layout)
    Z = np.hstack(Z_parts + [z_fin.reshape(-1, 1)])
    S = np.hstack(S_parts + [S_fin.reshape(-1, 1)])
    res = _assemble(diagram, ctx, fs, cfg, chosen, layout, record_states, t_rec, X, Z, S, info, wall_compile,
                    run_s, started)
    n_last = len(res.t) - 1
    if n_up and np.any(flags[:, n_last] > 0.5):
        res.context.updates_done_at = float(res.t[-1])
    return res


def _step_once(fs, x, z, t, flags):
    step = getattr(fs, "_step_once_fn", None)
    if step is None:
        step = _step_function(fs, "euler")
        fs._step_once_fn = step
    xn, zn, s = step(x, z, t, 0.0, flags, fs.u0, fs.p0)
    return np.array(xn).ravel(), np.array(zn).ravel(), np.array(s).ravel()


def _select(fs, s_all: np.ndarray, layout) -> np.ndarray:
    """The chosen signals and the guards out of a full signal vector (layout order)."""
    parts = [s_all[fs.signal_slices[f"{r[0]}.{r[1]}"]] for r in layout]
    n_sig = sum(e.numel() for e in fs.signals.values())
    parts.append(s_all[n_sig:])
    return np.concatenate(parts)


def _terminal_crossed(fs, S, n_sig: int) -> bool:
    G = S[n_sig:, :]
    for k, (_, ev, _) in enumerate(fs.guards):
        if ev.terminal and _first_crossing(G[k], ev.direction) is not None:
            return True
    return False


def _first_crossing(g: np.ndarray, direction: int):
    a, b = g[:-1], g[1:]
    rise = (a < 0) & (b >= 0) & (a != b)
    fall = (a > 0) & (b <= 0) & (a != b)
    mask = rise if direction > 0 else fall if direction < 0 else rise | fall
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _assemble(diagram, ctx, fs, cfg, chosen, layout, record_states, t, X, Z, S, info, wall_compile, run_s,
              started):
    n_sig = sum(sl.stop - sl.start for sl in layout.values())
    G = S[n_sig:, :]
    events: list[EventRecord] = []
    stop_at, stop_ev = None, None
    for k, (path, ev, _) in enumerate(fs.guards):
        g = G[k]
        a, b = g[:-1], g[1:]
        for i in np.flatnonzero(((a < 0) & (b >= 0) & (a != b)) | ((a > 0) & (b <= 0) & (a != b))):
            d = 1 if b[i] > a[i] else -1
            if ev.direction not in (0, d):
                continue
            te = t[i] + (t[i + 1] - t[i]) * a[i] / (a[i] - b[i])
            events.append(EventRecord(float(te), path, ev.name, d))
            if ev.terminal and (stop_at is None or i + 1 < stop_at):
                stop_at, stop_ev = i + 1, events[-1]
    events.sort(key=lambda e: e.time)
    bad = np.flatnonzero(~np.all(np.isfinite(X), axis=0))
    first_bad = int(bad[0]) if bad.size else None
    n = len(t)
    if first_bad is not None:
        n = first_bad
    if stop_at is not None:
        n = min(n, stop_at + 1)
        events = [e for e in events if e.time <= stop_ev.time]
    out: dict[str, np.ndarray] = {}
    for name, ref in chosen.items():
        sl = layout[ref]
        shape = diagram.flat.leaves[ref[0]].output_ports[ref[1]].shape
        out[name] = S[sl, :n].T.reshape((n,) + tuple(shape))
    ctx = ctx.copy()
    ctx.t = float(t[n - 1])
    ctx.x[:] = X[:, n - 1]
    ctx.z[:] = Z[:, n - 1]
    stats = {"steps": int(n - 1), "wall_time_s": _time.perf_counter() - started, "run_s": run_s,
             "compile_s": info.get("compile_s", 0.0), "setup_s": wall_compile, "cached": info.get("cached")}
    res = Result(t[:n].copy(), out, events, ctx.parameter_dict(), cfg.to_dict(), ctx, "ok", "", stats)
    if record_states:
        res.x = X[:, :n].T.copy()
        res.z = Z[:, :n].T.copy()
    if first_bad is not None and (stop_at is None or first_bad <= stop_at):
        lay_paths = _bad_block(diagram, X[:, first_bad])
        res.status, res.message = "error", "non-finite state"
        raise NonFiniteError(f"non-finite state in block '{lay_paths}' at t = {t[first_bad]:.9g} s (fused path); "
                             f"the result up to the last finite state is attached as err.result",
                             time=float(t[first_bad]), result=res, block=lay_paths)
    if stop_at is not None:
        spec = next(ev for path, ev, _ in fs.guards if ev.name == stop_ev.name and path == stop_ev.block)
        if spec.error:
            res.status, res.message = "error", spec.error
            raise TerminalEventError(f"{spec.error} (event '{stop_ev.name}' of block '{stop_ev.block}' at "
                                     f"t = {stop_ev.time:.9g} s, fused path)", time=stop_ev.time, result=res,
                                     block=stop_ev.block)
        res.status, res.message = "terminated", f"terminal event '{stop_ev.block}.{stop_ev.name}'"
    return res


def _bad_block(diagram, x):
    for path, s in layout_of(diagram).x_slots.items():
        if not np.all(np.isfinite(x[s.start:s.stop])):
            return path
    return None
