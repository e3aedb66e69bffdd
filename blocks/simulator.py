"""``blocks.simulate``: one entry point for fixed-step, adaptive and fused runs.

Semantics
---------
* Periodic discrete updates fire at ``offset + k period``, the first at
  ``offset`` (0 by default, so at the start time). All updates due at one
  instant see the values from before any of them; outputs are recomputed
  afterwards and the continuous integrator restarts.
* Events are zero crossings of a block's guard in the declared direction,
  located to ``event_tol`` by root finding. An event with a reset map or
  marked terminal ends the step at the event time (fixed-step solvers split
  the step there and return to their grid); an event without either is a
  witness: its time is recorded and the trajectory is not changed.
* Recorded samples are taken after the updates at their instant.
* A non-finite state stops the run with :class:`NonFiniteError` naming the
  block; a block function that raises stops it with :class:`BlockRuntimeError`.
  Either way the result so far is attached to the error as ``err.result``.
"""

from __future__ import annotations

import math
import time as _time
from typing import Any, Callable, Sequence

import numpy as np

from .context import Context, layout_of
from .errors import (BlockRuntimeError, BlocksError, NonFiniteError, SimulationError, SolverConfigError,
                     TerminalEventError)
from .evaluator import Evaluator
from .recorder import Recorder, resolve_signals
from .result import EventRecord, Result
from .solver_config import SolverConfig

__all__ = ["simulate"]


class _Stop(Exception):
    """Internal: a terminal event ended the run."""

    def __init__(self, record: EventRecord, error: str | None) -> None:
        self.record = record
        self.error = error


class _NonFinite(Exception):
    def __init__(self, t: float) -> None:
        self.t = t


def simulate(diagram: Any, t_final: float, *, solver: str = "rk4", dt: float | None = None,
             rtol: float = 1e-6, atol: float = 1e-9, max_step: float = float("inf"),
             record: Sequence[str] | None = None, record_dt: float | None = None,
             record_states: bool = False, context: Context | None = None,
             params: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None,
             fused: bool = False, event_tol: float = 1e-12, progress: bool = False,
             config: SolverConfig | None = None) -> Result:
    """Simulate ``diagram`` from the context's time to ``t_final``.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    t_final : float
        End time [s].
    solver : {"rk4", "euler", "rk45", "dop853", "radau", "bdf", "lsoda"}
        Integration method (see :class:`SolverConfig`).
    dt : float, optional
        Fixed step [s] (fixed-step solvers; default 1e-3).
    rtol, atol, max_step : float
        Adaptive-solver controls.
    record : list of str, optional
        Output port paths to keep (``"plant.y"``); default: every output.
        Only recorded signals cost memory.
    record_dt : float, optional
        Sample interval of the recording [s].
    record_states : bool
        Also keep the flat state vectors (``result.x``, ``result.z``).
    context : Context, optional
        Start from this context (time, states, parameters); default: the
        diagram's default context. It is not modified.
    params : dict, optional
        Parameter overrides ``{"plant.k": 2.0}`` applied to a copy of the context.
    inputs : dict, optional
        Values of top-level diagram inputs: constants or functions of time.
    fused : bool
        Run through one compiled CasADi function (fixed step only, symbolic blocks only).
    event_tol : float
        Event location tolerance [s].
    progress : bool
        Show a progress bar (tqdm).
    config : SolverConfig, optional
        A complete configuration; overrides the solver keywords above.

    Returns
    -------
    Result
        Signals, times, events, final context, parameters and solver settings.

    Raises
    ------
    NonFiniteError, BlockRuntimeError, TerminalEventError
        with ``.result`` holding what was computed.
    """
    cfg = config or SolverConfig(solver=solver, dt=dt, rtol=rtol, atol=atol, max_step=max_step,
                                 record_dt=record_dt, event_tol=event_tol, fused=fused)
    ctx = (context.copy() if context is not None else Context.default(diagram))
    if context is not None and context.diagram is not diagram:
        raise SolverConfigError("the context was created for another diagram", parameter="context")
    for path, value in (params or {}).items():
        ctx.set_parameter(path, value, _reinit=context is None)
    if params:
        ctx.check_parameters()
    if inputs:
        unknown = set(inputs) - set(diagram.input_ports)
        if unknown:
            from .errors import UnknownNameError, suggest
            name = sorted(unknown)[0]
            raise UnknownNameError(f"diagram has no input '{name}'" + suggest(name, diagram.input_ports)
                                   + f" (inputs: {sorted(diagram.input_ports) or 'none'})", port=name)
    t_final = float(t_final)
    if not t_final >= ctx.t:
        raise SolverConfigError(f"t_final ({t_final}) is before the start time ({ctx.t})", parameter="t_final")
    if cfg.fused:
        from .fused import simulate_fused
        return simulate_fused(diagram, ctx, t_final, cfg, record, record_states, inputs, progress)
    runner = _FixedStep if cfg.fixed_step else _Adaptive
    return runner(diagram, ctx, t_final, cfg, record, record_states, inputs, progress).run()


