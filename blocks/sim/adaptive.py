"""scipy's adaptive and stiff integrators between sample hits, events through their root finder."""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from ..result import EventRecord
from .run import Run, _NonFinite

__all__ = ["Adaptive"]


class Adaptive(Run):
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

