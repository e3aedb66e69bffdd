"""The fixed-step schemes of :mod:`blocks.schemes` on a grid; steps split at acting events and off-grid sample hits."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..errors import ZenoError
from ..result import EventRecord
from ..schemes import scheme
from .excursion import excursion_time, sign_changed
from .driver import Run, _NonFinite, _crossings

__all__ = ["FixedStep"]


def _scaled(h: float, f: Fraction) -> float:
    """``h * f`` as ``(h * num) / den``, trivial factors left out (``h / 2``, ``h / 6``, ``h``)."""
    num = h if f.numerator == 1 else h * f.numerator
    return num if f.denominator == 1 else num / f.denominator


class FixedStep(Run):
    """A fixed-step scheme (``cfg.solver``) on the grid ``t0 + k dt``; steps are split at events and off-grid samples."""

    def zeno_window(self) -> float:
        return self.cfg.dt

    def _stage_buffers(self):
        n = self.nx
        sch = self.scheme = scheme(self.cfg.solver)
        self.Kmat = np.zeros((sch.stages, n))  # the stages as rows: the new state is one matrix product
        self.K = list(self.Kmat)
        self.K_scratch = np.zeros(n)  # derivatives of evaluations that are no stage (event location)
        self._w_h, self._w, self._rows = None, np.zeros(sch.stages), []
        self.Xn = np.zeros(n)  # candidate next state
        self.last_good = self.X.copy()

    def _coefficients(self, h: float) -> None:
        """The stage times, the stage rows' and the weights' factors of ``h`` (recomputed when h changes).

        A factor is ``h * f`` with ``f`` reduced, as ``(h * num) / den`` (``h / 2``, ``h / 6``): the
        values do not depend on how the tableau's fractions are written.
        """
        sch = self.scheme
        self._rows = [(_scaled(h, sch.c[i]), [(j, _scaled(h, f)) for j, f in enumerate(row) if f != 0])
                      for i, row in enumerate(sch.a) if i]
        self._w[:] = [_scaled(h, f) for f in sch.b]
        self._terms = [(j, w) for j, w in enumerate(self._w) if sch.b[j] != 0]
        self._w_h = h

    def _step(self, t: float, X: np.ndarray, h: float, K1: np.ndarray, out: np.ndarray) -> None:
        """One step of the scheme from (t, X) with K1 = f(t, X) already known; result into ``out``.

        A stage point is ``X + sum_j (h a_ij) K_j`` (one term: ``(h a_ij) K_j + X``), the new
        state ``sum_j (h b_j) K_j + X`` as one matrix product of the weights and the stage rows.
        """
        ev = self.ev
        E = ev.E
        if h != self._w_h:
            self._coefficients(h)
        ks = self.K
        for i, (dt, terms) in enumerate(self._rows, start=1):
            j, w = terms[0]
            np.multiply(K1 if j == 0 else ks[j], w, out=E)
            for j, w in terms[1:]:
                E += (K1 if j == 0 else ks[j]) * w
            E += X
            ev.eval_deriv(t + dt, ks[i])
        self.n_evals += len(self._rows)
        if len(self._terms) == 1:  # one weight (Euler): no matrix product
            j, w = self._terms[0]
            np.multiply(K1 if j == 0 else ks[j], w, out=out)
        elif K1 is ks[0]:
            np.dot(self._w, self.Kmat, out=out)
        else:  # event location re-steps from a saved K1
            np.dot(self._w[1:], self.Kmat[1:], out=out)
            out += self._w[0] * K1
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
            self.eval_all(t + theta * h, tmp, self.K_scratch)
            return float(spec.guard(c))

        g1 = g(1.0)
        if g1 == 0.0:
            return 1.0
        lo = self._bracket_lo.pop(k, 0.0)  # a re-crossing after a reset is bracketed away from the reset
        theta = brentq(g, lo, 1.0, xtol=max(self.cfg.event_tol / h, 1e-15), rtol=8.9e-16, maxiter=200)
        return theta

    RECROSS_SAMPLES = 8

    def _recrossing(self, g: np.ndarray, t: float, X: np.ndarray, h: float, K1: np.ndarray) -> list:
        """The crossing a step missed because its guard was left at zero by a reset and came back within the step.

        A reset leaves its guard at (or near) zero, moving away from the crossed side. If the step
        that follows ends on the crossed side again, the guard crossed back inside the step: the
        strict sign test at the step's ends cannot see it. The step is sampled at
        RECROSS_SAMPLES points to bracket that crossing; if it is too fast to bracket, events
        are closer together than the step can resolve and the run stops (ZenoError).
        """
        k, side, t_reset = self._armed
        self._armed = None
        if g[k] * side >= 0.0:
            return []
        path, spec = self.ev.event_list[k]
        d = -side
        if spec.direction not in (0, d):
            return []
        c = self.ev.ctxs[path]
        tmp = np.empty_like(X)
        for i in range(1, self.RECROSS_SAMPLES):
            theta = i / self.RECROSS_SAMPLES
            self._step(t, X, theta * h, K1, tmp)
            self.eval_all(t + theta * h, tmp, self.K_scratch)
            if float(spec.guard(c)) * side > 0.0:
                last = theta
                break
        else:
            self.eval_all(t + h, self.X, self.K[0])
            self.t = t
            np.copyto(self.X, X)
            raise ZenoError(
                f"event '{spec.name}' of block '{path}' fired again less than one step (dt = {self.cfg.dt:g} s) "
                f"after its reset at t = {t_reset:.9g} s, too fast to locate: events accumulate (Zeno "
                f"behaviour) or come faster than the step resolves. Reduce dt, use an adaptive solver "
                f"(solver='rk45'), end the run before t = {t_reset:.6g} s, or add a terminal event that stops it",
                time=t, result=self.result("error", "Zeno"), block=path)
        for i in range(int(round(last * self.RECROSS_SAMPLES)) + 1, self.RECROSS_SAMPLES):
            theta = i / self.RECROSS_SAMPLES  # the last sample still on the reset's side
            self._step(t, X, theta * h, K1, tmp)
            self.eval_all(t + theta * h, tmp, self.K_scratch)
            if float(spec.guard(c)) * side <= 0.0:
                break
            last = theta
        self._bracket_lo[k] = last
        self.eval_all(t + h, self.X, self.K[0])  # restore the evaluation at the step's end
        return [(k, d)]

    def _arm(self, k: int, t_e: float) -> None:
        """After the reset of event ``k``: which side its guard moves to, so that a quick return is caught."""
        path, spec = self.ev.event_list[k]
        c = self.ev.ctxs[path]
        g0 = float(spec.guard(c))
        if g0 != 0.0 and abs(g0) > 1e-9:
            side = 1.0 if g0 > 0.0 else -1.0
        else:  # at the zero: a small step along the flow says where the guard goes
            D = np.empty(self.nx)
            self.ev.eval_deriv(t_e, D)
            delta = 1e-6 * self.cfg.dt
            X = self.X
            np.copyto(self.ev.E, X + delta * D)
            self.ev.eval_all(t_e + delta, np.empty(self.nx))
            g1 = float(spec.guard(c))
            side = 1.0 if g1 > g0 else (-1.0 if g1 < g0 else 0.0)
            self.eval_all(t_e, X, self.K[0])
        self._armed = (k, side, t_e) if side != 0.0 else None

    def _run(self) -> None:
        self._stage_buffers()
        self._armed, self._bracket_lo = None, {}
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
        # initial instant: modes, outputs, updates, guards, first sample
        self.reach(t)
        self.eval_all(t, X, K1)
        self.refresh_stop()
        if self.stop_due(t):
            self.final_instant(t, X, K1)
        if self.do_updates(t):
            self.eval_all(t, X, K1)
            if self.stop_due(t):  # an update asked for the end of the run now
                self.final_instant(t, X, K1)
        self.check_finite(t, K1)
        g_prev = ev.eval_guards().copy() if n_events else None
        # the guards one step further back, for the test of an excursion through zero within a step
        g_older_buf = np.zeros(n_events)
        g_older, t_older = None, t
        self.rec.sample(t, X)
        next_hit = self.next_hit()
        n_grid = int(math.floor((tf - t0) / h + 1e-9))
        bar, bar_every, bar_last = self.progress, max(1, n_grid // 200), t0
        # a diagram of discrete blocks alone: at a hit, eval_hit computes every output, so the evaluation
        # at the step's end would be done twice
        hits_only = self.nx == 0 and not n_events and ev.hits_cover_updates
        # the plain loop steps by dt exactly; Euler keeps the general loop (its step the difference of
        # grid times, equal to dt to rounding), so its trajectories stay what they have been
        if cfg.solver != "euler" and not n_events and next_hit == math.inf and bar is None and not self.has_switches:
            grid = self._plain_steps(n_grid - 1, rec_every)
            t = t0 + grid * h
            self.t = t
        while t < tf - tol:
            # where this step ends: next grid point, cut at the next sample hit and at t_final
            target = t0 + (grid + 1) * h
            if target > tf + tol:
                target = tf
            on_grid = True
            cut = min(next_hit, self.next_sw)  # a step ends at a sample hit and at a known switch time
            if cut < target - tol:
                target, on_grid = cut, False
            if abs(target - tf) <= tol:
                target = tf
            hstep = target - t
            if n_events:  # event location restarts the step from here; nothing else needs the copies
                np.copyto(K1_prev, K1)
                np.copyto(self.last_good, X)
            if self.nx:  # a diagram of discrete blocks has nothing to integrate
                self._step(t, X, hstep, K1, Xn)
                self.check_finite(target, Xn)
                np.copyto(X, Xn)
            t_prev = t
            skipped = hits_only and abs(target - next_hit) <= tol
            if not skipped:
                self.eval_all(target, X, K1)
            t = target
            self.t = t
            self.n_steps += 1
            if n_events:
                g = ev.eval_guards()
                crossed = _crossings(g_prev, g, ev.event_list)
                if self._armed is not None:
                    if not crossed:
                        crossed = self._recrossing(g, t_prev, self.last_good, hstep, K1_prev)
                    self._armed = None
                if not crossed and g_older is not None:
                    inside = self._inner_excursion(t_older, g_older, t_prev, g_prev, t, g, K1_prev)
                    if inside is not None:  # a guard went through zero and back within the step: end it there
                        t, on_grid, hstep = inside, False, inside - t_prev
                        g = ev.eval_guards()
                        crossed = _crossings(g_prev, g, ev.event_list)
                if crossed:
                    t, on_grid = self._handle_events(crossed, t_prev, hstep, K1_prev, g_prev, t, on_grid)
                    g = ev.eval_guards()
                    g_older = None  # a reset makes the guards' history useless for the excursion test
                else:
                    g_older, t_older = g_older_buf, t_prev
                    np.copyto(g_older_buf, g_prev)
                g_prev[:] = g
            if self.at_switch(t):  # the modes change here, at the step's end: the next step sees the new piece
                self.reach(t)
                self.eval_all(t, X, K1)
                if n_events:
                    g_prev[:] = ev.eval_guards()  # a jump at a switch is not a crossing
                    g_older = None
            if abs(t - next_hit) <= tol:
                if self.stop_due(t):
                    self.final_instant(t, X, K1)
                if self.do_updates(t):
                    self.eval_all(t, X, K1)
                    if self.stop_due(t):
                        self.final_instant(t, X, K1)
                    if n_events:
                        g_prev[:] = ev.eval_guards()
                        g_older = None  # discrete changes may move the guards: no history across them
                elif skipped:
                    self.eval_all(t, X, K1)
                next_hit = self.next_hit_after_updates()
            if on_grid and abs(t - (t0 + (grid + 1) * h)) <= tol:
                grid += 1
                if grid % rec_every == 0:
                    self.rec.sample(t, X)
                if bar is not None and grid % bar_every == 0:
                    bar.update(round(t - bar_last, 6)); bar_last = t
            if self.n_steps >= self.next_check:
                self.checkpoint()
        if self.rec.n == 0 or self.rec.t[self.rec.n - 1] < t - tol:
            self.rec.sample(t, X)

    def _plain_steps(self, n: int, rec_every: int) -> int:
        """The first ``n`` grid steps of a diagram with nothing to locate or apply (no events, no updates).

        The general loop's steps without its per-step decisions (step cuts, sample hits, guards).
        The last step is left to the general loop, which also ends the run exactly at t_final.
        Returns the number of steps taken.
        """
        if n <= 0:
            return 0
        X, rec, step, eval_all = self.X, self.rec, self._step, self.ev.eval_all
        E, K1 = self.ev.E, self.K[0]
        copyto, total, finite = np.copyto, np.add.reduce, math.isfinite
        t0, h = self.t0, self.cfg.dt
        g = done = 0
        # chunks of steps between checkpoints keep the run limits out of the inner loop
        chunk = 1024 if self.cfg.max_steps is None and self.cfg.max_wall_time is None else self.CHECK_EVERY
        try:
            while done < n:
                end = min(n, done + chunk, self.next_check)
                for g in range(done, end):
                    t = t0 + g * h
                    self.t = t
                    step(t, X, h, K1, E)  # the stage buffer is free after the last stage: the new state goes there
                    t_next = t0 + (g + 1) * h
                    if not finite(float(total(E))):
                        raise _NonFinite(t_next, E.copy())
                    eval_all(t_next, K1)
                    copyto(X, E)
                    if (g + 1) % rec_every == 0:
                        rec.sample(t_next, X)
                self.n_steps += end - done
                self.n_evals += end - done  # the end-of-step evaluations; _step counts the other stages
                done = g = end
                self.t = t0 + done * h
                if self.n_steps >= self.next_check:
                    self.checkpoint()
        finally:
            self.n_steps += g - done
            self.n_evals += g - done
        return n

    def _inner_excursion(self, t_a: float, g_a: np.ndarray, t_b: float, g_b: np.ndarray, t_c: float,
                         g_c: np.ndarray, K1_prev: np.ndarray) -> float | None:
        """Where a guard crossed zero and came back within the step [t_b, t_c], or None.

        A candidate time from :func:`~blocks.sim.excursion.excursion_time` is checked by integrating
        the step again to it (RK4 from the step's start, as event location does) and looking at
        the guards there. Confirmed, the step ends at that time, with the state and evaluation
        there: the crossing before it is an ordinary one, and the one after it comes in the next
        step. Not confirmed, the end of the step stays.
        """
        found = excursion_time(t_a, g_a, t_b, g_b, t_c, g_c)
        if found is None:
            return None
        ev, X, K1 = self.ev, self.X, self.K[0]
        tmp = np.empty_like(X)
        self._step(t_b, self.last_good, found - t_b, K1_prev, tmp)
        self.eval_all(found, tmp, self.K_scratch)
        g = ev.eval_guards()
        # any change of sign counts, of a wanted direction or not: the crossing back may be the wanted one
        if not sign_changed(g_b, g):
            self.eval_all(t_c, X, K1)  # a false alarm: the evaluation at the step's end again
            return None
        np.copyto(X, tmp)
        self.t = found
        self.eval_all(found, X, K1)
        return found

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
        if ev.event_list[k][1].reset is not None:
            self._arm(k, t_e)
        # the step now ends at the event; the loop returns to the grid from here
        return t_e, (th >= 1.0 and on_grid)


