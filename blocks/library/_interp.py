"""Piecewise interpolation written on both backends (used by the table and data blocks).

On numpy the breakpoint search is ``searchsorted`` (O(log n)); on CasADi, where no
search exists, the same piecewise function is a sum over the segments of clipped or
stepped terms (O(n) operations, no branches), which agree with the numpy path to rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None


def step(xp: Any, cond: Any) -> Any:
    """1.0 where ``cond`` holds, else 0.0 (element-wise)."""
    return cond if xp.symbolic else np.where(cond, 1.0, 0.0)


def locate(x: np.ndarray, u: Any, clip: bool) -> tuple[np.ndarray, np.ndarray]:
    """Numpy: segment index ``i`` (``x[i] <= u < x[i+1]``, end segments extended) and fraction in it."""
    u = np.asarray(u, dtype=float)
    i = np.clip(np.searchsorted(x, u, side="right") - 1, 0, len(x) - 2)
    f = (u - x[i]) / (x[i + 1] - x[i])
    return i, (np.clip(f, 0.0, 1.0) if clip else f)


def linear(xp: Any, x: np.ndarray, y: Any, u: Any, clip: bool) -> Any:
    """Piecewise-linear interpolation of ``(x, y)`` at ``u`` (element-wise in ``u``).

    ``y`` holds one value per breakpoint (leading axis); its trailing axes, if any, are
    interpolated alike (numpy only). ``clip`` holds the end values outside ``[x[0], x[-1]]``;
    otherwise the end segments are extended.
    """
    if not xp.symbolic:
        i, f = locate(x, u, clip)
        y = np.asarray(y, dtype=float)
        return y[i] + (y[i + 1] - y[i]) * f if y.ndim == 1 else y[i] + (y[i + 1] - y[i]) * f[..., None]
    n = len(x)
    out = y[0] * ca.DM.ones(u.shape) if u.numel() > 1 else y[0]
    for k in range(n - 1):
        lo, hi = float(x[k]), float(x[k + 1])
        v = u
        if clip or k > 0:
            v = ca.fmax(v, lo)
        if clip or k < n - 2:
            v = ca.fmin(v, hi)
        out = out + (y[k + 1] - y[k]) / (hi - lo) * (v - lo)
    return out


def nearest(xp: Any, x: np.ndarray, y: Any, u: Any) -> Any:
    """Nearest-breakpoint value (a tie goes to the lower breakpoint, as scipy's ``interp1d``)."""
    mid = 0.5 * (x[1:] + x[:-1])
    if not xp.symbolic:
        return np.asarray(y, dtype=float)[np.searchsorted(mid, np.asarray(u, dtype=float), side="left")]
    out = y[0] * ca.DM.ones(u.shape) if u.numel() > 1 else y[0]
    for k, m in enumerate(mid):
        out = out + (y[k + 1] - y[k]) * (u > float(m))
    return out


def hold(xp: Any, x: np.ndarray, y: Any, u: Any) -> Any:
    """Right-continuous zero-order hold: ``y[i]`` for ``x[i] <= u < x[i+1]`` (``y[0]`` before ``x[0]``)."""
    if not xp.symbolic:
        i = np.clip(np.searchsorted(x, np.asarray(u, dtype=float), side="right") - 1, 0, len(x) - 1)
        return np.asarray(y, dtype=float)[i]
    out = y[0]
    for k in range(1, len(x)):
        out = out + (y[k] - y[k - 1]) * (u >= float(x[k]))
    return out


def cubic_basis(x: np.ndarray) -> np.ndarray:
    """``B`` of shape (n - 1, 4, n): the not-a-knot cubic spline of data ``y`` has coefficients ``B @ y``.

    The spline is linear in its data, so the coefficients of each unit vector give the map
    (``scipy.interpolate.CubicSpline``, the spline of scipy's ``interp1d(kind="cubic")``).
    """
    from scipy.interpolate import CubicSpline
    n = len(x)
    basis = np.zeros((n - 1, 4, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        basis[:, :, j] = CubicSpline(x, e).c.T  # c is (4, n-1), highest power first
    return basis


def cubic(xp: Any, x: np.ndarray, basis: np.ndarray, y: Any, u: Any, clip: bool) -> Any:
    """Evaluate the spline with coefficients ``basis @ y`` at ``u`` (end polynomials extended unless ``clip``)."""
    n = len(x)
    if not xp.symbolic:
        u = np.asarray(u, dtype=float)
        if clip:
            u = np.clip(u, x[0], x[-1])
        c = basis @ np.asarray(y, dtype=float)          # (n-1, 4)
        i = np.clip(np.searchsorted(x, u, side="right") - 1, 0, n - 2)
        d = u - x[i]
        ci = c[i]
        return ((ci[..., 0] * d + ci[..., 1]) * d + ci[..., 2]) * d + ci[..., 3]
    if clip:
        u = ca.fmin(ca.fmax(u, float(x[0])), float(x[-1]))
    out = 0
    for k in range(n - 1):
        c = [sum(float(basis[k, q, j]) * y[j] for j in range(n) if basis[k, q, j] != 0.0) for q in range(4)]
        d = u - float(x[k])
        poly = ((c[0] * d + c[1]) * d + c[2]) * d + c[3]
        if n == 2:
            mask = 1
        elif k == 0:
            mask = 1 - (u >= float(x[1]))
        elif k == n - 2:
            mask = u >= float(x[k])
        else:
            mask = (u >= float(x[k])) - (u >= float(x[k + 1]))
        out = out + mask * poly
    return out
