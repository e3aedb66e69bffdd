"""Array namespaces that let one block function run on numpy and on CasADi.

Block math is written once against a namespace ``xp`` (``ctx.xp`` inside a
block). :data:`NUMPY` binds the names straight to numpy functions, so the
numeric path pays no wrapper cost; :data:`CASADI` maps them to CasADi so the
same code builds symbolic expressions for fusion, linearization, stability
checks and FMU export.

Conventions (both backends)
---------------------------
* A vector of length n is ``(n,)`` in numpy and an ``(n, 1)`` column in CasADi.
  Use ``xp.dot(a, b)`` for the inner product of two vectors, ``A @ v`` for a
  matrix times a vector, ``xp.outer(a, b)`` for ``a b^T``.
* Build vectors with ``xp.stack([a, b, ...])`` (from float scalars: on numpy it is
  ``np.array`` itself, so ``xp.stack([0, 1])`` would be an integer array) and matrices with
  ``xp.matrix([[a, b], [c, d]])``; do not call ``np.array`` on values that
  may be symbolic.
* Branches on values use ``xp.where(cond, a, b)`` (both sides are evaluated).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

try:  # CasADi is a hard dependency, but keep numpy-only use importable.
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

__all__ = ["NUMPY", "CASADI", "is_symbolic", "namespace_of", "require_casadi"]


def require_casadi(what: str) -> None:
    """Raise a clear ``ImportError`` when CasADi, which ``what`` needs, is not installed.

    Parameters
    ----------
    what : str
        The part of the package that needs it (named in the message).
    """
    if ca is None:
        raise ImportError(f"{what} needs CasADi, which is not installed: pip install 'casadi>=3.6'. The "
                          f"interpreted engine (blocks.simulate without fused=True) works without it.")


def _np_matrix(rows):
    return np.array(rows, dtype=float)


def _np_sign(x):
    return np.sign(x)


NUMPY = SimpleNamespace(
    name="numpy",
    symbolic=False,
    pi=math.pi,
    sin=np.sin, cos=np.cos, tan=np.tan, tanh=np.tanh, exp=np.exp, log=np.log,
    sqrt=np.sqrt, abs=np.abs, arctan2=np.arctan2, arcsin=np.arcsin, arccos=np.arccos,
    sign=_np_sign,
    maximum=np.maximum, minimum=np.minimum,
    where=np.where,
    dot=np.dot,
    outer=np.outer,
    solve=np.linalg.solve,
    inv=np.linalg.inv,
    det=np.linalg.det,
    sum=np.sum,
    norm=np.linalg.norm,
    stack=np.array,  # bound directly: a wrapper would cost a call per output on the hot path
    matrix=_np_matrix,
    zeros=np.zeros,
    ones=np.ones,
    eye=np.eye,
    diag=np.diag,
    reshape=np.reshape,
    concat=np.concatenate,
    asarray=np.asarray,
)


def _ca_shape(shape):
    if isinstance(shape, int):
        return (shape, 1)
    shape = tuple(shape)
    if len(shape) == 0:
        return (1, 1)
    if len(shape) == 1:
        return (shape[0], 1)
    return shape


def _ca_stack(items):
    return ca.vertcat(*items)


def _ca_matrix(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def _ca_where(cond, a, b):
    return ca.if_else(cond, a, b)


def _ca_dot(a, b):
    return ca.dot(a, b)


def _ca_outer(a, b):
    return ca.mtimes(a, ca.transpose(b))


def _ca_solve(A, b):
    return ca.solve(A, b)


def _ca_zeros(shape):
    return ca.DM.zeros(*_ca_shape(shape))


def _ca_ones(shape):
    return ca.DM.ones(*_ca_shape(shape))


def _ca_eye(n):
    return ca.DM.eye(n)


def _ca_diag(v):
    return ca.diag(v)


def _ca_sum(x, axis=None):
    if axis is None:
        return ca.sum1(ca.sum2(x))
    return ca.sum1(x) if axis == 0 else ca.sum2(x)


def _ca_norm(x):
    return ca.norm_2(x)


def _ca_reshape(x, shape):
    # CasADi reshapes column-major; reading the transpose column-major is reading x row-major.
    r, c = _ca_shape(shape)
    return ca.transpose(ca.reshape(ca.transpose(x), c, r))


def _ca_concat(items):
    return ca.vertcat(*items)


def _ca_asarray(x, dtype=None):
    return x


if ca is not None:
    CASADI = SimpleNamespace(
        name="casadi",
        symbolic=True,
        pi=math.pi,
        sin=ca.sin, cos=ca.cos, tan=ca.tan, tanh=ca.tanh, exp=ca.exp, log=ca.log,
        sqrt=ca.sqrt, abs=ca.fabs, arctan2=ca.atan2, arcsin=ca.asin, arccos=ca.acos,
        sign=ca.sign,
        maximum=ca.fmax, minimum=ca.fmin,
        where=_ca_where,
        dot=_ca_dot,
        outer=_ca_outer,
        solve=_ca_solve,
        inv=ca.inv,
        det=ca.det,
        sum=_ca_sum,
        norm=_ca_norm,
        stack=_ca_stack,
        matrix=_ca_matrix,
        zeros=_ca_zeros,
        ones=_ca_ones,
        eye=_ca_eye,
        diag=_ca_diag,
        reshape=_ca_reshape,
        concat=_ca_concat,
        asarray=_ca_asarray,
    )
else:  # pragma: no cover
    CASADI = None


def is_symbolic(value: Any) -> bool:
    """True if ``value`` is a CasADi symbolic or numeric matrix type."""
    return ca is not None and isinstance(value, (ca.SX, ca.MX))


def namespace_of(*values: Any) -> SimpleNamespace:
    """Return :data:`CASADI` if any value is symbolic, else :data:`NUMPY`."""
    return CASADI if any(is_symbolic(v) for v in values) else NUMPY
