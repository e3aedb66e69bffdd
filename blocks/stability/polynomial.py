"""The closed loop as polynomials: exact for polynomial expressions, per region for piecewise ones, and as
Taylor models (a polynomial plus a bounded remainder variable) for smooth functions.

:class:`Poly` is a sparse polynomial ``{exponents: coefficient}`` in ``n`` state variables and ``m``
remainder variables. :func:`pieces` walks the CasADi expression graph (:mod:`.graph`) with polynomial
values and returns one :class:`Piece` per region of the state space:

* ``fmin``/``fmax``/``fabs``/comparisons/``if_else``/``sign`` split on the sign of a polynomial switching
  function; each region carries its inequalities ``g(x) >= 0``;
* with ``box=`` given, a smooth non-polynomial function ``h`` of a polynomial argument ``q`` becomes its
  Taylor polynomial about ``q(0)`` of order ``k`` plus ``xi (q - q(0))^k``, where the new variable ``xi``
  lies in the interval enclosure of ``h^(k)(range of q over the box) / k!`` (Lagrange's remainder, enclosed
  with :mod:`.intervals`): valid for every state in the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product
from typing import Any, Sequence

import numpy as np

import casadi as ca

from .graph import walk
from .intervals import Intervals, enclose

__all__ = ["Poly", "Piece", "NotPolynomial", "pieces", "to_casadi"]


class NotPolynomial(Exception):
    """The expression contains an operation that has no polynomial form here."""


class Poly:
    """A sparse polynomial: ``terms`` maps exponent tuples (length ``nv``) to float coefficients."""

    __slots__ = ("nv", "terms")

    def __init__(self, nv: int, terms: dict | None = None) -> None:
        self.nv = nv
        self.terms = {k: v for k, v in (terms or {}).items() if v != 0.0}

    @classmethod
    def constant(cls, nv: int, c: float) -> "Poly":
        return cls(nv, {(0,) * nv: float(c)})

    @classmethod
    def var(cls, nv: int, i: int) -> "Poly":
        e = [0] * nv
        e[i] = 1
        return cls(nv, {tuple(e): 1.0})

    @property
    def degree(self) -> int:
        return max((sum(k) for k in self.terms), default=0)

    def is_constant(self) -> bool:
        return all(sum(k) == 0 for k in self.terms)

    def value0(self) -> float:
        return self.terms.get((0,) * self.nv, 0.0)

    def __add__(self, o: "Poly") -> "Poly":
        t = dict(self.terms)
        for k, v in o.terms.items():
            t[k] = t.get(k, 0.0) + v
        return Poly(self.nv, t)

    def __neg__(self) -> "Poly":
        return Poly(self.nv, {k: -v for k, v in self.terms.items()})

    def __sub__(self, o: "Poly") -> "Poly":
        return self + (-o)

    def __mul__(self, o: "Poly") -> "Poly":
        t: dict = {}
        for k1, v1 in self.terms.items():
            for k2, v2 in o.terms.items():
                k = tuple(a + b for a, b in zip(k1, k2))
                t[k] = t.get(k, 0.0) + v1 * v2
        return Poly(self.nv, t)

    def scale(self, c: float) -> "Poly":
        return Poly(self.nv, {k: c * v for k, v in self.terms.items()})

    def power(self, n: int) -> "Poly":
        r = Poly.constant(self.nv, 1.0)
        for _ in range(n):
            r = r * self
        return r

    def diff(self, i: int) -> "Poly":
        t = {}
        for k, v in self.terms.items():
            if k[i]:
                e = list(k)
                e[i] -= 1
                t[tuple(e)] = v * k[i]
        return Poly(self.nv, t)

    def extend(self, nv: int) -> "Poly":
        return Poly(nv, {k + (0,) * (nv - self.nv): v for k, v in self.terms.items()})

    def key(self) -> tuple:
        """A hashable form (coefficients rounded to 12 digits), for recognising the same switch twice."""
        return tuple(sorted((k, float(f"{v:.12g}")) for k, v in self.terms.items()))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Values at points ``X`` of shape ``(N, nv)``."""
        X = np.atleast_2d(X)
        out = np.zeros(X.shape[0])
        for k, v in self.terms.items():
            out = out + v * np.prod(X ** np.asarray(k), axis=1)
        return out

    def enclose(self, lo: Sequence[float], hi: Sequence[float]) -> tuple[float, float]:
        """An enclosure of the polynomial over a box (outward-rounded interval arithmetic)."""
        I = Intervals()
        np_state = np.seterr(all="ignore")
        acc = (0.0, 0.0)
        xs = [(np.array([lo[i]]), np.array([hi[i]])) for i in range(self.nv)]
        for k, v in self.terms.items():
            term = (np.array([v]), np.array([v]))
            for i, e in enumerate(k):
                if e:
                    term = I.mul(term, I.pow(xs[i], (float(e), float(e))))
            acc = I.add(acc, term)
        np.seterr(**np_state)
        return float(np.min(acc[0])), float(np.max(acc[1]))


