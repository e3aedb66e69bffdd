"""scipy's adaptive and stiff integrators between sample hits, driven one step at a time."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import SolverFailureError, StiffnessWarning, ZenoError
from ..result import EventRecord
from ..solver_config import EXPLICIT_ADAPTIVE
from .guards import fastest_mode
from .excursion import excursion_time, sign_changed
from .driver import Run, _NonFinite

__all__ = ["Adaptive"]


class Adaptive(Run):
    """scipy's adaptive and stiff steppers between sample hits, one step at a time.

    Every crossing of a guard stops the integration at the crossing and restarts it there (a
    witness as well as an event with a reset), and every known switch time ends a segment, so
    each step integrates one smooth piece. A crossing counts once: a guard is on the side it was
    last seen off zero, and one left at zero (by the crossing itself or by a reset that does not
    move it) is on the side the flow takes it to.

    The steppers (``scipy.integrate.RK45`` and the others) are driven step by step as
    ``solve_ivp`` drives them, with the same event rule (a guard at zero at either end of
    a step counts, as in ``solve_ivp``) and the same root finder, so that every step can be
    recorded as it is taken and a run limit, a collapsing step or Ctrl-C stops the run with
    everything computed so far.
    """

    def zeno_window(self) -> float:
        return 1e-9 * max(1.0, self.t_final - self.t0)

    def _run(self) -> None:
        import scipy.integrate
        cfg = self.cfg
        ev = self.ev
        method = getattr(scipy.integrate, cfg.scipy_method)
        t0, tf = self.t0, self.t_final
        X = self.X
        self.last_good = X.copy()
        D = self.D
        n_events = len(ev.event_list)
        t = t0
        self.t = t
        self.reach(t)
        self.eval_all(t, X, D)
        self.refresh_stop()
        if self.stop_due(t):
            self.final_instant(t, X, D)
        if self.do_updates(t):
            self.eval_all(t, X, D)
            if self.stop_due(t):  # an update asked for the end of the run now
                self.final_instant(t, X, D)
        self.rec.sample(t, X)
        self._next_rec = t0 + cfg.record_dt if cfg.record_dt else None
        self._rec_k = 1
        self._stall_warned = False
        self._witness_stops: list[float] = []

        def fun(tt, y):
            np.copyto(ev.E, y)
            ev.eval_deriv(tt, D)
            self.n_evals += 1
            if not math.isfinite(float(np.add.reduce(D))):
                raise _NonFinite(tt)
            return D.copy()

        guards = [spec.guard for _, spec in ev.event_list]
        gctx = [ev.ctxs[path] for path, _ in ev.event_list]
        direction = np.array([spec.direction for _, spec in ev.event_list], dtype=float)
        acting = [spec.reset is not None or spec.terminal for _, spec in ev.event_list]

        def guard(k, tt, y):
            np.copyto(ev.E, y)
            ev.eval_all(tt, self.D)
            return float(guards[k](gctx[k]))

        def all_guards(tt, y):
            np.copyto(ev.E, y)
            ev.eval_all(tt, self.D)
            return np.array([float(gk(c)) for gk, c in zip(guards, gctx)])

        # each guard's side: the sign it was last seen with (0: not yet seen off zero); a crossing is a move
        # from one side to zero or beyond, counted once, whatever a reset then does to the guard
        side = np.sign(all_guards(t, X)) if n_events else None
        while t < tf - self.tol:
            # a segment ends at the next sample hit, the next known switch time, or t_final
            seg_end = min(self.next_hit(), self.next_sw, tf)
            if seg_end <= t + self.tol:
                seg_end = min(tf, t + max(self.tol, 1e-12))
            np.copyto(self.last_good, X)
            stepper = method(fun, t, X.copy(), seg_end, rtol=cfg.rtol, atol=cfg.atol, max_step=cfg.max_step)
            g = all_guards(t, X) if n_events else None
            g_hist, t_hist = None, t  # the guards one step back (for excursions within a step), per segment
            stop_here = None
            while stepper.status == "running":
                y_before = stepper.y.copy() if n_events else None
                message = stepper.step()
                if stepper.status == "failed":
                    self._failed(stepper, message)
                self.n_steps += 1
                t_old, t_new = stepper.t_old, stepper.t
                dense = None
                if n_events:
                    g_new = all_guards(t_new, stepper.y)
                    active = _active(side, g_new, direction)
                    roots = []
                    if active.size:
                        dense = stepper.dense_output()
                        roots = sorted((_root(lambda s, k=k: guard(k, s, dense(s)), t_old, t_new, side[k]), int(k),
                                        1 if side[k] < 0 else -1) for k in active)
                    elif g_hist is not None:  # a guard through zero and back within the step: its two roots
                        t_star = excursion_time(t_hist, g_hist, t_old, g, t_new, g_new)
                        if t_star is not None:
                            dense = stepper.dense_output()
                            roots = self._excursion_roots(guard, dense, direction, t_old, t_star, t_new, g,
                                                          all_guards(t_star, dense(t_star)), g_new)
                    if roots and math.isnan(roots[-1][0]):
                        self._returned_at_once(roots[-1][1], t_old, stepper)
                    if roots:
                        # the step ends at the first crossing; the integration restarts there, on the new piece
                        stop_here = self._first_crossings(roots, dense, acting)
                        if stop_here is not None and stop_here[0] > t_old:
                            # the step crossed a kink: its dense output is no solution at the crossing, so the
                            # state there is integrated again from the step's start, on the one piece before it
                            te_, found_, _, _ = stop_here
                            ye_ = self._again(method, fun, t_old, y_before, te_)
                            # a guard that this state has not brought to zero crosses a little later: the run
                            # restarts here without the event, and the next (short) step finds it
                            g_e = all_guards(te_, ye_)
                            found_ = [(k, d) for k, d in found_ if g_e[k] * d >= 0.0 or abs(g_e[k]) <= 1e-12 *
                                      max(1.0, abs(g[k]))]
                            stop_here = (te_, found_, None, ye_)
                    g_hist, t_hist = g, t_old
                    g = g_new
                    if stop_here is None:
                        _update_side(side, g_new)
                t_end = stop_here[0] if stop_here else t_new
                np.copyto(X, stop_here[3] if stop_here else stepper.y)
                self.t = t_end
                self._record_step(stepper, dense, t_end, stop_here)
                if self.progress is not None:
                    self.progress.update(round(t_end - getattr(self, "_bar_t", t0), 6))
                    self._bar_t = t_end
                if self.n_steps >= self.next_check:
                    self.checkpoint()
                if stop_here:
                    break
            t = self.t
            if stop_here is not None:
                te, found, _, ye = stop_here
                self.eval_all(te, X, D)
                g_before = ev.eval_guards().copy()
                fired = None
                for k, d in found:
                    if acting[k] and fired is None:
                        fired = k
                        self.fire(te, k, d)  # the first acting event of the instant; its reset may move the rest
                    elif not acting[k]:
                        self.events.append(EventRecord(te, ev.event_list[k][0], ev.event_list[k][1].name, d))
                if fired is not None:
                    np.copyto(X, ev.E)
                    self.eval_all(te, X, D)
                    self.rec.sample(te, X)
                g_after = all_guards(te, X)
                _update_side(side, g_after)
                for k, d in found:
                    # a crossed guard that a reset put off zero is where the reset put it; one left at zero
                    # (or a rounding from it) is on the side the flow takes it to, so it fires once
                    if g_after[k] == g_before[k] or g_after[k] == 0.0:
                        side[k] = self._flow_side(k, te, X, d)
                self.eval_all(te, X, D)
            # a guard that a switch or a discrete update moves is on its new side: a jump is not a crossing
            g_pre = all_guards(t, X) if n_events and (self.at_switch(t) or abs(t - self.next_hit()) <= self.tol) \
                else None
            if self.at_switch(t):  # the modes change at the segment's end: the next segment is the new piece
                self.reach(t)
                self.eval_all(t, X, D)
                if self.rec.n and abs(self.rec.t[self.rec.n - 1] - t) <= self.tol:
                    self.rec.replace_last(t, X)  # the sample of a switch time shows the new piece
            if abs(t - self.next_hit()) <= self.tol:
                self.eval_all(t, X, D)
                if self.stop_due(t):
                    self.final_instant(t, X, D)
                if self.do_updates(t):
                    self.eval_all(t, X, D)
                    if self.stop_due(t):
                        self.final_instant(t, X, D)
                    # samples are taken after the updates of their instant, as in the fixed-step driver
                    if self.rec.n and abs(self.rec.t[self.rec.n - 1] - t) <= self.tol:
                        self.rec.replace_last(t, X)
            if g_pre is not None:
                g_post = all_guards(t, X)
                moved = g_post != g_pre
                _update_side(side, np.where(moved, g_post, 0.0))
                self.eval_all(t, X, D)
        if self.rec.t[self.rec.n - 1] < t - self.tol:
            self.eval_all(t, X, self.D)
            self.rec.sample(t, X)

    def _again(self, method, fun, t_a: float, y_a: np.ndarray, t_b: float) -> np.ndarray:
        """The state at ``t_b`` integrated from ``(t_a, y_a)`` by a fresh stepper of the run's method and tolerances."""
        cfg = self.cfg
        s = method(fun, t_a, y_a, t_b, rtol=cfg.rtol, atol=cfg.atol, max_step=cfg.max_step)
        while s.status == "running":  # its steps redo part of a step of the run: not counted as steps
            message = s.step()
            if s.status == "failed":
                self._failed(s, message)
        return np.array(s.y, dtype=float)

    def _returned_at_once(self, k: int, t_old: float, stepper) -> None:
        """A guard a reset left at zero is back on the crossed side at once: events accumulate."""
        path, spec = self.ev.event_list[k]
        self.t = t_old
        raise ZenoError(
            f"event '{spec.name}' of block '{path}' fired again at once after its reset at t = {t_old:.12g} s "
            f"(its guard does not leave zero on the reset's side): events accumulate (Zeno behaviour). End the "
            f"run before t = {t_old:.6g} s or add a terminal event that stops it",
            time=t_old, result=self.result("error", "Zeno"), block=path)

    def _flow_side(self, k: int, te: float, X: np.ndarray, default: int) -> int:
        """The side guard ``k`` moves to from ``(te, X)`` along the flow (``default`` if it stays at zero)."""
        ev = self.ev
        path, spec = ev.event_list[k]
        c = ev.ctxs[path]
        D = np.empty(self.nx)
        np.copyto(ev.E, X)
        ev.eval_deriv(te, D)
        delta = 1e-9 * max(1.0, abs(te))
        np.copyto(ev.E, X + delta * D)
        ev.eval_all(te + delta, np.empty(self.nx))
        g1 = float(spec.guard(c))
        return 1 if g1 > 0.0 else (-1 if g1 < 0.0 else default)

    MAX_WITNESS_STOPS = 100

    def _first_crossings(self, roots: list[tuple[float, int, int]], dense, acting: list[bool]):
        """``(t_e, [(k, direction), ...], None, y_e)``: the crossings at the first root (within the hit tolerance).

        A run stops at every crossing, witness or acting, so that the next step starts on the
        function's new piece. A witness that keeps crossing (a chattering signal: more than
        MAX_WITNESS_STOPS stops within the Zeno window) is recorded but no longer stops the run.
        """
        ev = self.ev
        te = roots[0][0]
        found = [(k, d) for s, k, d in roots if s <= te + self.tol]
        at = [k for k, _ in found]
        ye = dense(te)
        if not any(acting[k] for k in at):
            stops = self._witness_stops
            stops.append(te)
            if len(stops) > self.MAX_WITNESS_STOPS:
                del stops[0]
                if te - stops[0] <= self.zeno_window():
                    for k, d in found:
                        self.events.append(EventRecord(te, ev.event_list[k][0], ev.event_list[k][1].name, d))
                    return None
        return te, found, None, ye

    @staticmethod
    def _excursion_roots(guard, dense, direction, t_a: float, t_m: float, t_b: float, g_a: np.ndarray,
                         g_m: np.ndarray, g_b: np.ndarray) -> list[tuple[float, int, int]]:
        """The crossings of guards that change sign between ``t_a`` and ``t_m`` and back by ``t_b``
        (``g_*`` their values there), located on the step's dense output, in time order and in
        the guards' directions."""
        from scipy.optimize import brentq
        roots = []
        for k in sign_changed(g_a, g_m):
            d1 = 1 if g_m[k] > g_a[k] else -1
            for lo, hi, d, ok in ((t_a, t_m, d1, True), (t_m, t_b, -d1, (g_b[k] > 0.0) != (g_m[k] > 0.0))):
                if ok and direction[k] in (0, d):
                    roots.append((brentq(lambda s, k=k: guard(k, s, dense(s)), lo, hi, xtol=4 * _EPS,
                                         rtol=4 * _EPS), int(k), d))
        return sorted(roots)

    def _record_step(self, stepper, dense, t_end: float, stop) -> None:
        """Samples of the step just taken, up to ``t_end`` (an acting event's time, or the step's end)."""
        D = self.D
        if self._next_rec is not None:
            step_dt = self.cfg.record_dt
            while self._next_rec <= t_end + self.tol:
                if dense is None:
                    dense = stepper.dense_output()
                tt = min(self._next_rec, t_end)
                y = dense(tt)
                self.eval_all(tt, y, D)
                self.rec.sample(tt, y)
                self._rec_k += 1
                self._next_rec = self.t0 + self._rec_k * step_dt
        elif stop is not None:
            self.eval_all(t_end, stop[3], D)
            self.rec.sample(t_end, stop[3])
        else:
            self.eval_all(stepper.t, stepper.y, D)
            self.rec.sample(stepper.t, stepper.y)

    def _failed(self, stepper, message: str) -> None:
        """The stepper gave up (its step collapsed): name the block with the fastest dynamics."""
        cfg = self.cfg
        self.t = float(stepper.t)
        np.copyto(self.X, stepper.y)
        block, lam = fastest_mode(self.ev, self.t, self.X)
        grown = _fastest_growing(self.ev, self.last_good, self.X)
        if lam is None and grown is not None:
            block = grown
        hint = self.stiffness_hint(block, lam)
        if grown is not None and np.abs(self.X).max() > 1e6 * (1.0 + np.abs(self.last_good).max()):
            hint += f"; block '{grown}' has the fastest-growing state ({np.abs(self.X).max():.3g}): it may escape"
        raise SolverFailureError(f"solver '{cfg.solver}' failed at t = {self.t:.9g} s: {message}{hint}. "
                                 f"Try a stiff solver ('radau', 'bdf') or check the model.",
                                 time=self.t, result=self.result("error", message), block=block, eigenvalue=lam)

    STALL_STEPS = 20000

    def on_checkpoint(self, now: float) -> None:
        """Warn once when an explicit solver crawls: its step is bounded by a stiff block's fast mode."""
        if self._stall_warned or self.cfg.solver not in EXPLICIT_ADAPTIVE or self.n_steps < self.STALL_STEPS:
            return
        span = self.t_final - self.t0
        mean_h = (self.t - self.t0) / self.n_steps
        if mean_h * 1e5 > span:  # on course to finish within 1e5 steps
            return
        self._stall_warned = True
        block, lam = fastest_mode(self.ev, self.t, self.X)
        if block is None or abs(lam) * mean_h < 0.1:
            return  # small steps without a fast mode: accuracy, not stiffness, bounds them
        warnings.warn(f"solver '{self.cfg.solver}' has taken {self.n_steps} steps to reach t = {self.t:.6g} s of "
                      f"{self.t_final:g} s (mean step {mean_h:.3g} s){self.stiffness_hint(block, lam)}",
                      StiffnessWarning, stacklevel=2)