class _Run:
    """State shared by both drivers: evaluator, recorder, events, error handling."""

    def __init__(self, diagram, ctx, t_final, cfg, record, record_states, inputs, progress):
        self.diagram = diagram
        self.ctx = ctx
        self.t0 = float(ctx.t)
        self.t_final = t_final
        self.cfg = cfg
        self.signals = resolve_signals(diagram, record)
        self.ev = Evaluator(diagram, ctx, inputs, record=set(self.signals.values()))
        span = t_final - self.t0
        if cfg.fixed_step:
            step = cfg.record_dt or cfg.dt
            cap = int(span / step + 2.5)
        else:
            cap = int(span / cfg.record_dt + 2.5) if cfg.record_dt else 1024
        self.rec = Recorder(self.ev, self.signals, cap, record_states)
        self.events: list[EventRecord] = []
        self.X = np.array(ctx.x, dtype=float, copy=True)
        self.nx = self.X.size
        self.D = np.zeros(self.nx)
        self.n_steps = 0
        self.n_evals = 0
        self.progress = _progress_bar(progress, self.t0, t_final)
        self.wall = 0.0
        self.hit_counters = [0] * len(self.ev.update_list)
        self.tol = 1e-12 * max(1.0, abs(t_final))

    # -- helpers ---------------------------------------------------------------
    def eval_all(self, t: float, X: np.ndarray, D: np.ndarray) -> None:
        np.copyto(self.ev.E, X)
        self.ev.eval_all(t, D)
        self.n_evals += 1

    def next_hit(self) -> float:
        best = math.inf
        for k, (_, up) in enumerate(self.ev.update_list):
            best = min(best, up.offset + self.hit_counters[k] * up.period)
        return best

    def do_updates(self, t: float) -> bool:
        """Apply the updates due at ``t`` (outputs must be current); True if the discrete state changed."""
        if abs(t - self.ctx.updates_done_at) <= self.tol:  # a continued run: z already holds them
            for k, (_, up) in enumerate(self.ev.update_list):
                self.hit_counters[k] = int(math.floor((t - up.offset) / up.period + 1e-9)) + 1
            return False
        due = []
        for k, (_, up) in enumerate(self.ev.update_list):
            hit = up.offset + self.hit_counters[k] * up.period
            if abs(hit - t) <= self.tol:
                due.append(k)
                self.hit_counters[k] += 1
            elif hit < t - self.tol:  # started in the middle of a schedule: skip past hits
                self.hit_counters[k] = max(self.hit_counters[k],
                                           int(math.ceil((t - up.offset) / up.period - 1e-9)))
                if abs(up.offset + self.hit_counters[k] * up.period - t) <= self.tol:
                    due.append(k)
                    self.hit_counters[k] += 1
        if due:
            changed = self.ev.apply_updates(due)
            self.updates_done_at = t
            return changed
        return False

    MAX_EVENTS_PER_INSTANT = 100

    def fire(self, t: float, k: int, direction: int) -> None:
        """Record event ``k`` at ``t``; apply its reset; raise _Stop if terminal."""
        path, spec = self.ev.event_list[k]
        # a reset that keeps re-triggering at one instant (Zeno behaviour) would hang the run
        if abs(t - getattr(self, "_burst_t", -math.inf)) <= 1e-12 * max(1.0, abs(t)):
            self._burst_n += 1
            if self._burst_n > self.MAX_EVENTS_PER_INSTANT:
                raise SimulationError(
                    f"more than {self.MAX_EVENTS_PER_INSTANT} events at t = {t:.12g} s (event '{spec.name}' of "
                    f"block '{path}' keeps firing): Zeno behaviour; stop the run before it (t_final) or add a "
                    f"terminal event", time=t, result=self.result("error", "Zeno"), block=path)
        else:
            self._burst_t, self._burst_n = t, 1
        rec = EventRecord(float(t), path, spec.name, int(direction))
        self.events.append(rec)
        if spec.reset is not None:
            self.ev.apply_reset(k)
        if spec.terminal:
            raise _Stop(rec, spec.error)

    def check_finite(self, t: float, X: np.ndarray) -> None:
        if not math.isfinite(float(np.add.reduce(X))):
            raise _NonFinite(t)

    def _check_recorded_outputs(self) -> None:
        """A recorded output that became NaN or infinite (without a state doing so) still stops the run."""
        rec = self.rec
        for name, buf in zip(rec.names, rec.bufs):
            flat = buf[: rec.n].reshape(rec.n, -1)
            bad = ~np.all(np.isfinite(flat), axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                t_bad = float(rec.t[k])
                block = self.signals[name][0]
                res = self.result("error", f"output '{name}' is not finite")
                raise NonFiniteError(f"non-finite value in block '{block}' at t = {t_bad:.9g} s: output "
                                     f"'{name}' = {flat[k].tolist()}; the result is attached as err.result",
                                     time=t_bad, result=res, block=block, port=self.signals[name][1])

    def result(self, status: str = "ok", message: str = "") -> Result:
        ctx = self.ctx
        ctx.t = float(self.t)
        ctx.x[:] = self.X
        ctx.z[:] = self.ev.Z
        if abs(getattr(self, "updates_done_at", -math.inf) - ctx.t) <= self.tol:
            ctx.updates_done_at = ctx.t
        res = Result(self.rec.times(), self.rec.signals(), list(self.events), ctx.parameter_dict(),
                     self.cfg.to_dict(), ctx, status, message,
                     {"steps": self.n_steps, "evaluations": self.n_evals, "wall_time_s": self.wall})
        if self.rec.record_states:
            res.x = self.rec.x[: self.rec.n].copy()
            res.z = self.rec.z[: self.rec.n].copy()
        return res

    def run(self) -> Result:
        started = _time.perf_counter()
        self.t = self.t0
        try:
            self.ev.start(self.ctx)
            try:
                self._run()
                self._check_recorded_outputs()
                status, message = "ok", ""
            except _Stop as stop:
                self.wall = _time.perf_counter() - started
                if stop.error is not None:
                    res = self.result("error", stop.error)
                    raise TerminalEventError(
                        f"{stop.error} (event '{stop.record.name}' of block '{stop.record.block}' at "
                        f"t = {stop.record.time:.9g} s)", time=stop.record.time, result=res,
                        block=stop.record.block) from None
                status, message = "terminated", f"terminal event '{stop.record.block}.{stop.record.name}'"
            except _NonFinite as nf:
                self.wall = _time.perf_counter() - started
                np.copyto(self.ev.E, self.X if np.all(np.isfinite(self.X)) else self.last_good)
                block, why = self.ev.diagnose(nf.t)
                t_bad = nf.t
                res = self.result("error", why)
                where = f"block '{block}'" if block else "the diagram"
                raise NonFiniteError(f"non-finite value in {where} at t = {t_bad:.9g} s: {why}. The result up "
                                     f"to the last finite state is attached as err.result; check the block's "
                                     f"parameters, reduce the step, or use a stiff solver.",
                                     time=t_bad, result=res, block=block) from None
            except SimulationError:
                raise
            except BlocksError as e:
                self.wall = _time.perf_counter() - started
                res = self.result("error", str(e))
                e.time = self.t  # type: ignore[attr-defined]
                e.result = res  # type: ignore[attr-defined]
                raise
            except Exception as e:  # a block function raised: name it
                self.wall = _time.perf_counter() - started
                hit = self.ev.locate_exception(e)
                if hit is not None:
                    block, what, t_fail = hit
                    why = f"{what} raised {type(e).__name__}: {e}"
                    if isinstance(e, KeyError) and e.args and e.args[0] in self.diagram.flat.leaves[block].input_ports:
                        why = (f"{what} reads input '{e.args[0]}' before it is available: it does not declare "
                               f"feedthrough from it; declare feedthrough=(..., '{e.args[0]}') or do not read it there")
                else:
                    t_fail = self.t
                    block, why = self.ev.diagnose(self.t, e)
                res = self.result("error", why)
                where = f"block '{block}' failed" if block else "the simulation failed"
                t_fail = t_fail if math.isfinite(t_fail) else self.t
                raise BlockRuntimeError(f"{where} at t = {t_fail:.9g} s: {why}", time=t_fail, result=res,
                                        block=block) from e
        finally:
            self.ev.stop()
            if self.progress is not None:
                self.progress.close()
        self.wall = _time.perf_counter() - started
        return self.result(status, message)


def _progress_bar(enabled: bool, t0: float, t1: float):
    if not enabled:
        return None
    from tqdm.auto import tqdm
    return tqdm(total=round(t1 - t0, 6), unit="s sim", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")


class _FixedStep(_Run):
    """Euler and classic RK4 on a fixed grid ``t0 + k dt``; steps are split at events and off-grid samples."""

    def _stage_buffers(self):
        n = self.nx
        self.K = [np.zeros(n) for _ in range(4)]
        self.S = np.zeros(n)   # stage state
        self.Xn = np.zeros(n)  # candidate next state
        self.last_good = self.X.copy()

    def _step(self, t: float, X: np.ndarray, h: float, K1: np.ndarray, out: np.ndarray) -> None:
        """One step from (t, X) with K1 = f(t, X) already known; result into ``out``."""
        ev = self.ev
        E = ev.E
        if self.cfg.solver == "euler":
            np.multiply(K1, h, out=out)
            out += X
            return
        K2, K3, K4 = self.K[1], self.K[2], self.K[3]
        h2 = 0.5 * h
        np.multiply(K1, h2, out=E); E += X
        ev.eval_deriv(t + h2, K2)
        np.multiply(K2, h2, out=E); E += X
        ev.eval_deriv(t + h2, K3)
        np.multiply(K3, h, out=E); E += X
        ev.eval_deriv(t + h, K4)
        self.n_evals += 3
        np.add(K2, K3, out=out)
        out *= 2.0
        out += K1
        out += K4
        out *= h / 6.0
        out += X

    def _locate(self, t: float, X: np.ndarray, h: float, K1: np.ndarray, k: int, g0: float) -> float:
        """Fraction theta in (0, 1] of the step at which guard ``k`` crosses zero (bisection-safe Brent)."""
        from scipy.optimize import brentq
        path, spec = self.ev.event_list[k]
        c = self.ev.ctxs[path]
        tmp = np.empty_like(X)

        def g(theta: float) -> float:
            if theta == 0.0:
                return g0
            self._step(t, X, theta * h, K1, tmp)
            self.eval_all(t + theta * h, tmp, self.K[3])
            return float(spec.guard(c))

        g1 = g(1.0)
        if g1 == 0.0:
            return 1.0
        theta = brentq(g, 0.0, 1.0, xtol=max(self.cfg.event_tol / h, 1e-15), rtol=8.9e-16, maxiter=200)
        return theta

    def _run(self) -> None:
        self._stage_buffers()
        cfg = self.cfg
        h = cfg.dt
        t0, tf = self.t0, self.t_final
        ev = self.ev
        K1, K1_prev = self.K[0], np.zeros(self.nx)
        X, Xn = self.X, self.Xn
        n_events = len(ev.event_list)
        rec_every = int(round((cfg.record_dt or h) / h))
        tol = self.tol
        grid = 0  # index of the last grid point reached
        t = t0
        self.t = t
        # initial instant: outputs, updates, guards, first sample
        self.eval_all(t, X, K1)
        if self.do_updates(t):
            self.eval_all(t, X, K1)
        self.check_finite(t, K1)
        g_prev = ev.eval_guards().copy() if n_events else None
        self.rec.sample(t, X)
        next_hit = self.next_hit()
        n_grid = int(math.floor((tf - t0) / h + 1e-9))
        bar, bar_every, bar_last = self.progress, max(1, n_grid // 200), t0
        while t < tf - tol:
            # where this step ends: next grid point, cut at the next sample hit and at t_final
            target = t0 + (grid + 1) * h
            if target > tf + tol:
                target = tf
            on_grid = True
            if next_hit < target - tol:
                target, on_grid = next_hit, False
            if abs(target - tf) <= tol:
                target = tf
            hstep = target - t
            np.copyto(K1_prev, K1)
            np.copyto(self.last_good, X)
            self._step(t, X, hstep, K1, Xn)
            self.check_finite(target, Xn)
            t_prev = t
            self.eval_all(target, Xn, K1)
            np.copyto(X, Xn)
            t = target
            self.t = t
            self.n_steps += 1
            if n_events:
                g = ev.eval_guards()
                crossed = _crossings(g_prev, g, ev.event_list)
                if crossed:
                    t, on_grid = self._handle_events(crossed, t_prev, hstep, K1_prev, g_prev, t, on_grid)
                    g = ev.eval_guards()
                g_prev[:] = g
            if abs(t - next_hit) <= tol:
                if self.do_updates(t):
                    self.eval_all(t, X, K1)
                    if n_events:
                        g_prev[:] = ev.eval_guards()
                next_hit = self.next_hit()
            if on_grid and abs(t - (t0 + (grid + 1) * h)) <= tol:
                grid += 1
                if grid % rec_every == 0:
                    self.rec.sample(t, X)
                if bar is not None and grid % bar_every == 0:
                    bar.update(round(t - bar_last, 6)); bar_last = t
        if self.rec.n == 0 or self.rec.t[self.rec.n - 1] < t - tol:
            self.rec.sample(t, X)

    def _handle_events(self, crossed, t_prev, hstep, K1_prev, g_prev, t_end, on_grid):
        """Locate crossings in the last step; witnesses are recorded, the first acting event splits the step."""
        ev = self.ev
        X_prev = self.last_good
        found = sorted((self._locate(t_prev, X_prev, hstep, K1_prev, k, g_prev[k]), k, d) for k, d in crossed)
        acting = next(((th, k, d) for th, k, d in found if ev.event_list[k][1].reset is not None
                       or ev.event_list[k][1].terminal), None)
        limit = acting[0] if acting else 2.0
        for th, k, d in found:
            if th < limit:
                self.events.append(EventRecord(float(t_prev + th * hstep), ev.event_list[k][0],
                                               ev.event_list[k][1].name, d))
        if acting is None:
            self.eval_all(t_end, self.X, self.K[0])  # restore the evaluation at the step's end
            return t_end, on_grid
        th, k, d = acting
        t_e = t_prev + th * hstep
        if th < 1.0:
            self._step(t_prev, X_prev, th * hstep, K1_prev, self.X)
        self.t = t_e
        self.eval_all(t_e, self.X, self.K[0])
        self.fire(t_e, k, d)
        np.copyto(self.X, ev.E)
        self.eval_all(t_e, self.X, self.K[0])
        # the step now ends at the event; the loop returns to the grid from here
        return t_e, (th >= 1.0 and on_grid)


def _crossings(g_prev: np.ndarray, g: np.ndarray, event_list) -> list[tuple[int, int]]:
    out = []
    for k in range(len(g)):
        a, b = g_prev[k], g[k]
        if a < 0.0 <= b and b != a:
            d = 1
        elif a > 0.0 >= b and b != a:
            d = -1
        else:
            continue
        want = event_list[k][1].direction
        if want == 0 or want == d:
            out.append((k, d))
    return out


class _Adaptive(_Run):
    """scipy's solve_ivp between sample hits; events through its root finder."""

    def _run(self) -> None:
        from scipy.integrate import solve_ivp
        cfg = self.cfg
        ev = self.ev
        t0, tf = self.t0, self.t_final
        X = self.X
        self.last_good = X.copy()
        D = self.D
        n_events = len(ev.event_list)
        t = t0
        self.t = t
        self.eval_all(t, X, D)
        if self.do_updates(t):
            self.eval_all(t, X, D)
        self.rec.sample(t, X)
        next_rec = t0 + cfg.record_dt if cfg.record_dt else None
        rec_k = 1

        def fun(tt, y):
            np.copyto(ev.E, y)
            ev.eval_deriv(tt, D)
            self.n_evals += 1
            if not math.isfinite(float(np.add.reduce(D))):
                raise _NonFinite(tt)
            return D.copy()

        def make_event(k):
            path, spec = ev.event_list[k]
            c = ev.ctxs[path]

            def g(tt, y):
                np.copyto(ev.E, y)
                ev.eval_all(tt, self.D)
                return float(spec.guard(c))
            g.direction = spec.direction
            g.terminal = spec.reset is not None or spec.terminal
            return g

        events = [make_event(k) for k in range(n_events)]
        acting = [k for k in range(n_events) if events[k].terminal]
        while t < tf - self.tol:
            seg_end = min(self.next_hit(), tf)
            if seg_end <= t + self.tol:
                seg_end = min(tf, t + max(self.tol, 1e-12))
            np.copyto(self.last_good, X)
            sol = solve_ivp(fun, (t, seg_end), X, method=cfg.scipy_method, rtol=cfg.rtol, atol=cfg.atol,
                            max_step=cfg.max_step, events=events or None,
                            dense_output=cfg.record_dt is not None)
            if sol.status == -1:
                for tt, y in zip(sol.t[1:], sol.y.T[1:]):
                    self.eval_all(tt, y, D)
                    self.rec.sample(tt, y)
                np.copyto(X, sol.y[:, -1])
                self.t = float(sol.t[-1])
                block = _fastest_growing(ev, self.last_good, X)
                where = f" (block '{block}' has the fastest-growing state: {np.abs(X).max():.3g})" if block else ""
                raise SimulationError(f"solver '{cfg.solver}' failed at t = {sol.t[-1]:.9g} s: {sol.message}"
                                      f"{where}. Try a stiff solver ('radau', 'bdf') or check the model.",
                                      time=self.t, result=self.result("error", sol.message), block=block)
            t_end = float(sol.t[-1])
            self.n_steps += len(sol.t) - 1
            # samples of this segment
            if cfg.record_dt:
                while next_rec is not None and next_rec <= t_end + self.tol:
                    y = sol.sol(next_rec)
                    self.eval_all(next_rec, y, D)
                    self.rec.sample(next_rec, y)
                    rec_k += 1
                    next_rec = t0 + rec_k * cfg.record_dt
            else:
                for tt, y in zip(sol.t[1:], sol.y.T[1:]):
                    self.eval_all(tt, y, D)
                    self.rec.sample(tt, y)
            # events of this segment, in time order
            fired = []
            if n_events:
                for k in range(n_events):
                    for te, ye in zip(sol.t_events[k], sol.y_events[k]):
                        fired.append((float(te), k, ye))
                fired.sort(key=lambda f: f[0])
            np.copyto(X, sol.y[:, -1])
            t = t_end
            self.t = t
            stop_here = None
            for te, k, ye in fired:
                self.eval_all(te, ye, D)
                spec = ev.event_list[k][1]
                d = _direction_at(ev, k, te, ye, D)
                if k in acting and abs(te - t_end) <= 1e-12 * max(1.0, abs(te)) + 1e-15:
                    stop_here = (te, k, d, ye)
                    break
                self.events.append(EventRecord(te, ev.event_list[k][0], spec.name, d))
            if stop_here is not None:
                te, k, d, ye = stop_here
                np.copyto(X, ye)
                self.eval_all(te, X, D)
                self.fire(te, k, d)
                np.copyto(X, ev.E)
                self.eval_all(te, X, D)
                self.rec.sample(te, X)
            if abs(t - self.next_hit()) <= self.tol:
                self.eval_all(t, X, D)
                if self.do_updates(t):
                    self.eval_all(t, X, D)
                    # samples are taken after the updates of their instant, as in the fixed-step driver
                    if self.rec.n and abs(self.rec.t[self.rec.n - 1] - t) <= self.tol:
                        self.rec.replace_last(t, X)
            if self.progress is not None:
                self.progress.update(round(t_end - getattr(self, "_bar_t", t0), 6))
                self._bar_t = t_end
        if self.rec.t[self.rec.n - 1] < t - self.tol:
            self.eval_all(t, X, D)
            self.rec.sample(t, X)


def _direction_at(ev, k, te, ye, D) -> int:
    """Sign of the guard's time derivative at an event, by a tiny forward difference of the flow."""
    spec = ev.event_list[k][1]
    if spec.direction != 0:
        return spec.direction
    path = ev.event_list[k][0]
    c = ev.ctxs[path]
    np.copyto(ev.E, ye)
    ev.eval_all(te, D)
    g0 = float(spec.guard(c))
    dt = 1e-9 * max(1.0, abs(te))
    np.copyto(ev.E, ye + dt * D)
    ev.eval_all(te + dt, np.empty_like(D))
    g1 = float(spec.guard(c))
    return 1 if g1 >= g0 else -1


def _fastest_growing(ev, x_start, x_end):
    """The leaf whose state grew most over a failed segment (relative to its start)."""
    best, best_ratio = None, 0.0
    for path, s in ev.layout.x_slots.items():
        a = np.abs(x_start[s.start:s.stop]).max() if s.stop > s.start else 0.0
        b = np.abs(x_end[s.start:s.stop]).max() if s.stop > s.start else 0.0
        ratio = b / (1.0 + a)
        if ratio > best_ratio:
            best, best_ratio = path, ratio
    return best
