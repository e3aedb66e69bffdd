"""Counterexamples and upper bounds on the certifiable level: local searches, never proofs.

* :func:`search`: IPOPT from the best of them, maximising Vdot on ``{V = rho}``; a point counts only
  when outward-rounded intervals confirm ``V <= rho`` and ``Vdot >= 0`` there.
* :func:`upper_bound`: along rays, the first state where ``Vdot >= 0``; the smallest V among them, polished by
  IPOPT (min V subject to ``Vdot >= 0`` away from the equilibrium), bounds rho* from above.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import casadi as ca

from .bnb import Problem
from .intervals import enclose
from .levels import level_points

__all__ = ["search", "upper_bound", "verified"]


def _joined(problem: Problem, e: np.ndarray, rho: float, k: int = 400) -> bool:
    """Whether V <= rho along the segment from the equilibrium to ``e`` (so ``e`` lies in the component of
    the level set that contains the equilibrium; checked at ``k`` points, a sample)."""
    v, _ = problem.values(np.linspace(0.0, 1.0, k)[:, None] * e[None, :])
    return bool(np.all(v <= rho * (1 + 1e-12)))


def verified(problem: Problem, e: np.ndarray, rho: float) -> bool:
    """Whether ``V(e) <= rho``, ``Vdot(e) >= 0`` and ``V(e) > 0`` hold with outward rounding."""
    e = np.asarray(e, dtype=float)[None, :]
    vl, vh = enclose(problem.fV, e, e)
    dl, _ = enclose(problem.fD, e, e)
    return bool(vh[0, 0] <= rho and dl[0, 0] >= 0 and vl[0, 0] > 0)


def _ipopt(problem: Problem, objective: Any, g: Any, lbg: Any, ubg: Any, x0: np.ndarray) -> tuple[np.ndarray, bool]:
    e = problem.e
    nlp = {"x": e, "f": objective, "g": g}
    solver = ca.nlpsol("s", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                           "ipopt.max_iter": 200, "ipopt.tol": 1e-12})
    sol = solver(x0=x0, lbg=lbg, ubg=ubg)
    return np.asarray(sol["x"], dtype=float).ravel(), solver.stats().get("success", False)


def search(problem: Problem, rho: float, starts: int = 6, seed: int = 0,
           box: np.ndarray | None = None) -> tuple[np.ndarray | None, float]:
    """A counterexample on the level set ``{V = rho}``, if the local search finds one (inside ``[-box, box]``,
    the box of the component that contains the equilibrium, when given).

    Returns
    -------
    (ndarray or None, float)
        The verified point (error coordinates) or None, and the largest Vdot found on ``{V = rho}``.
    """
    pts = level_points(problem, rho, seed=seed)
    if pts.shape[0] == 0:
        return None, float("nan")
    _, d = problem.values(pts)
    best = float(np.max(d))
    order = np.argsort(-d)[:starts]
    cands = [pts[i] for i in order]
    for x0 in list(cands):
        x, _ = _ipopt(problem, -problem.Vdot, problem.V, rho, rho, x0)
        if np.all(np.isfinite(x)):
            cands.append(x)
    for x in cands:
        for shrink in (1.0, 1 - 1e-12, 1 - 1e-9, 1 - 1e-6):
            xs = x * shrink
            if (box is not None and np.any(np.abs(xs) > box)) or not _joined(problem, xs, rho):
                continue
            v, dd = problem.values(xs[None, :])
            if v[0] <= rho:
                best = max(best, float(dd[0]))
            if verified(problem, xs, rho):
                return xs, max(best, float(dd[0]))
    return None, best


def upper_bound(problem: Problem, *, rho_max: float, k: int | None = None, steps: int = 150,
                seed: int = 0) -> tuple[float, np.ndarray | None]:
    """An upper bound on rho*: V at a verified state where ``Vdot >= 0`` (inf if none is found below
    ``rho_max``), with that state."""
    n = problem.n
    k = k or (360 if n == 2 else 300 * n)
    ends = level_points(problem, rho_max, k=k, seed=seed)
    if ends.shape[0] == 0:
        return float("inf"), None
    s = np.linspace(0.0, 1.0, steps + 1)[1:]
    X = (s[None, :, None] * ends[:, None, :]).reshape(-1, n)
    v, d = problem.values(X)
    v = v.reshape(ends.shape[0], steps)
    d = d.reshape(ends.shape[0], steps)
    hit = d >= 0
    # the first sign change of each ray beyond the innermost tenth (Vdot rounds to >= 0 near 0 sometimes)
    hit[:, : max(1, steps // 50)] = False
    rays = np.where(hit.any(axis=1))[0]
    if rays.size == 0:
        return float("inf"), None
    first = hit[rays].argmax(axis=1)
    vals = v[rays, first]
    order = np.argsort(vals)[:4]
    r, i = rays[order], first[order]
    a = np.where(i > 0, s[np.maximum(i - 1, 0)], 0.0)
    b = s[i]
    for _ in range(60):  # bisect the crossing on each ray, all at once
        m = 0.5 * (a + b)
        _, dm = problem.values(m[:, None] * ends[r])
        a, b = np.where(dm >= 0, a, m), np.where(dm >= 0, m, b)
    best, point = float("inf"), None
    for j in range(len(r)):
        x0 = b[j] * ends[r[j]]
        x, _ = _ipopt(problem, problem.V, ca.vertcat(problem.Vdot, ca.sumsqr(problem.e)),
                      [0.0, 0.25 * float(np.sum(x0 ** 2))], [ca.inf, ca.inf], x0)
        for y in (x, x0):
            if not np.all(np.isfinite(y)):
                continue
            for grow in (1.0, 1 + 1e-12, 1 + 1e-10, 1 + 1e-8, 1 + 1e-6):
                z = y * grow
                vl, vh = enclose(problem.fV, z[None, :], z[None, :])
                dl, _ = enclose(problem.fD, z[None, :], z[None, :])
                if dl[0, 0] >= 0 and vh[0, 0] < best:
                    best, point = float(vh[0, 0]), z
                    break
    return best, point
