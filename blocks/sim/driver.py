"""What the fixed-step and adaptive drivers share: evaluator, recorder, updates, events, error handling."""

from __future__ import annotations

import logging
import math
import time as _time
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import (BlockRuntimeError, BlocksError, NonFiniteError, RunLimitError, SimulationError,
                      SimulationInterrupted, ZenoError, terminal_event_error)
from .guards import check_first_evaluation, check_recording_size, fastest_mode
from .evaluator import Evaluator
from .recorder import Recorder, resolve_signals
from ..result import EventRecord, Result
from ..solver_config import EXPLICIT_ADAPTIVE, FIXED_STEP

_log = logging.getLogger("blocks")


def step_cut_message(cut: dict[str, float], dt: float, n_steps: int) -> str:
    """Why a fixed-step run took more steps than ``t_final / dt``: the blocks whose updates cut its steps."""
    listed = ", ".join(f"'{p}' every {v:g} s" for p, v in list(cut.items())[:4]) + (", ..." if len(cut) > 4 else "")
    return (f"the fixed step dt = {dt:g} s was cut at the sample hits of {listed} ({n_steps} steps in all): give "
            f"those blocks a period that is a multiple of dt (period={dt:g}) to keep the step, or a smaller dt on "
            f"purpose; result.stats['step_cut_by'] lists them")


__all__ = ["Run"]


class _Stop(Exception):
    """Internal: a terminal event ended the run."""

    def __init__(self, record: EventRecord, spec) -> None:
        self.record = record
        self.spec = spec
        self.error = spec.error


class _NonFinite(Exception):
    """A step produced a non-finite value at ``t``; ``x`` is the offending state vector if known."""

    def __init__(self, t: float, x: np.ndarray | None = None) -> None:
        self.t = t
        self.x = x

@dataclass
class Schedule:
    """When the discrete work of a run is due: its timers, their hit counts, and a block's stop request.

    Attributes
    ----------
    timers : list of (period, offset)
        One timer per periodic update (in ``Evaluator.update_list`` order), then one per discrete
        rate (whose hits compute and hold outputs); hit ``k`` of a timer is at ``offset + k period``.
    n_updates : int
        How many of the timers are updates (the rest are rates).
    counters : list of int
        Per timer, the index of its next hit.
    common : (period, offset) or None
        The one schedule of every timer when they all hit together (a single-rate discrete diagram,
        an FMU and its controller): then :meth:`Run.do_updates` needs no loop over them.
    after_hit : float or None
        Set by :meth:`Run.do_updates`: the next hit of any timer after its instant.
    t_stop : float
        The earliest time a block asked the run to end at (``declare_stop_time``), ``inf`` if none.
    stopper : int
        Index in ``Evaluator.stop_list`` of the block that asked for ``t_stop`` (-1: none).
    """

    timers: list[tuple[float, float]]
    n_updates: int
    counters: list[int]
    common: tuple[float, float] | None
    after_hit: float | None = None
    t_stop: float = math.inf
    stopper: int = -1

    @classmethod
    def of(cls, ev: Evaluator) -> "Schedule":
        timers = [(up.period, up.offset) for _, up in ev.update_list] + [(st.period, st.offset) for st in ev.rates]
        common = timers[0] if timers and len(set(timers)) == 1 else None
        return cls(timers, len(ev.update_list), [0] * len(timers), common)