_EPS = float(np.finfo(float).eps)


def _active(side: np.ndarray, g_new: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Guards that crossed (or reached) zero in their direction over a step, from the side last seen.

    A guard reaching zero crosses once: it is then on its new side (:func:`_update_side`), so
    a guard that stays at zero, or starts a step at the zero it just reached, does not cross again."""
    up = (side < 0) & (g_new >= 0)
    down = (side > 0) & (g_new <= 0)
    mask = up & (direction >= 0) | down & (direction <= 0)
    return np.nonzero(mask)[0]


def _update_side(side: np.ndarray, g: np.ndarray) -> None:
    """The side of every guard seen off zero in ``g``; a guard at zero keeps the side it has."""
    nz = g != 0.0
    side[nz] = np.sign(g[nz])


_SAMPLES = 8


def _root(fn, a: float, b: float, side: float) -> float:
    """The zero of ``fn`` in [a, b] reached from ``side`` (brentq to a few ulps).

    ``b`` when ``fn`` does not change sign over the step (it reached zero at its end). A step that
    starts at the zero (a guard a reset left there) is sampled for a point on ``side``, the
    crossing lying after it; without one the guard returned at once (the caller's Zeno check)."""
    from scipy.optimize import brentq
    fa, fb = fn(a), fn(b)
    if fb == 0.0 or (fa > 0.0) == (fb > 0.0) and fa != 0.0:
        return b
    if fa == 0.0:
        for j in range(1, _SAMPLES):  # points ever closer to the start: 1/2, 1/8, ... 2^-43 of the step
            s = a + (b - a) * 2.0 ** (1 - 6 * j)
            if s > a and fn(s) * side > 0.0:
                break
        else:
            return math.nan
        a = s
    return brentq(fn, a, b, xtol=4 * _EPS, rtol=4 * _EPS)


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

