"""Sum-of-squares programs for level sets of Lyapunov functions (cvxpy + Clarabel, an interior-point solver).

A polynomial ``p`` of degree ``2t`` is a sum of squares iff ``p = m' Q m`` with ``Q`` positive semidefinite,
``m`` the monomials of degree ``<= t`` (the Gram matrix). :class:`Program` collects polynomials whose
coefficients are affine in decision variables (:class:`LinPoly`), equalities between them and Gram blocks,
and solves the semidefinite program with cvxpy.

:func:`level_program` is Drake's region-of-attraction program, with one condition per region of a piecewise
closed loop and per Taylor model's remainder variable: for fixed ``V``, maximise ``rho`` subject to::

    (x'x)^d (V - rho) + lambda_r Vdot_r - sum_i s_ri g_ri - sum_j t_rj (xi_j - l_j)(u_j - xi_j)  SOS

for every region ``r`` (``g_ri >= 0`` its inequalities), ``s``, ``t`` SOS. Where ``Vdot_r = 0`` in the
region (for any admissible remainder), ``V >= rho`` follows. :func:`lyapunov_program` is the other half of the
alternation of the SOS literature: the multipliers fixed, a new ``V`` of given degree with ``rho = 1``.

The solution is numerical (a Gram matrix may be slightly indefinite): it is a candidate that
:mod:`.bnb` re-checks, never a proof on its own.
"""

from __future__ import annotations

from itertools import combinations_with_replacement
from typing import Any, Sequence

import numpy as np

from .polynomial import Poly

__all__ = ["LinPoly", "Program", "monomials", "level_program", "lyapunov_program"]


def monomials(nv: int, dmin: int, dmax: int) -> list[tuple]:
    """Exponent tuples of total degree ``dmin..dmax`` in ``nv`` variables."""
    out = []
    for d in range(dmin, dmax + 1):
        for c in combinations_with_replacement(range(nv), d):
            e = [0] * nv
            for i in c:
                e[i] += 1
            out.append(tuple(e))
    return out


class LinPoly:
    """A polynomial whose coefficients are affine in the decision variables: ``{mono: {var: coef}}``,
    with the constant part under the key ``-1`` (var) of each monomial."""

    def __init__(self, terms: dict | None = None) -> None:
        self.terms: dict = terms or {}

    @classmethod
    def known(cls, p: Poly) -> "LinPoly":
        return cls({k: {-1: v} for k, v in p.terms.items()})

    def __add__(self, o: "LinPoly") -> "LinPoly":
        t = {k: dict(v) for k, v in self.terms.items()}
        for k, row in o.terms.items():
            r = t.setdefault(k, {})
            for j, c in row.items():
                r[j] = r.get(j, 0.0) + c
        return LinPoly(t)

    def scale(self, c: float) -> "LinPoly":
        return LinPoly({k: {j: c * v for j, v in row.items()} for k, row in self.terms.items()})

    def __sub__(self, o: "LinPoly") -> "LinPoly":
        return self + o.scale(-1.0)

    def times(self, p: Poly) -> "LinPoly":
        """Product with a known polynomial."""
        t: dict = {}
        for k1, row in self.terms.items():
            for k2, v in p.terms.items():
                k = tuple(a + b for a, b in zip(k1, k2))
                r = t.setdefault(k, {})
                for j, c in row.items():
                    r[j] = r.get(j, 0.0) + c * v
        return LinPoly(t)


