"""Euler and classic RK4 on a fixed grid; steps split at acting events and at off-grid sample hits."""

from __future__ import annotations

import math

import numpy as np

from ..result import EventRecord
from .run import Run, _NonFinite, _crossings

__all__ = ["FixedStep"]


class FixedStep(Run):
    """Euler and classic RK4 on a fixed grid ``t0 + k dt``; steps are split at events and off-grid samples."""

    def _stage_buffers(self):
        n = self.nx
        self.Kmat = np.zeros((4, n))  # the stages as rows: the RK4 combination is one matrix product
        self.K = list(self.Kmat)
        self._w_h, self._w = None, np.zeros(4)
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
        if h != self._w_h:
            self._w[:] = (h / 6.0, h / 3.0, h / 3.0, h / 6.0)
            self._w_h = h
        if K1 is self.K[0]:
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
        if cfg.solver == "rk4" and not n_events and next_hit == math.inf and bar is None:
            grid = self._plain_steps(n_grid - 1, rec_every)
            t = t0 + grid * h
            self.t = t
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
            if n_events:  # event location restarts the step from here; nothing else needs the copies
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
        g = 0
        try:
            for g in range(n):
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
            g = n
        finally:
            self.n_steps += g
            self.n_evals += g  # the end-of-step evaluations; _step counts its three stages
        return n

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


