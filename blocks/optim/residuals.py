"""The compiled residuals of one experiment: rollout samples at the measured times minus the data.

Measured samples that fall on the step grid (to 1e-9 of a step) are taken from the grid column;
a sample between two columns is the linear interpolation of the two (a constant sparse matrix).
``dt`` defaults to the data's smallest sample spacing divided into steps of at most 10 ms, so
equally spaced data always lies on the grid.
"""

from __future__ import annotations

import hashlib
from typing import Any, Sequence

import numpy as np

from ..errors import SolverConfigError

__all__ = ["default_dt", "interpolation", "residual_function"]


def default_dt(times: Sequence[np.ndarray], t0: float = 0.0, largest: float = 1e-2) -> float:
    """A step that divides the smallest spacing of the sample times (and their distance from ``t0``)."""
    ts = np.unique(np.concatenate([np.asarray(t, float).ravel() for t in times] + [[t0]]))
    gaps = np.diff(ts)
    gaps = gaps[gaps > 1e-12]
    if not len(gaps):
        return largest
    spacing = float(f"{float(np.min(gaps)):.10g}")  # 0.05, not the 0.04999999999999716 of a linspace
    return spacing / max(1, int(np.ceil(spacing / largest - 1e-9)))


def interpolation(times: np.ndarray, grid: np.ndarray, dt: float) -> tuple[list[int], list[int], list[float]]:
    """Triplets (row, column, weight) of the matrix taking grid samples to the values at ``times``."""
    rows, cols, vals = [], [], []
    n = len(grid)
    for i, t in enumerate(np.asarray(times, float).ravel()):
        if t < grid[0] - 1e-9 * dt or t > grid[-1] + 1e-9 * dt:
            raise SolverConfigError(f"a measured sample at t = {t:g} s lies outside the run "
                                    f"[{grid[0]:g}, {grid[-1]:g}] s", parameter="data")
        k = int(np.clip(np.searchsorted(grid, t), 0, n - 1))
        if abs(grid[k] - t) <= 1e-9 * dt:
            rows.append(i), cols.append(k), vals.append(1.0)
            continue
        if k > 0 and abs(grid[k - 1] - t) <= 1e-9 * dt:
            rows.append(i), cols.append(k - 1), vals.append(1.0)
            continue
        a = (t - grid[k - 1]) / (grid[k] - grid[k - 1])
        rows += [i, i]
        cols += [k - 1, k]
        vals += [1.0 - a, a]
    return rows, cols, vals


def data_key(data: dict[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """A hash of the measured times and shapes (not the values: those are inputs of the function)."""
    h = hashlib.sha256()
    for name in sorted(data):
        t, y = data[name]
        h.update(name.encode())
        h.update(np.ascontiguousarray(np.asarray(t, float)).tobytes())
        h.update(repr(np.shape(y)).encode())
    return h.hexdigest()[:16]


def residual_function(rollout: Any, data: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[Any, int]:
    """``(theta, x0_free, p, x0, z0, u, y, w) -> (r, dr/dtheta, dr/dx0_free)`` with ``r = w (model - y)``.

    ``y`` and ``w`` are the measured values and their weights, flattened signal by signal
    (``sorted(data)``), each sample's row of a vector signal in order.
    """
    import casadi as ca
    f = rollout.function
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    S = f(*ins)
    pieces = []
    for name in sorted(data):
        t, _ = data[name]
        sl, _shape = rollout.signals[name]
        rows, cols, vals = interpolation(t, rollout.times, rollout.dt)
        W = ca.DM.triplet(rows, cols, ca.DM(vals), len(np.ravel(t)), len(rollout.times))
        pieces.append(ca.vec(ca.mtimes(W, S[:, sl]).T))
    model = ca.vertcat(*pieces)
    n = model.numel()
    y, w = ca.MX.sym("y", n), ca.MX.sym("w", n)
    r = w * (model - y)
    fn = ca.Function("estimate_residuals", ins + [y, w], [r, ca.jacobian(r, ins[0]), ca.jacobian(r, ins[1])],
                     [f.name_in(i) for i in range(f.n_in())] + ["y", "w"], ["r", "J_theta", "J_x0"])
    return fn, n
