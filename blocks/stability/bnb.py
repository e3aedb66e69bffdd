"""Interval branch-and-bound: a proof that ``Vdot < 0`` on a level set ``{V <= rho}``, or a counterexample.

The level set's component containing the equilibrium lies in a box once ``V > rho`` on the box's faces
(checked with intervals: :func:`bounding_box`). The box is split until every piece is settled with
outward-rounded interval enclosures (:mod:`.intervals`; natural extension intersected with the
mean-value form when the expression is continuous): ``V > rho`` on it (outside), ``Vdot < 0`` on it, or it lies
in a small set about the equilibrium proved separately (:func:`prove_ball`: ``Vdot = Vdot(0) + grad Vdot(0) e
+ e' H e / 2`` with ``H`` in the interval Hessian over the ball's box, all of whose members are negative
definite). A box centre where ``V <= rho`` and ``Vdot >= 0`` (both with outward rounding) is a counterexample.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import casadi as ca

from .graph import DISCONTINUOUS, op_names, walk
from .intervals import Intervals, enclose
from .levels import level_points

__all__ = ["Problem", "BoxProof", "bounding_box", "prove_ball", "branch_and_bound"]

_I = Intervals()


class Problem:
    """V and Vdot of a closed loop ``de/dt = f(e)`` as functions for interval evaluation."""

    def __init__(self, e: Any, V: Any, f: Any) -> None:
        self.e = e
        self.n = int(e.numel())
        self.V = ca.SX(V)
        self.f = ca.SX(f)
        self.Vdot = ca.mtimes(ca.jacobian(self.V, e), self.f)
        gV = ca.densify(ca.jacobian(self.V, e).T)
        gD = ca.densify(ca.jacobian(self.Vdot, e).T)
        self.fV = ca.Function("V", [e], [ca.densify(self.V), gV])
        self.fD = ca.Function("Vdot", [e], [ca.densify(self.Vdot), gD])
        self.fH = ca.Function("H", [e], [ca.densify(ca.hessian(self.Vdot, e)[0]), gD, ca.densify(self.Vdot)])
        self.fHV = ca.Function("HV", [e], [ca.densify(ca.hessian(self.V, e)[0])])
        # the mean-value form needs the function continuous (piecewise smooth); its gradient may jump (the
        # derivative of fmin compares), as the interval enclosure of a jump covers the generalized gradient
        self.fVv = ca.Function("v", [e], [self.V])
        self.fDv = ca.Function("d", [e], [self.Vdot])
        self.mv_V = not (op_names(self.fVv) & DISCONTINUOUS)
        self.mv_D = not (op_names(self.fDv) & DISCONTINUOUS)
        self.point = ca.Function("VVdot", [e], [self.V, self.Vdot])
        self._maps: dict = {}

    def values(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """V and Vdot at points ``X`` (N, n), in floats."""
        N = X.shape[0]
        fn = self._maps.get(N)
        if fn is None:
            fn = self._maps[N] = self.point.map(N)
        out = fn(X.T)
        return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


def _parts(fn: Any, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """Natural enclosures of value and gradient over the boxes, and of the value at their centres."""
    L, H = enclose(fn, lo, hi)
    c = 0.5 * (lo + hi)
    Lc, Hc = enclose(fn, c, c)
    return L, H, Lc[:, 0], Hc[:, 0], c


def _mean_value(center: tuple, grads: tuple, lo: np.ndarray, hi: np.ndarray, c: np.ndarray) -> tuple:
    """``f(c) + grad f(box) . (box - c)`` (valid for continuous, piecewise-smooth f)."""
    acc = center
    for i in range(lo.shape[1]):
        d = _I.sub((lo[:, i], hi[:, i]), (c[:, i], c[:, i]))
        acc = _I.add(acc, _I.mul((grads[0][:, i], grads[1][:, i]), d))
    return acc


def _bounds(fn: Any, lo: np.ndarray, hi: np.ndarray, mv: bool) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure of the first output of ``fn`` (value, then gradient) over boxes: natural extension,
    intersected with the mean-value form ``f(c) + grad f(box) (box - c)`` when ``mv``."""
    if not mv:
        L, H = enclose(fn, lo, hi)
        return L[:, 0], H[:, 0]
    L, H, cl, ch, c = _parts(fn, lo, hi)
    acc = _mean_value((cl, ch), (L[:, 1:], H[:, 1:]), lo, hi, c)
    return np.maximum(L[:, 0], acc[0]), np.minimum(H[:, 0], acc[1])