def to_casadi(p: Poly, x: Any) -> Any:
    """The polynomial as a CasADi expression of the column ``x`` (its first ``nv`` entries)."""
    e = ca.SX(0)
    for k, v in p.terms.items():
        m = ca.SX(v)
        for i, a in enumerate(k):
            if a:
                m = m * x[i] ** a
        e = e + m
    return e


@dataclass
class Piece:
    """One region of the state space and the closed loop's polynomials there.

    Attributes
    ----------
    exprs : list of Poly
        The expressions' polynomials (in the ``n`` states and the remainder variables).
    regions : list of Poly
        Inequalities ``g(x) >= 0`` that describe the region (empty: everywhere).
    xi_bounds : list of (float, float)
        Range of each remainder variable (Taylor models), index ``n + j``.
    """

    exprs: list
    regions: list = field(default_factory=list)
    xi_bounds: list = field(default_factory=list)


class _Branch(Exception):
    def __init__(self, key: tuple, g: Poly) -> None:
        self.key, self.g = key, g


class _Algebra:
    """Polynomial values; piecewise operations consult (or request) a decision on a switching sign."""

    def __init__(self, n: int, decisions: dict, box: Any, order: int, max_xi: int) -> None:
        self.n = n
        self.decisions = decisions     # key -> +1 (g >= 0) or -1 (g <= 0)
        self.used: list = []           # (key, g) in order of use
        self.box = box
        self.order = order
        self.max_xi = max_xi
        self.xis: list = []            # (lo, hi) of each remainder variable
        self.nv = n + max_xi

    def const(self, c):
        return Poly.constant(self.nv, c)

    def _sign(self, g: Poly) -> int:
        if g.is_constant():
            return 1 if g.value0() >= 0 else -1
        key = g.key()
        if key not in self.decisions:
            raise _Branch(key, g)
        if key not in [k for k, _ in self.used]:
            self.used.append((key, g))
        return self.decisions[key]

    add = staticmethod(lambda a, b: a + b)
    sub = staticmethod(lambda a, b: a - b)
    mul = staticmethod(lambda a, b: a * b)
    neg = staticmethod(lambda a: -a)
    sq = staticmethod(lambda a: a * a)
    twice = staticmethod(lambda a: a.scale(2.0))

    def div(self, a, b):
        if b.is_constant() and b.value0() != 0:
            return a.scale(1.0 / b.value0())
        return a * self._smooth("inv", b)

    def inv(self, a):
        return self.div(self.const(1.0), a)

    def pow(self, a, b):
        if b.is_constant():
            c = b.value0()
            if c == round(c) and 0 <= c <= 16:
                return a.power(int(round(c)))
            if c == round(c) and c < 0 and a.is_constant():
                return self.const(a.value0() ** c)
            return self._smooth(("pow", c), a)
        raise NotPolynomial("a power with a state-dependent exponent")

    def fmin(self, a, b):
        return a if self._sign(b - a) > 0 else b

    def fmax(self, a, b):
        return b if self._sign(b - a) > 0 else a

    def fabs(self, a):
        return a if self._sign(a) > 0 else -a

    def sign(self, a):
        return self.const(1.0 if self._sign(a) > 0 else -1.0)

    def lt(self, a, b):
        return self.const(1.0 if self._sign(a - b) < 0 else 0.0)

    def le(self, a, b):
        return self.lt(a, b)

    def eq(self, a, b):
        d = a - b
        if d.is_constant():
            return self.const(1.0 if d.value0() == 0 else 0.0)
        return self.const(0.0)  # equality holds on a set of measure zero: the regions ignore it

    def ne(self, a, b):
        return self.const(1.0 - self.eq(a, b).value0())

    def _truth(self, a) -> bool:
        if not a.is_constant():
            return self._sign(a) != 0 and True  # a non-constant condition: nonzero except on a null set
        return a.value0() != 0

    def not_(self, a):
        return self.const(0.0 if self._truth(a) else 1.0)

    def and_(self, a, b):
        return self.const(1.0 if self._truth(a) and self._truth(b) else 0.0)

    def or_(self, a, b):
        return self.const(1.0 if self._truth(a) or self._truth(b) else 0.0)

    def if_else_zero(self, c, x):
        return x if self._truth(c) else self.const(0.0)

    def _smooth(self, name: Any, q: Poly) -> Poly:
        """Taylor model of a smooth unary function of ``q``: polynomial + xi (q - q0)^k, xi bounded."""
        if q.is_constant():
            return self.const(float(_unary(name)(ca.DM(q.value0()))))
        if self.box is None:
            raise NotPolynomial(f"'{name}' of a state-dependent argument")
        if len(self.xis) >= self.max_xi:
            raise NotPolynomial("more smooth non-polynomial terms than Taylor remainder variables allowed")
        k = self.order
        q0 = q.value0()
        s = ca.SX.sym("s")
        h = _unary(name)(s)
        ders = [h]
        for _ in range(k):
            ders.append(ca.gradient(ders[-1], s))
        at0 = [float(ca.Function("d", [s], [d])(q0)) for d in ders[:k]]
        lo, hi = q.extend(self.nv).enclose(*self._box())
        dk = ca.Function("dk", [s], [ders[k]])
        rl, rh = enclose(dk, np.array([[lo]]), np.array([[hi]]))
        fact = float(math.factorial(k))
        xlo, xhi = float(rl[0, 0]) / fact, float(rh[0, 0]) / fact
        if not (np.isfinite(xlo) and np.isfinite(xhi)):
            raise NotPolynomial(f"'{name}' is not smooth on the range of its argument")
        xlo, xhi = np.nextafter(xlo, -np.inf), np.nextafter(xhi, np.inf)
        d = q - self.const(q0)
        out = self.const(0.0)
        dj = self.const(1.0)
        for j in range(k):
            out = out + dj.scale(at0[j] / math.factorial(j))
            dj = dj * d
        xi = Poly.var(self.nv, self.n + len(self.xis))
        self.xis.append((xlo, xhi))
        return out + xi * dj

    def _box(self):
        lo = list(self.box[0]) + [b[0] for b in self.xis] + [0.0] * (self.nv - self.n - len(self.xis))
        hi = list(self.box[1]) + [b[1] for b in self.xis] + [0.0] * (self.nv - self.n - len(self.xis))
        return lo, hi