class Run:
    """State shared by both drivers: evaluator, recorder, events, error handling.

    Attributes (the drivers' buffers)
    ---------------------------------
    X : ndarray, shape (nx,)
        The continuous state at ``t``; ``D`` a derivative buffer of the same shape.
    ev : Evaluator
        The generated evaluation; ``ev.E`` is the state it evaluates at, ``ev.V`` the port values.
    rec : Recorder
        The samples taken so far.
    schedule : Schedule
        The timers of the periodic updates and discrete rates, and a block's stop request.
    n_steps, n_evals : int
        Steps taken and right-hand-side evaluations made (the result's statistics).
    """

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
        check_recording_size(cap, self.signals, {ref: self.ev.shapes[i] for ref, i in self.ev.port_index.items()},
                             (self.ev.layout.nx + self.ev.layout.nz) if record_states else 0, span,
                             cfg.dt if cfg.fixed_step else None)
        self.rec = Recorder(self.ev, self.signals, cap, record_states)
        self.events: list[EventRecord] = []
        self.X = np.array(ctx.x, dtype=float, copy=True)
        self.nx = self.X.size
        self.D = np.zeros(self.nx)
        self.n_steps = 0
        self.n_evals = 0
        self.progress = _progress_bar(progress, self.t0, t_final)
        self.wall = 0.0
        self.schedule = Schedule.of(self.ev)
        self._all_updates = list(range(self.schedule.n_updates))
        self._all_rates = [True] * len(self.ev.rates)
        self.tol = 1e-12 * max(1.0, abs(t_final))
        # run limits and the progress bar's step count are looked at every CHECK_EVERY steps only
        self.next_check = min(self.CHECK_EVERY, cfg.max_steps or self.CHECK_EVERY)
        self._started = _time.perf_counter()
        self._bar_refreshed = self._started
        self._event_times: list[float] = []
        # the next known switch time of a block not yet reached (declare_switch_times), inf without any
        self.has_switches = bool(self.ev.switch_list)
        self.next_sw = self.ev.next_switch(self.t0 - self.tol) if self.has_switches else math.inf

    # -- helpers ---------------------------------------------------------------
    def at_switch(self, t: float) -> bool:
        """True if ``t`` reaches the next known switch time (within the hit tolerance: the one rule of hits)."""
        return t >= self.next_sw - self.tol

    def reach(self, t: float) -> None:
        """The step boundary ``t``: the modes of time-switched blocks are decided here, for the step that follows.

        A known switch time within the hit tolerance of ``t`` counts as reached, and the mode time is
        the switch time itself (so ``t0 + k h`` = 0.8999999999999999 switches a step at 0.9); the next
        switch is then looked up past ``t``."""
        if not self.has_switches:
            return
        tm = t
        while self.next_sw <= t + self.tol:
            tm = max(tm, self.next_sw)
            self.next_sw = self.ev.next_switch(max(self.next_sw, t + self.tol))
        self.ev.set_mode_time(tm)

    def eval_all(self, t: float, X: np.ndarray, D: np.ndarray) -> None:
        np.copyto(self.ev.E, X)
        self.ev.eval_all(t, D)
        self.n_evals += 1

    def next_hit_after_updates(self) -> float:
        """:meth:`next_hit` right after :meth:`do_updates`, from what it found on its way."""
        sch = self.schedule
        after = sch.after_hit
        if after is None:
            return self.next_hit()
        return after if after < sch.t_stop else sch.t_stop

    def next_hit(self) -> float:
        """The next sample hit, or the time a block asked the run to stop at if that comes first."""
        sch = self.schedule
        best = sch.t_stop
        for k, (period, offset) in enumerate(sch.timers):
            best = min(best, offset + sch.counters[k] * period)
        return best

    def refresh_stop(self) -> None:
        """Read the blocks' stop times (at the start and after discrete updates)."""
        stops = self.ev.stop_list
        if len(stops) == 1:  # the usual case (one FMU that may end the run), in few operations
            path, spec = stops[0]
            self.schedule.t_stop, self.schedule.stopper = float(spec.stop_time(self.ev.ctxs[path])), 0
        elif stops:
            times = self.ev.stop_times()
            k = min(range(len(times)), key=times.__getitem__)
            self.schedule.t_stop, self.schedule.stopper = times[k], k

    def stop_due(self, t: float) -> bool:
        """True if a block asked the run to end at or before ``t``."""
        return t >= self.schedule.t_stop - self.tol

    def final_instant(self, t: float, X: np.ndarray, D: np.ndarray) -> None:
        """End the run at ``t``, where a block asked it to stop: the outputs of the instant, then _Stop.

        The rates that hit at ``t`` compute their outputs (not their updates: the run ends before
        them), and so does the stopping block, as its last hit; the sample of ``t`` is taken from these."""
        sch = self.schedule
        rates = [abs(offset + sch.counters[k] * period - t) <= self.tol
                 for k, (period, offset) in enumerate(sch.timers) if k >= sch.n_updates]
        self.t = t
        self.ev.eval_final(t, rates, sch.stopper)
        self.eval_all(t, X, D)
        if self.rec.n and abs(self.rec.t[self.rec.n - 1] - t) <= self.tol:
            self.rec.replace_last(t, X)  # a sample of this instant taken before its outputs were final
        path, spec = self.ev.stop_list[sch.stopper]
        rec = EventRecord(float(t), path, spec.name, 0)
        self.events.append(rec)
        raise _Stop(rec, spec)

    def do_updates(self, t: float) -> bool:
        """The discrete work of instant ``t`` (outputs must be current at ``t``).

        First every output in the one sorted order, the discrete outputs of the rates that hit
        computed from this hit's inputs and held; then every due update, each from the values of
        that pass. True if anything discrete happened (outputs and derivatives must be recomputed).
        """
        sch = self.schedule
        if abs(t - self.ctx.updates_done_at) <= self.tol:  # a continued run: z already holds them
            for k, (period, offset) in enumerate(sch.timers):
                sch.counters[k] = int(math.floor((t - offset) / period + 1e-9)) + 1
            sch.after_hit = None
            return False
        tol = self.tol
        counters = sch.counters
        if sch.common is not None:
            period, offset = sch.common
            hit = offset + counters[0] * period
            if abs(hit - t) <= tol:  # every timer is due (they advance together)
                n_hits = counters[0] + 1
                counters[:] = [n_hits] * len(counters)
                sch.after_hit = offset + n_hits * period
                return self._apply_due(t, self._all_updates, self._all_rates if self._all_rates else None)
            if hit > t + tol:
                sch.after_hit = hit
                return False
        nu = sch.n_updates
        updates: list[int] = []
        rates = None
        after = math.inf  # the next hit after this instant, found on the way (next_hit without its loop)
        for k, (period, offset) in enumerate(sch.timers):
            hit = offset + counters[k] * period
            if hit > t + tol:  # the usual case of a timer that is not due
                if hit < after:
                    after = hit
                continue
            if hit < t - tol:  # started in the middle of a schedule: skip past hits
                counters[k] = max(counters[k], int(math.ceil((t - offset) / period - 1e-9)))
                hit = offset + counters[k] * period
                if abs(hit - t) > tol:
                    if hit < after:
                        after = hit
                    continue
            counters[k] += 1
            hit = offset + counters[k] * period  # as next_hit computes it, to the bit
            if hit < after:
                after = hit
            if k < nu:
                updates.append(k)
            else:
                if rates is None:
                    rates = [False] * len(self.ev.rates)
                rates[k - nu] = True
        sch.after_hit = after
        if rates is None and not updates:
            return False
        return self._apply_due(t, updates, rates)

    def _apply_due(self, t: float, updates: list[int], rates: list[bool] | None) -> bool:
        """The outputs of the rates that hit at ``t``, then the due updates; True if anything discrete happened."""
        if rates is not None:
            self.ev.eval_hit(t, rates)
        changed = self.ev.apply_updates(updates)
        self.updates_done_at = t
        if changed:
            self.refresh_stop()
        return changed or rates is not None

    MAX_EVENTS_PER_INSTANT = 100
    CHECK_EVERY = 64

    def zeno_window(self) -> float:
        """More than MAX_EVENTS_PER_INSTANT acting events within this time [s] is Zeno behaviour."""
        return self.tol

    def checkpoint(self) -> None:
        """Every CHECK_EVERY steps: the run limits, and the progress bar's step count while time stalls."""
        cfg = self.cfg
        now = _time.perf_counter()
        self.next_check = self.n_steps + self.CHECK_EVERY
        if cfg.max_steps is not None:
            self.next_check = min(self.next_check, cfg.max_steps)
        if self.progress is not None and now - self._bar_refreshed > 0.25:
            self._bar_refreshed = now
            self.progress.postfix = f"{self.n_steps} steps"
            self.progress.refresh()
        if self.t >= self.t_final - self.tol:
            return
        over = None
        if cfg.max_steps is not None and self.n_steps >= cfg.max_steps:
            over = ("max_steps", f"{self.n_steps} steps (max_steps={cfg.max_steps})")
        elif cfg.max_wall_time is not None and now - self._started >= cfg.max_wall_time:
            over = ("max_wall_time", f"{now - self._started:.3g} s of wall time (max_wall_time={cfg.max_wall_time:g})")
        if over is None:
            self.on_checkpoint(now)
            return
        limit, what = over
        self.wall = now - self._started
        block, lam = fastest_mode(self.ev, self.t, self.X)
        hint = self.stiffness_hint(block, lam)
        mean_h = (self.t - self.t0) / max(1, self.n_steps)
        res = self.result("error", f"stopped at {limit}")
        raise RunLimitError(f"the run stopped after {what} at t = {self.t:.9g} s of t_final = {self.t_final:g} s "
                            f"(mean step {mean_h:.3g} s){hint}. The result so far is attached as err.result.",
                            limit=limit, time=self.t, result=res, block=block, eigenvalue=lam)

    def on_checkpoint(self, now: float) -> None:
        """Hook of the drivers at each checkpoint that stays within the limits."""

    def stiffness_hint(self, block: str | None, lam: complex | None) -> str:
        """``"; block 'b' is stiff ... use 'radau'"`` for the message of a run that crawls or fails."""
        if block is None or lam is None:
            return ""
        lam_s = f"{lam.real:.3g}" if abs(lam.imag) <= 1e-9 * abs(lam) else f"{lam:.3g}"
        text = f"; the fastest mode belongs to block '{block}' (Jacobian eigenvalue {lam_s} 1/s)"
        if self.cfg.fixed_step or self.cfg.solver in EXPLICIT_ADAPTIVE:
            text += (f": if that block is stiff, use a stiff solver (solver='radau', 'bdf' or 'lsoda'), which "
                     f"steps over its fast decay instead of resolving it")
        return text

    def fire(self, t: float, k: int, direction: int) -> None:
        """Record event ``k`` at ``t``; apply its reset; raise _Stop if terminal."""
        path, spec = self.ev.event_list[k]
        # a reset that keeps re-triggering within a short window (Zeno behaviour) would hang the run
        times = self._event_times
        times.append(t)
        if len(times) > self.MAX_EVENTS_PER_INSTANT:
            del times[0]
            if t - times[0] <= max(self.zeno_window(), 1e-12 * max(1.0, abs(t))):
                raise ZenoError(
                    f"more than {self.MAX_EVENTS_PER_INSTANT} events within {t - times[0]:.3g} s up to "
                    f"t = {t:.12g} s (event '{spec.name}' of block '{path}' keeps firing): Zeno behaviour; end the "
                    f"run before it (t_final) or add a terminal event that stops it (e.g. when the bounce "
                    f"velocity is below a threshold)", time=t, result=self.result("error", "Zeno"), block=path)
        rec = EventRecord(float(t), path, spec.name, int(direction))
        self.events.append(rec)
        if spec.reset is not None:
            self.ev.apply_reset(k)
        if spec.terminal:
            raise _Stop(rec, spec)

    def check_finite(self, t: float, X: np.ndarray) -> None:
        if not math.isfinite(float(np.add.reduce(X))):
            raise _NonFinite(t, X.copy())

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
        cut = self.off_grid_updates()
        if cut:
            res.stats["step_cut_by"] = cut
            if status == "ok":
                _log.warning("%s", step_cut_message(cut, self.cfg.dt, self.n_steps))
        return res

    def off_grid_updates(self) -> dict[str, float]:
        """Blocks whose update period [s] is off the fixed step's grid (each hit cuts a step): path -> period."""
        h = self.cfg.dt if self.cfg.solver in FIXED_STEP else None
        if not h:
            return {}
        out = {}
        for path, up in self.ev.update_list:
            ratio, start = up.period / h, up.offset / h
            if up.period < h * (1 - 1e-9) or abs(ratio - round(ratio)) > 1e-9 or abs(start - round(start)) > 1e-9:
                out[path] = float(up.period)
        return out

    def run(self) -> Result:
        # a complex value written into the real buffers would lose its imaginary part with only a warning
        # (status "ok"); as an error it is named like any exception of a block function
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            return self._run_guarded()

    def _run_guarded(self) -> Result:
        started = self._started = _time.perf_counter()
        self.t = self.t0
        try:
            self.ev.start(self.ctx)
            try:
                check_first_evaluation(self, self.t0)
                self.ev.load_held()  # that check computed discrete outputs too: their consumers get the held values back
                self._run()
                self._check_recorded_outputs()
                status, message = "ok", ""
            except _Stop as stop:
                self.wall = _time.perf_counter() - started
                if self.rec.n == 0 or self.rec.t[self.rec.n - 1] < self.t - self.tol:
                    self.rec.sample(self.t, self.X)  # the result ends with the terminal instant
                if stop.error is not None:
                    res = self.result("error", stop.error)
                    raise terminal_event_error(
                        stop.spec, f"{stop.error} (event '{stop.record.name}' of block '{stop.record.block}' at "
                        f"t = {stop.record.time:.9g} s)", time=stop.record.time, result=res,
                        block=stop.record.block) from None
                status, message = "terminated", f"terminal event '{stop.record.block}.{stop.record.name}'"
            except _NonFinite as nf:
                self.wall = _time.perf_counter() - started
                np.copyto(self.ev.E, self.X if np.all(np.isfinite(self.X)) else self.last_good)
                block, why = self.ev.diagnose(nf.t)
                if block is None and nf.x is not None:
                    # every function is finite at the last good state: the step itself left the domain
                    block = self.ev.layout.nonfinite_block(nf.x)
                    if block is not None:
                        s = self.ev.layout.x_slots[block]
                        why = (f"its continuous state became non-finite ({nf.x[s.start:s.stop].tolist()}) in the "
                               f"step ending there, though every function is finite at the step's start: the "
                               f"step left the domain of a function (a square root or logarithm of a negative "
                               f"value, an overflow)")
                t_bad = nf.t
                res = self.result("error", why)
                if self.ev.diagnosis_kind == "kind":  # None or a wrong shape turned into NaN: not a numerical problem
                    raise BlockRuntimeError(f"block '{block}' failed at t = {t_bad:.9g} s: {why}", time=t_bad,
                                            result=res, block=block) from None
                where = f"block '{block}'" if block else "the diagram"
                raise NonFiniteError(f"non-finite value in {where} at t = {t_bad:.9g} s: {why}. The result up "
                                     f"to the last finite state is attached as err.result; check the block's "
                                     f"parameters, reduce the step, or use a stiff solver.",
                                     time=t_bad, result=res, block=block) from None
            except KeyboardInterrupt:
                self.wall = _time.perf_counter() - started
                res = self.result("interrupted", "interrupted (Ctrl-C)")
                raise SimulationInterrupted(f"interrupted (Ctrl-C) at t = {self.t:.9g} s of t_final = "
                                            f"{self.t_final:g} s after {self.n_steps} steps; the run so far is "
                                            f"attached as err.result", time=self.t, result=res) from None
            except SimulationError as e:
                if e.result is None:  # raised by a check outside the driver's own handlers
                    self.wall = _time.perf_counter() - started
                    e.result = self.result("error", str(e))
                    e.time = self.t if e.time is None else e.time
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
                    if isinstance(e, np.exceptions.ComplexWarning):
                        why = (f"{what} returned a complex value, whose imaginary part would be dropped: return a "
                               f"real array of its declared shape (as declared by declare_output or "
                               f"declare_state; take .real or abs() where a complex intermediate is meant)")
                    if isinstance(e, KeyError) and e.args and e.args[0] in self.diagram.flat.leaves[block].input_ports:
                        why = (f"{what} reads input '{e.args[0]}' before it is available: it does not declare "
                               f"feedthrough from it; declare feedthrough=(..., '{e.args[0]}') or do not read it there")
                    # an upstream output of the wrong shape or kind fails only where it is used: blame it
                    up_block, up_why = self.ev.diagnose(t_fail if math.isfinite(t_fail) else self.t)
                    if up_block is not None and up_block != block and self.ev.diagnosis_kind == "kind":
                        block, why = up_block, up_why
                else:
                    t_fail = self.t
                    block, why = self.ev.diagnose(self.t, e)
                res = self.result("error", why)
                where = f"block '{block}' failed" if block else "the simulation failed"
                t_fail = t_fail if math.isfinite(t_fail) else self.t
                port = why.split("'")[1] if why.startswith("output '") else None
                raise BlockRuntimeError(f"{where} at t = {t_fail:.9g} s: {why}", time=t_fail, result=res,
                                        block=block, port=port) from e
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
    return tqdm(total=round(t1 - t0, 6), unit="s sim",
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}{postfix}]")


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