class Program:
    """Decision variables, Gram blocks and coefficient equalities of one SDP."""

    def __init__(self) -> None:
        self.n_scalar = 0
        self.grams: list[list[tuple]] = []          # the monomial basis of each block
        self.gram_offset: list[int] = []            # index of each block's first entry
        self.rows: list[tuple[dict, float]] = []    # (sparse row over all variables, right-hand side)
        self.extra: list[Any] = []                  # (kind, data) constraints added at solve time

    def _new(self, k: int) -> list[int]:
        idx = list(range(self.n_scalar, self.n_scalar + k))
        self.n_scalar += k
        return idx

    def scalar(self) -> int:
        return self._new(1)[0]

    def free(self, monos: Sequence[tuple]) -> tuple[LinPoly, list[int]]:
        """A polynomial with one free coefficient per monomial."""
        idx = self._new(len(monos))
        return LinPoly({m: {i: 1.0} for m, i in zip(monos, idx)}), idx

    def sos(self, basis: Sequence[tuple]) -> tuple[LinPoly, int]:
        """``m' Q m`` with a new PSD block ``Q`` over ``basis``; returns it and the block number."""
        s = len(basis)
        off = self._new(s * s)[0]
        self.grams.append(list(basis))
        self.gram_offset.append(off)
        t: dict = {}
        for i in range(s):
            for j in range(s):
                k = tuple(a + b for a, b in zip(basis[i], basis[j]))
                r = t.setdefault(k, {})
                r[off + i * s + j] = r.get(off + i * s + j, 0.0) + 1.0
        return LinPoly(t), len(self.grams) - 1

    def equal(self, p: LinPoly, q: LinPoly) -> None:
        d = p - q
        for k, row in d.terms.items():
            rhs = -row.get(-1, 0.0)
            coefs = {j: c for j, c in row.items() if j != -1 and c != 0.0}
            if coefs or abs(rhs) > 0:
                self.rows.append((coefs, rhs))

    def sos_constraint(self, p: LinPoly, nv: int) -> int:
        """Require ``p`` to be SOS: a Gram block over the monomials its degrees allow (half its lowest
        and highest degree: the Newton polytope's bounds on total degree)."""
        present = [k for k, row in p.terms.items() if any(c != 0.0 for c in row.values())]
        degs = [sum(k) for k in present]
        lo, hi = (min(degs), max(degs)) if degs else (0, 0)
        # Newton polytope bounds: half the lowest and highest total degree, half the top degree per variable
        top = [max((k[i] for k in present), default=0) // 2 for i in range(nv)]
        basis = [m for m in monomials(nv, (lo + 1) // 2, hi // 2) if all(a <= t for a, t in zip(m, top))]
        g, b = self.sos(basis)
        self.equal(p, g)
        return b

    def solve(self, objective: dict, *, solver: str = "CLARABEL", options: dict | None = None,
              psd_extra: Sequence[tuple[list, float]] = ()) -> tuple[np.ndarray, str]:
        """Maximise ``sum objective[j] * v_j``; returns the variable values and the solver status.

        ``psd_extra``: ``(blocks, margin)`` pairs, each a square list of lists of sparse rows ``{var: c}``
        (constant under -1) that must be PSD after subtracting ``margin * I``.
        """
        import cvxpy as cp
        import scipy.sparse as sp
        N = self.n_scalar
        v = cp.Variable(N)
        cons = []
        if self.rows:
            r, c, d = [], [], []
            rhs = np.zeros(len(self.rows))
            for i, (coefs, b) in enumerate(self.rows):
                rhs[i] = b
                for j, a in coefs.items():
                    r.append(i)
                    c.append(j)
                    d.append(a)
            A = sp.csr_matrix((d, (r, c)), shape=(len(self.rows), N))
            cons.append(A @ v == rhs)
        for basis, off in zip(self.grams, self.gram_offset):
            s = len(basis)
            if s == 0:
                continue
            Q = cp.reshape(v[off:off + s * s], (s, s), order="C")
            cons.append(0.5 * (Q + Q.T) >> 0)
            cons.append(Q == Q.T)
        for blockrows, margin in psd_extra:
            m = len(blockrows)
            M = cp.bmat([[sum((c * v[j] if j >= 0 else c) for j, c in blockrows[i][k].items()) + 0.0
                          for k in range(m)] for i in range(m)])
            cons.append(0.5 * (M + M.T) - margin * np.eye(m) >> 0)
        obj = sum(c * v[j] for j, c in objective.items())
        prob = cp.Problem(cp.Maximize(obj), cons)
        import warnings
        try:
            with warnings.catch_warnings():  # an inaccurate solution is reported in the status, and re-checked
                warnings.simplefilter("ignore")
                prob.solve(solver=solver, **(options or {}))
        except cp.error.SolverError as exc:
            return np.full(N, np.nan), f"solver error: {exc}"
        if v.value is None:
            return np.full(N, np.nan), str(prob.status)
        return np.asarray(v.value, dtype=float), str(prob.status)

    def gram(self, values: np.ndarray, b: int) -> np.ndarray:
        s = len(self.grams[b])
        off = self.gram_offset[b]
        return values[off:off + s * s].reshape(s, s)


def _value(lp: LinPoly, values: np.ndarray, nv: int) -> Poly:
    t = {}
    for k, row in lp.terms.items():
        t[k] = sum(c * (values[j] if j >= 0 else 1.0) for j, c in row.items())
    return Poly(nv, t)


def _states(monos: list, n: int) -> list:
    """The monomials free of remainder variables (multipliers need not depend on them)."""
    return [m for m in monos if not any(m[n:])]


def _xx(nv: int, n: int, d: int) -> Poly:
    s = Poly(nv)
    for i in range(n):
        v = Poly.var(nv, i)
        s = s + v * v
    return s.power(d)


def _degrees(V: Poly, vdots: Sequence[Poly], extra: int) -> tuple[int, int]:
    """Degree of lambda and the power d of x'x making both sides of Drake's program of one even degree."""
    dv = max(p.degree for p in vdots)
    dl = extra + (dv % 2)              # lambda of even degree when Vdot is even; odd Vdot: odd lambda
    while dl + dv < V.degree:
        dl += 2
    d = (dl + dv - V.degree) // 2
    return dl, max(d, 0)


def _region_terms(prog: Program, nv: int, top: int, regions: Sequence[Poly],
                  xi_bounds: Sequence[tuple[float, float]], n: int) -> tuple[LinPoly, list]:
    """``sum s_i g_i + sum t_j h_j`` with SOS multipliers of degrees that keep the total at ``top``."""
    total = LinPoly()
    gs = list(regions)
    for j, (lo, hi) in enumerate(xi_bounds):
        xi = Poly.var(nv, n + j)
        gs.append((xi - Poly.constant(nv, lo)) * (Poly.constant(nv, hi) - xi))
    blocks = []
    for g in gs:
        dm = (top - g.degree) // 2
        if dm < 0:
            continue
        s, b = prog.sos(_states(monomials(nv, 0, dm), n))
        total = total + s.times(g)
        blocks.append(b)
    return total, blocks


def level_program(V: Poly, pieces: Sequence[Any], n: int, nv: int, *, lambda_degree: int = 2,
                  solver: str = "CLARABEL", options: dict | None = None) -> dict:
    """Drake's program for fixed ``V``: the largest ``rho`` with a certificate in every region.

    Parameters
    ----------
    V : Poly
        In the ``n`` states (``nv`` variables in all, the rest Taylor remainders).
    pieces : sequence of (Vdot Poly, regions, xi_bounds)
    lambda_degree : int
        Degree of the free multiplier lambda (raised by one when Vdot has odd degree).

    Returns
    -------
    dict
        ``rho`` (nan when the solver failed), ``status``, ``lambdas`` (Poly per region), ``grams``
        (Gram matrices), ``d`` and ``lambda_degree``.
    """
    prog = Program()
    rho = prog.scalar()
    dl, d = _degrees(V, [p[0] for p in pieces], lambda_degree)
    xx = _xx(nv, n, d)
    lams = []
    for vdot, regions, xib in pieces:
        lam, _ = prog.free(_states(monomials(nv, 0, dl), n))
        lhs = LinPoly.known(xx * V) + LinPoly({k: {rho: -c} for k, c in xx.terms.items()}) + lam.times(vdot)
        top = max(V.degree + 2 * d, dl + vdot.degree)
        top -= top % 2
        mult, _ = _region_terms(prog, nv, top, regions, xib, n)
        prog.sos_constraint(lhs - mult, nv)
        lams.append(lam)
    vals, status = prog.solve({rho: 1.0}, solver=solver, options=options)
    return {"rho": float(vals[rho]), "status": status, "lambdas": [_value(l, vals, nv) for l in lams],
            "grams": [prog.gram(vals, b) for b in range(len(prog.grams))], "d": d, "lambda_degree": dl}


def lyapunov_program(degree: int, lambdas: Sequence[Poly], fields: Sequence[Sequence[Poly]],
                     region_sets: Sequence[Any], n: int, nv: int, d: int, A: np.ndarray, targets: np.ndarray, *,
                     solver: str = "CLARABEL", options: dict | None = None, margin: float = 1e-6) -> dict:
    """The V step of the alternation: multipliers fixed, ``rho = 1``; a new V of ``degree`` (even).

    ``V = m' Q m`` over the monomials of degree 1..degree/2, ``Q >= margin I`` (positive definite, V(0) = 0,
    no linear term), its quadratic part ``x'Px`` with ``A'P + PA <= -margin I`` (so Vdot is negative
    definite near 0, which the ball proof of :mod:`.bnb` needs), and the objective: the smallest sum of V
    over ``targets`` (points on the previous level set's boundary), which pushes the level set outward.

    Returns
    -------
    dict
        ``V`` (Poly, or None when the solver failed) and ``status``.
    """
    prog = Program()
    basis = monomials(nv, 1, degree // 2)
    basis = [m for m in basis if all(e == 0 for e in m[n:])]
    Vl, bV = prog.sos(basis)
    s = len(basis)
    off = prog.gram_offset[bV]
    lin = [i for i, m in enumerate(basis) if sum(m) == 1]
    # P entries are the Gram entries between the degree-1 monomials (x_i x_j coefficients)
    idx = [next(i for i in lin if basis[i][k] == 1) for k in range(n)]
    P = [[{off + idx[i] * s + idx[j]: 1.0} for j in range(n)] for i in range(n)]
    neg = [[{} for _ in range(n)] for _ in range(n)]
    for i in range(n):
        for j in range(n):
            r: dict = {}
            for k in range(n):  # -(A'P + PA)_ij = -(sum_k A_ki P_kj + P_ik A_kj)
                for var, c in P[k][j].items():
                    r[var] = r.get(var, 0.0) - A[k, i] * c
                for var, c in P[i][k].items():
                    r[var] = r.get(var, 0.0) - A[k, j] * c
            neg[i][j] = r
    Vdiag = [[({off + i * s + j: 1.0} if True else {}) for j in range(s)] for i in range(s)]
    xx = _xx(nv, n, d)
    one = Poly.constant(nv, 1.0)
    for lam, f, (regions, xib) in zip(lambdas, fields, region_sets):
        vdot = LinPoly()
        for i in range(n):  # grad V . f, linear in V's coefficients
            dVi = LinPoly({tuple(e - (1 if k == i else 0) for k, e in enumerate(m)): {j: c * m[i] for j, c in row.items()}
                           for m, row in Vl.terms.items() if m[i] > 0})
            vdot = vdot + dVi.times(f[i])
        lhs = (Vl - LinPoly.known(one)).times(xx) + vdot.times(lam)
        top = max(degree + 2 * d, lam.degree + max(fi.degree for fi in f) + degree - 1)
        top += top % 2
        mult, _ = _region_terms(prog, nv, top, regions, xib, n)
        prog.sos_constraint(lhs - mult, nv)
    # objective: minimise sum_k V(target_k) = sum_k m(t_k)' Q m(t_k)
    objective: dict = {}
    for t in targets:
        mv = np.array([np.prod(np.asarray(t) ** np.asarray(m[:n])) for m in basis])
        for i in range(s):
            for j in range(s):
                objective[off + i * s + j] = objective.get(off + i * s + j, 0.0) - mv[i] * mv[j]
    vals, status = prog.solve(objective, solver=solver, options=options,
                              psd_extra=[(Vdiag, margin), (neg, margin)])
    if not np.all(np.isfinite(vals)):
        return {"V": None, "status": status}
    return {"V": _value(Vl, vals, nv), "status": status}