def _unary(name: Any):
    if isinstance(name, tuple):  # ("pow", c)
        return lambda s: s ** name[1]
    table = {"inv": lambda s: 1.0 / s, "sqrt": ca.sqrt, "sin": ca.sin, "cos": ca.cos, "tan": ca.tan,
             "exp": ca.exp, "log": ca.log, "tanh": ca.tanh, "atan": ca.atan, "asin": ca.asin, "acos": ca.acos,
             "sinh": ca.sinh, "cosh": ca.cosh, "erf": ca.erf, "log1p": ca.log1p, "expm1": ca.expm1}
    return table[name]


def _smooth_method(name: str):
    return lambda self, a: self._smooth(name, a)


for _name in ("sqrt", "sin", "cos", "tan", "exp", "log", "tanh", "atan", "asin", "acos", "sinh", "cosh", "erf",
              "log1p", "expm1"):
    setattr(_Algebra, _name, _smooth_method(_name))


def _refuse(name):
    def fn(self, *a):
        raise NotPolynomial(f"'{name}' has no polynomial form")
    return fn


for _name in ("floor", "ceil", "atan2", "copysign", "hypot"):
    setattr(_Algebra, _name, _refuse(_name))


def pieces(fn: Any, n: int, *, box: Any = None, order: int = 3, max_xi: int = 4,
           max_regions: int = 64) -> tuple[list[Piece], int]:
    """The polynomial pieces of ``fn(x)`` (an SX function of one input of ``n`` nonzeros).

    Parameters
    ----------
    fn : casadi.Function
    n : int
        Number of state variables.
    box : (array_like, array_like), optional
        ``(lo, hi)`` of the states: enables Taylor models of smooth functions, valid on this box.
    order : int
        Taylor order ``k`` (the remainder multiplies ``(q - q0)^k``).
    max_xi : int
        Most remainder variables allowed.
    max_regions : int
        Most regions enumerated.

    Returns
    -------
    (list of Piece, int)
        The pieces (switching decisions that no point of the box can take are kept: they only add
        conditions) and the number of variables ``n + m`` of their polynomials.

    Raises
    ------
    NotPolynomial
        When an operation has no polynomial form (a smooth function without ``box``, ``floor``, ...).
    """
    found: list[Piece] = []
    todo: list[dict] = [{}]
    nv = n + (max_xi if box is not None else 0)
    while todo:
        dec = todo.pop()
        alg = _Algebra(n, dec, box, order, max_xi if box is not None else 0)
        xs = [Poly.var(alg.nv, i) for i in range(n)]
        try:
            outs = walk(fn, [xs], alg)
        except _Branch as br:
            for s in (1, -1):
                todo.append({**dec, br.key: s})
            if len(found) + len(todo) > max_regions:
                raise NotPolynomial(f"more than {max_regions} regions of the piecewise terms")
            continue
        regions = [g if dec[key] > 0 else -g for key, g in alg.used]
        found.append(Piece([o for out in outs for o in out], regions, list(alg.xis)))
    return found, nv