def _split(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = np.argmax((hi - lo) / scale, axis=1)
    r = np.arange(lo.shape[0])
    mid = 0.5 * (lo[r, k] + hi[r, k])
    hi1 = hi.copy()
    hi1[r, k] = mid
    lo2 = lo.copy()
    lo2[r, k] = mid
    return np.vstack([lo, lo2]), np.vstack([hi1, hi])


def _faces_above(problem: Problem, b: np.ndarray, rho: float, max_boxes: int) -> bool:
    """Whether ``V > rho`` on every face of the box ``[-b, b]`` (intervals); False at the first face point
    with ``V <= rho`` or when the budget runs out."""
    n = problem.n
    los, his = [], []
    for i in range(n):
        for s in (-1.0, 1.0):
            lo, hi = -b.copy(), b.copy()
            lo[i] = hi[i] = s * b[i]
            los.append(lo)
            his.append(hi)
    lo, hi = np.array(los), np.array(his)
    scale = np.maximum(b, 1e-300)
    used = 0
    while lo.shape[0]:
        used += lo.shape[0]
        if used > max_boxes:
            return False
        vlo, _ = _bounds(problem.fV, lo, hi, problem.mv_V)
        keep = ~(vlo > rho)
        if not np.any(keep):
            return True
        lo, hi = lo[keep], hi[keep]
        c = 0.5 * (lo + hi)
        Lc, Hc = enclose(problem.fV, c, c)
        if np.any(Hc[:, 0] <= rho):
            return False
        lo, hi = _split(lo, hi, scale)
    return True


def bounding_box(problem: Problem, rho: float, max_boxes: int = 20000, tries: int = 12) -> np.ndarray | None:
    """Half-widths ``b`` with ``V > rho`` on the faces of ``[-b, b]``, so the component of ``{V <= rho}``
    that contains the equilibrium lies inside; None when none is found."""
    pts = level_points(problem, rho, k=64 if problem.n == 2 else 64 * problem.n)
    if pts.shape[0]:
        b = np.max(np.abs(pts), axis=0) + 1e-300   # the first crossing of V = rho along each ray
    else:
        b = np.ones(problem.n)
    for grow in (1.02, 1.05, 1.1, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0)[:tries]:
        if _faces_above(problem, b * grow, rho, max_boxes):
            return b * grow
    return None


class _Kinked(tuple):
    """An interval that a kink (an undecided fabs/fmin/fmax) flows into."""


class _Tracking(Intervals):
    """Intervals that note whether the result may fail to be twice differentiable on the box: a comparison
    (or ``if_else``, ``sign``) undecided on it, or an undecided kink of ``fabs``/``fmin``/``fmax`` whose value
    flows into the outputs (a kink that only feeds a decided comparison is harmless)."""

    def __init__(self) -> None:
        self.ambiguous = False

    def _mark(self, flag):
        if np.any(flag):
            self.ambiguous = True


def _tracked(name: str, kind: str):
    base = getattr(Intervals, name)

    def op(self, *args):
        r = base(self, *args)
        if kind == "compare":
            lo, hi = r
            self._mark(np.asarray(lo) != np.asarray(hi))
            return r
        if kind == "kink":
            a = args
            if name == "fabs":
                undecided = (a[0][0] < 0) & (a[0][1] > 0)
            else:
                undecided = (a[0][1] > a[1][0]) & (a[1][1] > a[0][0])
            if np.any(undecided) or any(isinstance(x, _Kinked) for x in args):
                return _Kinked(r)
            return r
        if kind == "select":  # if_else_zero(c, x)
            c = args[0]
            self._mark((np.asarray(c[0]) <= 0) & (np.asarray(c[1]) >= 0) & ~((np.asarray(c[0]) == 0)
                                                                            & (np.asarray(c[1]) == 0)))
        if any(isinstance(x, _Kinked) for x in args[(1 if kind == "select" else 0):]):
            return _Kinked(r)
        return r
    return op


for _n in ("lt", "le", "eq", "ne", "not_", "and_", "or_", "sign", "floor", "ceil"):
    setattr(_Tracking, _n, _tracked(_n, "compare"))
for _n in ("fabs", "fmin", "fmax"):
    setattr(_Tracking, _n, _tracked(_n, "kink"))
_Tracking.if_else_zero = _tracked("if_else_zero", "select")
for _n in ("add", "sub", "neg", "twice", "mul", "inv", "div", "sq", "pow", "sqrt", "exp", "expm1", "log", "log1p",
           "tanh", "atan", "sinh", "erf", "asin", "acos", "cosh", "sin", "cos", "tan", "atan2", "hypot", "copysign"):
    setattr(_Tracking, _n, _tracked(_n, "arith"))


def _kinked_outputs(outs: list) -> bool:
    return any(isinstance(v, _Kinked) for o in outs for v in o)


@dataclass
class Ball:
    """What :func:`prove_ball` proved: ``Vdot < 0`` on ``{V <= rho} \\ {|e| <= radius}``, and
    ``{|e| <= radius}`` lies in ``{V <= core}`` (``radius`` and ``core`` are 0 up to rounding at an exact
    equilibrium)."""

    rho: float
    core: float
    radius: float
    hessian_bound: float


def _negative_definite(Hl: np.ndarray, Hh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For interval matrices (N, n, n): whether every symmetric member is negative definite, and an upper
    bound on its eigenvalues; rigorous in floating point.

    With ``X`` the computed eigenvectors of the midpoint ``Hc`` (any matrix would do), every member ``H``
    has ``B = X' H X`` within ``X' Hc X +- (|X|' R |X| + E)``, ``E`` bounding the rounding of the two
    products (``|fl(AB) - AB| <= gamma_n |A||B|``). If Gershgorin's bound ``max_i B_ii + sum_j!=i |B_ij|``
    is below zero, ``B`` is negative definite, so ``X`` is nonsingular and ``H`` is too (Sylvester's law
    of inertia), with ``lambda_max(H) <= lambda_max(B) / lambda_max(X'X)``; ``lambda_max(X'X)`` is bounded
    by Gershgorin in the same way. Every bound is inflated by more than the rounding of its own sums."""
    N, n = Hl.shape[0], Hl.shape[1]
    finite = np.all(np.isfinite(Hl) & np.isfinite(Hh), axis=(1, 2))
    Hl, Hh = np.where(finite[:, None, None], Hl, 0.0), np.where(finite[:, None, None], Hh, 0.0)
    Hc = 0.5 * (Hl + Hh)
    Hc = 0.5 * (Hc + np.swapaxes(Hc, 1, 2))          # any matrix: R below is measured from it
    R = np.maximum(Hh - Hc, Hc - Hl)
    R = np.maximum(R, np.swapaxes(R, 1, 2))
    u = np.finfo(float).eps / 2
    gam = 2.0 * (n + 2) * u / (1 - (n + 2) * u)      # gamma_n, doubled for the rounding of R and of the bounds
    R = R * (1 + gam) + np.finfo(float).tiny
    _, X = np.linalg.eigh(Hc)
    aX, XT = np.abs(X), np.swapaxes(X, 1, 2)
    aXT = np.swapaxes(aX, 1, 2)
    T = Hc @ X
    B = XT @ T
    rad = aXT @ R @ aX + gam * (aXT @ np.abs(T) + aXT @ np.abs(Hc) @ aX)
    rad = rad * (1 + gam)
    off = np.abs(B) + rad
    diag = np.einsum("kii->ki", B) + np.einsum("kii->ki", rad)
    rows = diag + off.sum(axis=2) - np.einsum("kii->ki", off)
    rows = rows + gam * (np.abs(np.einsum("kii->ki", B)) + off.sum(axis=2))   # the rounding of these sums
    top = rows.max(axis=1)
    G = XT @ X                                        # lambda_max(X'X) <= max_i sum_j |G_ij| + its rounding
    g = (np.abs(G).sum(axis=2) + gam * (aXT @ aX).sum(axis=2)).max(axis=1) * (1 + gam)
    ok = finite & (top < 0)
    M = np.where(ok, top / g * (1 - gam), np.inf)     # top < 0: a larger g and a smaller |top / g| are safe
    return ok, M


def _hessian_negative(problem: Problem, b: np.ndarray, max_boxes: int) -> float | None:
    """An upper bound < 0 on the eigenvalues of the Hessian of Vdot over ``[-b, b]`` (each piece of a
    subdivision checked: a convex combination of negative definite matrices is one), or None."""
    n = problem.n
    lo, hi = -b[None, :], b[None, :]
    worst = -np.inf
    used = 0
    while lo.shape[0]:
        used += lo.shape[0]
        if used > max_boxes:
            return None
        alg = _Tracking()
        outs = walk(problem.fH, [[(lo[:, i], hi[:, i]) for i in range(n)]], alg)
        if alg.ambiguous or _kinked_outputs(outs):
            return None
        N = lo.shape[0]
        Hl = np.stack([np.broadcast_to(np.asarray(o[0], dtype=float), (N,)) for o in outs[0]], 1).reshape(N, n, n)
        Hh = np.stack([np.broadcast_to(np.asarray(o[1], dtype=float), (N,)) for o in outs[0]], 1).reshape(N, n, n)
        ok, M = _negative_definite(Hl, Hh)
        if np.any(ok):
            worst = max(worst, float(np.max(M[ok])))
        lo, hi = _split(lo[~ok], hi[~ok], 2 * b)
    return worst


def prove_ball(problem: Problem, rho_max: float, shrink: float = 0.25, tries: int = 40,
               max_boxes: int = 64) -> Ball | None:
    """The largest ``rho <= rho_max`` (tried down by factors ``shrink``) on whose level set the quadratic part
    of Vdot dominates; None if none is found."""
    rho = rho_max
    n = problem.n
    for _ in range(tries):
        rho *= shrink
        b = bounding_box(problem, rho, max_boxes=2000, tries=6)
        if b is None:
            continue
        M = _hessian_negative(problem, b, max_boxes)
        if M is None:
            continue
        z = [(np.array([0.0]), np.array([0.0])) for _ in range(n)]
        at0 = walk(problem.fH, [z], Intervals())
        g = max(float(max(abs(np.ravel(lo)[0]), abs(np.ravel(hi)[0]))) for lo, hi in at0[1]) * np.sqrt(n)
        v0 = float(np.ravel(at0[2][0][1])[0])
        # Vdot <= v0 + g r + M r^2 / 2 < 0 for r > radius
        a = -0.5 * M
        radius = (g + np.sqrt(g * g + 4 * a * max(v0, 0.0))) / (2 * a) * (1 + 1e-9)
        if radius > 0:
            Lr, Hr = enclose(problem.fV, -np.full((1, n), radius), np.full((1, n), radius))
            core = float(Hr[0, 0])
        else:
            core = 0.0
        if core >= rho:
            continue
        return Ball(rho, core, float(radius), float(M))
    return None


def _settle(problem: Problem, l: np.ndarray, h: np.ndarray, rho: float, rho_ball: float) -> tuple:
    """Masks of the boxes outside the level set, inside the ball, and where Vdot < 0 on the level set.

    Besides ``Vdot < 0`` on the box, a box passes when ``Vdot + mu (rho - V) < 0`` on it for some ``mu >= 0``
    (then ``Vdot < 0`` wherever ``V <= rho``); ``mu`` from the gradients at the centre, so that the combination
    is flat where the level set touches ``Vdot = 0`` and its mean-value enclosure is tight there.
    """
    LV, HV, vcl, vch, c = _parts(problem.fV, l, h)
    LD, HD, dcl, dch, _ = _parts(problem.fD, l, h)
    vlo, vhi = LV[:, 0], HV[:, 0]
    dlo, dhi = LD[:, 0], HD[:, 0]
    # the mean-value form where the function is continuous on the box: everywhere, or (with if_else, sign,
    # comparisons) on the boxes where every such operation is decided
    okV = np.ones(l.shape[0], bool) if problem.mv_V else _decided(problem.fVv, l, h)
    okD = np.ones(l.shape[0], bool) if problem.mv_D else _decided(problem.fDv, l, h)
    if np.any(okV):
        a = _mean_value((vcl, vch), (LV[:, 1:], HV[:, 1:]), l, h, c)
        vlo, vhi = np.where(okV, np.maximum(vlo, a[0]), vlo), np.where(okV, np.minimum(vhi, a[1]), vhi)
    if np.any(okD):
        a = _mean_value((dcl, dch), (LD[:, 1:], HD[:, 1:]), l, h, c)
        dlo, dhi = np.where(okD, np.maximum(dlo, a[0]), dlo), np.where(okD, np.minimum(dhi, a[1]), dhi)
    out = vlo > rho
    inball = (vhi <= rho_ball) & ~out
    neg = (dhi < 0) & ~out & ~inball
    rest = ~(out | inball | neg) & okV & okD
    if np.any(rest):
        return out, inball, neg | (rest & _combined(LV, HV, vcl, vch, LD, HD, dcl, dch, c, l, h, rho))
    return out, inball, neg


class _Masking(Intervals):
    """Intervals that mark, per box, whether an operation that jumps is undecided there."""

    def __init__(self, n: int) -> None:
        self.undecided = np.zeros(n, bool)

    def _flag(self, r):
        self.undecided |= np.broadcast_to(np.asarray(r[0]) != np.asarray(r[1]), self.undecided.shape)
        return r


for _n in ("lt", "le", "eq", "ne", "sign", "floor", "ceil"):
    setattr(_Masking, _n, (lambda name: lambda self, *a: self._flag(getattr(Intervals, name)(self, *a)))(_n))


def _masking_select(self, c, x):
    r = Intervals.if_else_zero(self, c, x)
    self.undecided |= np.broadcast_to(r.undecided, self.undecided.shape)
    return r


_Masking.if_else_zero = _masking_select


def _decided(fn: Any, l: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Per box: whether every operation of ``fn`` that jumps is decided (so ``fn`` is continuous there)."""
    alg = _Masking(l.shape[0])
    with np.errstate(all="ignore"):
        walk(fn, [[(l[:, i], h[:, i]) for i in range(l.shape[1])]], alg)
    return ~alg.undecided


def _combined(LV, HV, vcl, vch, LD, HD, dcl, dch, c, l, h, rho):
    with np.errstate(all="ignore"):
        gV = 0.5 * (LV[:, 1:] + HV[:, 1:])
        gD = 0.5 * (LD[:, 1:] + HD[:, 1:])
        with np.errstate(invalid="ignore", divide="ignore"):
            mu = np.sum(gV * gD, axis=1) / np.sum(gV * gV, axis=1)
        mu = np.where(np.isfinite(mu), np.maximum(mu, 0.0), 0.0)
        m = (mu, mu)
        grads = _I.sub((LD[:, 1:], HD[:, 1:]), _I.mul((LV[:, 1:], HV[:, 1:]), (mu[:, None], mu[:, None])))
        center = _I.sub((dcl, dch), _I.mul(m, (vcl, vch)))
        w = _mean_value(center, grads, l, h, c)
        whi = _I.add(w, _I.mul(m, (np.full_like(mu, rho), np.full_like(mu, rho))))[1]
    return whi < 0


@dataclass
class BoxProof:
    """The outcome of :func:`branch_and_bound`.

    Attributes
    ----------
    status : str
        ``"proven"``, ``"counterexample"`` or ``"undecided"``.
    rho : float
    box : ndarray or None
        Half-widths of the box that holds the level set.
    ball : Ball or None
    counts : dict
        Boxes settled as ``outside``, ``decreasing`` (Vdot < 0), ``ball``, and ``total`` evaluated.
    leaves : (ndarray, ndarray, ndarray)
        The settled boxes: lower corners, upper corners, kind (0 outside, 1 decreasing, 2 ball).
    counterexample : ndarray or None
        A point (error coordinates) with ``V <= rho`` and ``Vdot >= 0``.
    seconds : float
    reason : str
    """

    status: str
    rho: float
    box: Any = None
    ball: Any = None
    counts: dict = field(default_factory=dict)
    leaves: Any = None
    counterexample: Any = None
    seconds: float = 0.0
    reason: str = ""


def branch_and_bound(problem: Problem, rho: float, *, max_boxes: int = 400000, batch: int = 8192,
                     ball: Ball | None = None, keep_leaves: bool = True) -> BoxProof:
    """Prove ``Vdot < 0`` on ``{0 < V <= rho}`` (the component containing the equilibrium) or find a point
    where it fails.

    Parameters
    ----------
    problem : Problem
    rho : float
    max_boxes : int
        Budget of box evaluations; past it the answer is ``"undecided"``.
    batch : int
        Boxes evaluated at once.
    ball : Ball, optional
        A proven ball (computed here if omitted).
    keep_leaves : bool
        Keep the settled boxes (the proof's material).
    """
    t0 = time.perf_counter()
    b = bounding_box(problem, rho)
    if b is None:
        return BoxProof("undecided", rho, reason="no box with V > rho on its faces was found (is V radially "
                        "unbounded?)", seconds=time.perf_counter() - t0)
    if ball is None or ball.rho > rho:
        ball = prove_ball(problem, rho)
    if ball is None:
        return BoxProof("undecided", rho, box=b, reason="the linearization's quadratic part did not dominate Vdot "
                        "on any small level set (is the equilibrium exponentially stable with this V?)",
                        seconds=time.perf_counter() - t0)
    n = problem.n
    scale = 2 * b
    pending_lo, pending_hi = [(-b)[None, :]], [b[None, :]]
    leaves: list = []
    counts = {"outside": 0, "decreasing": 0, "ball": 0, "total": 0}
    while pending_lo:
        lo = np.vstack(pending_lo)
        hi = np.vstack(pending_hi)
        pending_lo, pending_hi = [], []
        for s in range(0, lo.shape[0], batch):
            l, h = lo[s:s + batch], hi[s:s + batch]
            counts["total"] += l.shape[0]
            out, inball, neg = _settle(problem, l, h, rho, ball.rho)
            for kind, m in ((0, out), (2, inball), (1, neg)):
                counts[("outside", "decreasing", "ball")[[0, 1, 2].index(kind)]] += int(m.sum())
                if keep_leaves and np.any(m):
                    leaves.append((l[m], h[m], np.full(int(m.sum()), kind)))
            rest = ~(out | inball | neg)
            if not np.any(rest):
                continue
            l, h = l[rest], h[rest]
            c = 0.5 * (l + h)
            cl, ch = enclose(problem.fV, c, c)
            dl, _ = enclose(problem.fD, c, c)
            bad = (ch[:, 0] <= rho) & (dl[:, 0] >= 0) & (cl[:, 0] > ball.core)
            if np.any(bad):
                k = int(np.argmax(np.where(bad, dl[:, 0], -np.inf)))
                return BoxProof("counterexample", rho, b, ball, counts, None, c[k], time.perf_counter() - t0,
                                "a box centre with V <= rho and Vdot >= 0 (outward-rounded)")
            if counts["total"] + 2 * l.shape[0] > max_boxes:
                return BoxProof("undecided", rho, b, ball, counts, None, None, time.perf_counter() - t0,
                                f"the budget of {max_boxes} boxes ran out")
            sl, sh = _split(l, h, scale)
            pending_lo.append(sl)
            pending_hi.append(sh)
    material = None
    if keep_leaves and leaves:
        material = (np.vstack([x[0] for x in leaves]), np.vstack([x[1] for x in leaves]),
                    np.concatenate([x[2] for x in leaves]))
    return BoxProof("proven", rho, b, ball, counts, material, None, time.perf_counter() - t0,
                    f"{counts['total']} boxes, outward-rounded intervals")
