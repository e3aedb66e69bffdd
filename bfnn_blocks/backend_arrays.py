"""Small array helpers that behave the same on :data:`blocks.backend.NUMPY` and ``CASADI``.

They cover what the backend namespace does not: a row-major flatten/unflatten
that agrees between numpy and CasADi (CasADi reshapes column-major), a
minimum over a vector, and explicit 2x2 inverses (one formula on both
backends, so numeric and symbolic results agree to rounding).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

__all__ = ["to_matrix", "to_vector", "vmin", "inv2", "scalar_ns", "MATH"]


def _where(cond: Any, a: Any, b: Any) -> Any:
    return a if cond else b


def _sign(v: Any) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


MATH = SimpleNamespace(
    name="math", symbolic=False, pi=math.pi,
    sin=math.sin, cos=math.cos, tan=math.tan, tanh=math.tanh, exp=math.exp, sqrt=math.sqrt,
    abs=abs, where=_where, sign=_sign, maximum=max, minimum=min,
)
"""Scalar namespace for the numpy path: Python's math on floats is ~10x faster than numpy on scalars."""


def scalar_ns(xp: Any) -> Any:
    """Namespace for *scalar* math: :data:`MATH` on the numpy path, ``xp`` itself (CasADi) otherwise.

    The same expression then evaluates on floats (fast) or on CasADi SX
    scalars (symbolic); ``where`` evaluates both arguments on either backend.
    """
    return xp if xp.symbolic else MATH


def to_matrix(xp: Any, v: Any, rows: int, cols: int) -> Any:
    """Unflatten a row-major vector of length ``rows*cols`` into a ``(rows, cols)`` matrix."""
    if xp.symbolic:
        return ca.transpose(ca.reshape(v, cols, rows))
    return np.reshape(v, (rows, cols))


def to_vector(xp: Any, m: Any) -> Any:
    """Flatten a matrix row-major (numpy ``(n,)``, CasADi ``(n, 1)``)."""
    if xp.symbolic:
        return ca.reshape(ca.transpose(m), -1, 1)
    return np.ravel(m)


def vmin(xp: Any, v: Any) -> Any:
    """Smallest element of a vector."""
    return ca.mmin(v) if xp.symbolic else np.min(v)


def inv2(xp: Any, a: Any) -> Any:
    """Inverse of a 2x2 matrix by the adjugate formula (same arithmetic on both backends)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    return xp.matrix([[a[1, 1] / det, -a[0, 1] / det], [-a[1, 0] / det, a[0, 0] / det]])
