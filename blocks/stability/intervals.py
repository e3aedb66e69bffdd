"""Interval arithmetic with outward rounding, vectorised over many boxes, on CasADi's expression graph.

A value is a pair ``(lo, hi)`` of float arrays (one entry per box). Every operation returns an enclosure of
the exact real result: for ``+ - * /`` and ``sqrt`` (correctly rounded in IEEE 754) each bound moves one
ulp outward (``numpy.nextafter``); for library functions (``sin``, ``exp``, ...), whose results are within
an ulp or two of the truth but not guaranteed correctly rounded, each bound moves outward by
:data:`LIBM_ULPS` ulps. Ranges of non-monotone functions use their critical points (``sin`` at
``pi/2 + 2 k pi``, ...), found with a margin so that rounding cannot hide one. An operation that may be
undefined on the box (``log`` of an interval reaching 0, a division by an interval containing 0) returns
``[-inf, inf]``, which no test passes: it can only make a proof fail, never succeed.

:func:`enclose` evaluates a :class:`casadi.Function` of one vector input over boxes ``lo <= x <= hi``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .graph import walk

__all__ = ["Intervals", "enclose", "LIBM_ULPS"]

LIBM_ULPS = 4
"""Outward widening of library-function results, in ulps (their documented accuracy is below 1-2 ulps)."""

_INF = np.inf
_TWO_PI = 2.0 * np.pi


def _down(a: Any) -> Any:
    return np.nextafter(a, -_INF)


def _up(a: Any) -> Any:
    return np.nextafter(a, _INF)


def _widen(lo: Any, hi: Any, k: int = LIBM_ULPS) -> tuple[Any, Any]:
    tiny = 4.0 * np.finfo(float).tiny
    return (lo - k * np.spacing(np.abs(lo)) - tiny, hi + k * np.spacing(np.abs(hi)) + tiny)


def _clean(lo: Any, hi: Any) -> tuple[Any, Any]:
    """NaN bounds (0 * inf, inf - inf) become the whole line."""
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo = np.where(bad, -_INF, lo)
        hi = np.where(bad, _INF, hi)
    return lo, hi


def _contains_point(lo: Any, hi: Any, phase: float, period: float = _TWO_PI) -> Any:
    """Whether ``[lo, hi]`` contains ``phase + k period`` for an integer k (with a margin of rounding)."""
    m = 1e-12 * (1.0 + np.abs(lo) + np.abs(hi))
    return np.ceil((lo - m - phase) / period) <= np.floor((hi + m - phase) / period)


class Intervals:
    """The interval algebra for :func:`blocks.stability.graph.walk`."""

    def const(self, c: float) -> tuple[float, float]:
        return (c, c)

    def add(self, a, b):
        return _clean(_down(a[0] + b[0]), _up(a[1] + b[1]))

    def sub(self, a, b):
        return _clean(_down(a[0] - b[1]), _up(a[1] - b[0]))

    def neg(self, a):
        return (-a[1], -a[0])

    def twice(self, a):
        return (2.0 * a[0], 2.0 * a[1])  # exact

    def mul(self, a, b):
        with np.errstate(invalid="ignore"):
            p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
        lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
        hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
        return _clean(_down(lo), _up(hi))

    def inv(self, a):
        return self.div((1.0, 1.0), a)

    def div(self, a, b):
        zero = (b[0] <= 0.0) & (b[1] >= 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo, hi = self.mul(a, (_down(1.0 / b[1]), _up(1.0 / b[0])))
        return _clean(np.where(zero, -_INF, lo), np.where(zero, _INF, hi))

    def sq(self, a):
        lo2, hi2 = _down(a[0] * a[0]), _up(a[1] * a[1])
        lo = np.where(a[0] >= 0, lo2, np.where(a[1] <= 0, _down(a[1] * a[1]), 0.0))
        hi = np.where(a[0] >= 0, hi2, np.where(a[1] <= 0, _up(a[0] * a[0]), np.maximum(_up(a[0] * a[0]), hi2)))
        return np.maximum(lo, 0.0), hi

    def pow(self, a, b):
        c = np.asarray(b[0])
        if not (np.all(b[0] == b[1]) and c.size == 1):
            return self.exp(self.mul(b, self.log(a)))
        c = float(c)
        if c == round(c) and abs(c) <= 64:
            n = int(abs(round(c)))
            r = (1.0, 1.0)
            base = a
            while n:  # square and multiply, every step enclosed
                if n & 1:
                    r = self.mul(r, base)
                n >>= 1
                if n:
                    base = self.sq(base)
            return self.inv(r) if c < 0 else r
        lo, hi = a  # non-integer power: defined for a >= 0, monotone
        with np.errstate(invalid="ignore"):
            out = _widen(np.power(np.maximum(lo, 0.0), c), np.power(np.maximum(hi, 0.0), c))
        if c < 0:
            out = _widen(np.power(np.maximum(hi, 0.0), c), np.power(np.maximum(lo, 0.0), c))
        bad = lo < 0
        return _clean(np.where(bad, -_INF, out[0]), np.where(bad, _INF, out[1]))

    def sqrt(self, a):
        bad = a[0] < 0
        with np.errstate(invalid="ignore"):
            lo, hi = _down(np.sqrt(np.maximum(a[0], 0.0))), _up(np.sqrt(np.maximum(a[1], 0.0)))
        return np.where(bad, -_INF, np.maximum(lo, 0.0)), np.where(bad, _INF, hi)

    def _monotone(self, fn, a, lower=-_INF, upper=_INF):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            lo, hi = _widen(fn(a[0]), fn(a[1]))
        return _clean(np.maximum(lo, lower), np.minimum(hi, upper))

    def exp(self, a):
        return self._monotone(np.exp, a, 0.0)

    def expm1(self, a):
        return self._monotone(np.expm1, a, -1.0)

    def log(self, a):
        bad = a[0] <= 0
        lo, hi = self._monotone(np.log, (np.where(bad, 1.0, a[0]), a[1]))
        return np.where(bad, -_INF, lo), np.where(bad, _INF, hi)

    def log1p(self, a):
        bad = a[0] <= -1
        lo, hi = self._monotone(np.log1p, (np.where(bad, 0.0, a[0]), a[1]))
        return np.where(bad, -_INF, lo), np.where(bad, _INF, hi)

    def tanh(self, a):
        return self._monotone(np.tanh, a, -1.0, 1.0)

    def atan(self, a):
        return self._monotone(np.arctan, a, -np.pi / 2 - 1e-15, np.pi / 2 + 1e-15)

    def sinh(self, a):
        return self._monotone(np.sinh, a)

    def erf(self, a):
        from scipy.special import erf
        return self._monotone(erf, a, -1.0, 1.0)

    def asin(self, a):
        bad = (a[0] < -1) | (a[1] > 1)
        lo, hi = self._monotone(np.arcsin, (np.clip(a[0], -1, 1), np.clip(a[1], -1, 1)))
        return np.where(bad, -_INF, lo), np.where(bad, _INF, hi)

    def acos(self, a):
        lo, hi = self.asin(a)
        return self.sub((np.pi / 2, np.pi / 2), (lo, hi))

    def cosh(self, a):
        lo, hi = self._monotone(np.cosh, self.fabs(a), 1.0)
        return lo, hi

    def sin(self, a):
        lo, hi = a
        with np.errstate(invalid="ignore"):
            s0, s1 = np.sin(lo), np.sin(hi)
        rlo, rhi = _widen(np.minimum(s0, s1), np.maximum(s0, s1))
        wide = ~(hi - lo < _TWO_PI)
        rhi = np.where(wide | _contains_point(lo, hi, np.pi / 2), 1.0, np.minimum(rhi, 1.0))
        rlo = np.where(wide | _contains_point(lo, hi, -np.pi / 2), -1.0, np.maximum(rlo, -1.0))
        return rlo, rhi

    def cos(self, a):
        lo, hi = a
        with np.errstate(invalid="ignore"):
            c0, c1 = np.cos(lo), np.cos(hi)
        rlo, rhi = _widen(np.minimum(c0, c1), np.maximum(c0, c1))
        wide = ~(hi - lo < _TWO_PI)
        rhi = np.where(wide | _contains_point(lo, hi, 0.0), 1.0, np.minimum(rhi, 1.0))
        rlo = np.where(wide | _contains_point(lo, hi, np.pi), -1.0, np.maximum(rlo, -1.0))
        return rlo, rhi

    def tan(self, a):
        lo, hi = a
        pole = ~(hi - lo < np.pi) | _contains_point(lo, hi, np.pi / 2, np.pi)
        rlo, rhi = self._monotone(np.tan, a)
        return np.where(pole, -_INF, rlo), np.where(pole, _INF, rhi)

    def atan2(self, y, x):
        # for x > 0, atan2 = atan(y / x) is monotone in y and in x on the box: its corners bound it;
        # elsewhere (the branch cut, the origin) the whole range
        with np.errstate(invalid="ignore"):
            c = [np.arctan2(yy, xx) for yy in y for xx in x]
        lo, hi = _widen(np.minimum.reduce(c), np.maximum.reduce(c))
        right = x[0] > 0
        return np.where(right, lo, -np.pi - 1e-15), np.where(right, hi, np.pi + 1e-15)

    def hypot(self, a, b):
        return self.sqrt(self.add(self.sq(a), self.sq(b)))

    def fabs(self, a):
        lo, hi = a
        rlo = np.where(lo >= 0, lo, np.where(hi <= 0, -hi, 0.0))
        rhi = np.maximum(np.abs(lo), np.abs(hi))
        return rlo, rhi

    def fmin(self, a, b):
        return np.minimum(a[0], b[0]), np.minimum(a[1], b[1])

    def fmax(self, a, b):
        return np.maximum(a[0], b[0]), np.maximum(a[1], b[1])

    def sign(self, a):
        return np.where(a[0] > 0, 1.0, np.where(a[0] == 0, 0.0, -1.0)), np.where(a[1] < 0, -1.0,
                                                                                np.where(a[1] == 0, 0.0, 1.0))

    def copysign(self, a, b):
        m = self.fabs(a)
        return self.mul(m, self.sign(b))  # sign(0) = 0 widens, never narrows

    def floor(self, a):
        return np.floor(a[0]), np.floor(a[1])

    def ceil(self, a):
        return np.ceil(a[0]), np.ceil(a[1])

    # comparisons give {0, 1}; [0, 1] when the box holds both answers
    def lt(self, a, b):
        return np.where(a[1] < b[0], 1.0, 0.0), np.where(a[0] >= b[1], 0.0, 1.0)

    def le(self, a, b):
        return np.where(a[1] <= b[0], 1.0, 0.0), np.where(a[0] > b[1], 0.0, 1.0)

    def eq(self, a, b):
        same = (a[0] == a[1]) & (b[0] == b[1]) & (a[0] == b[0])
        apart = (a[1] < b[0]) | (b[1] < a[0])
        return np.where(same, 1.0, 0.0), np.where(apart, 0.0, 1.0)

    def ne(self, a, b):
        lo, hi = self.eq(a, b)
        return 1.0 - hi, 1.0 - lo

    def not_(self, a):
        return np.where(a[1] == 0, 1.0, 0.0), np.where((a[0] > 0) | (a[1] < 0), 0.0, 1.0)

    def and_(self, a, b):
        na, nb = self.not_(a), self.not_(b)
        return 1.0 - np.maximum(na[1], nb[1]), 1.0 - np.maximum(na[0], nb[0])

    def or_(self, a, b):
        na, nb = self.not_(a), self.not_(b)
        return 1.0 - np.minimum(na[1], nb[1]), 1.0 - np.minimum(na[0], nb[0])

    def if_else_zero(self, c, x):
        true = (c[0] > 0) | (c[1] < 0)       # c != 0 on the whole box
        false = (c[0] == 0) & (c[1] == 0)
        lo = np.where(true, x[0], np.where(false, 0.0, np.minimum(x[0], 0.0)))
        hi = np.where(true, x[1], np.where(false, 0.0, np.maximum(x[1], 0.0)))
        out = _Selected(_clean(lo, hi))
        out.cond, out.value, out.undecided = c, x, ~(true | false)
        return out


class _Negated(tuple):
    """``not c``, remembering ``c``."""


class _Selected(tuple):
    """``if_else_zero(c, x)``, remembering ``c`` and ``x``: CasADi writes ``if_else(c, a, b)`` as
    ``if_else_zero(c, a) + if_else_zero(not c, b)``, whose sum on a box where ``c`` is undecided is the
    hull of ``a`` and ``b`` (not the hulls of each with 0, added)."""


def _not(self, a):
    lo, hi = Intervals._not_plain(self, a)
    out = _Negated((lo, hi))
    out.source = a
    return out


def _add(self, a, b):
    s = Intervals._add_plain(self, a, b)
    if isinstance(a, _Selected) and isinstance(b, _Selected):
        ca_, cb = a.cond, b.cond
        if getattr(cb, "source", None) is ca_ or getattr(ca_, "source", None) is cb:
            u = a.undecided | b.undecided
            lo = np.where(u, np.minimum(a.value[0], b.value[0]), s[0])
            hi = np.where(u, np.maximum(a.value[1], b.value[1]), s[1])
            return _clean(lo, hi)
    return s


Intervals._not_plain = Intervals.not_
Intervals._add_plain = Intervals.add
Intervals.not_ = _not
Intervals.add = _add


_ALGEBRA = Intervals()


def enclose(fn: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of every output nonzero of ``fn(x)`` over the boxes ``lo <= x <= hi``.

    Parameters
    ----------
    fn : casadi.Function
        SX function of one input of ``n`` nonzeros, dense outputs.
    lo, hi : ndarray, shape (N, n)
        The boxes.

    Returns
    -------
    (ndarray, ndarray)
        Lower and upper bounds, shape ``(N, m)`` with ``m`` the total number of output nonzeros.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    N = lo.shape[0]
    inputs = [[(lo[:, i], hi[:, i]) for i in range(lo.shape[1])]]
    with np.errstate(all="ignore"):  # overflow to inf and 0 * inf are handled (they widen to the whole line)
        outs = walk(fn, inputs, _ALGEBRA)
    flat = [v for o in outs for v in o]
    L = np.empty((N, len(flat)))
    H = np.empty((N, len(flat)))
    for j, (a, b) in enumerate(flat):
        L[:, j] = a
        H[:, j] = b
    return L, H
