"""Points on a level set ``{V = rho}``: the first crossing along each of many rays from the equilibrium."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["level_points"]


def _directions(n: int, k: int, seed: int) -> np.ndarray:
    if n == 2:
        th = np.linspace(0.0, 2 * np.pi, k, endpoint=False) + 0.123
        return np.c_[np.cos(th), np.sin(th)]
    u = np.random.default_rng(seed).standard_normal((k, n))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _V(problem: Any, X: np.ndarray) -> np.ndarray:
    return problem.values(X)[0]


def level_points(problem: Any, rho: float, k: int = 400, seed: int = 0, r_max: float = 1e6) -> np.ndarray:
    """Points with ``V = rho`` (to 1e-12 relative), one per direction that reaches that level."""
    U = _directions(problem.n, k, seed)
    lo = np.zeros(k)
    H = np.asarray(problem.fHV(np.zeros(problem.n)), dtype=float)
    top = float(np.max(np.linalg.eigvalsh(0.5 * (H + H.T)))) / 2 if np.all(np.isfinite(H)) else 0.0
    start = 0.5 * np.sqrt(rho / top) if top > 0 else 1e-3   # half the quadratic part's reach: inside
    hi = np.full(k, start)
    inside = _V(problem, hi[:, None] * U) < rho
    hi = np.where(inside, hi, 1e-3 * start)                  # if not, start from far closer
    for _ in range(3000):  # grow in small steps until past the level (a V with poles is not jumped over)
        below = _V(problem, hi[:, None] * U) < rho
        if not np.any(below) or np.all(hi >= r_max):
            break
        lo = np.where(below, hi, lo)
        hi = np.where(below, np.minimum(hi * 1.01, r_max), hi)
    ok = _V(problem, hi[:, None] * U) >= rho
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = _V(problem, mid[:, None] * U) < rho
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return (lo[:, None] * U)[ok]


