"""2-vectors and 2x2 matrices as tuples of scalars: one arithmetic for numpy floats and CasADi SX.

On the numpy path the scalars are Python floats (``ndarray.tolist()``), whose
arithmetic is about ten times cheaper than numpy's on tiny arrays; on the
CasADi path they are SX scalars. Either way the same expressions run, so the
numeric and symbolic results agree to rounding. Matrices are row-major
``(a00, a01, a10, a11)``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["vec", "mat", "to_vec", "to_mat", "mv", "mtv", "mm", "mt", "minv", "vadd", "vsub", "vscale"]

V2 = tuple
M2 = tuple


def vec(xp: Any, v: Any) -> V2:
    """``(v0, v1)`` from a numpy ``(2,)`` array or a CasADi ``(2, 1)`` column."""
    if xp.symbolic:
        return (v[0], v[1])
    try:
        return tuple(v.tolist())
    except AttributeError:  # a list or tuple
        return (v[0], v[1])


def mat(xp: Any, a: Any) -> M2:
    """``(a00, a01, a10, a11)`` from a ``(2, 2)`` numpy array or CasADi matrix."""
    if xp.symbolic:
        return (a[0, 0], a[0, 1], a[1, 0], a[1, 1])
    return tuple(a.ravel().tolist())


def to_vec(xp: Any, v: V2) -> Any:
    return xp.stack([v[0], v[1]])


def to_mat(xp: Any, a: M2) -> Any:
    return xp.matrix([[a[0], a[1]], [a[2], a[3]]])


def mv(a: M2, v: V2) -> V2:
    """``A v``."""
    return (a[0] * v[0] + a[1] * v[1], a[2] * v[0] + a[3] * v[1])


def mtv(a: M2, v: V2) -> V2:
    """``A^T v``."""
    return (a[0] * v[0] + a[2] * v[1], a[1] * v[0] + a[3] * v[1])


def mm(a: M2, b: M2) -> M2:
    """``A B``."""
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


def mt(a: M2) -> M2:
    """``A^T``."""
    return (a[0], a[2], a[1], a[3])


def minv(a: M2) -> M2:
    """``A^-1`` by the adjugate formula."""
    det = a[0] * a[3] - a[1] * a[2]
    return (a[3] / det, -a[1] / det, -a[2] / det, a[0] / det)


def vadd(a: V2, b: V2) -> V2:
    return (a[0] + b[0], a[1] + b[1])


def vsub(a: V2, b: V2) -> V2:
    return (a[0] - b[0], a[1] - b[1])


def vscale(s: Any, a: V2) -> V2:
    return (s * a[0], s * a[1])
