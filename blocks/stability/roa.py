"""``region_of_attraction``: the largest certified level set of V, and of a searched V of higher degree.

Pipeline: a ball about the equilibrium proved from the linearization (:func:`.bnb.prove_ball`); an upper
bound on rho* from states where ``Vdot >= 0`` (:func:`.counterexample.upper_bound`); the SDP's level when the
loop has a polynomial form (:mod:`.methods`), or the upper bound otherwise, as the candidate; then
branch-and-bound at ``(1 - 1e-6)`` times the candidate, lowered until it is proven (reported). With
``degree >= 4``, V itself is searched by the alternation of the SOS literature (multipliers for fixed V, then
V for fixed multipliers with ``rho = 1`` and its level set pushed outward), keeping the largest area.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import casadi as ca

from ..errors import ParameterError
from ..keywords import reject_unknown_keywords
from .bnb import BoxProof, Problem, bounding_box, branch_and_bound, prove_ball
from .counterexample import upper_bound
from .levels import level_points
from .methods import METHODS, classify, polynomials, sos_level
from .polynomial import NotPolynomial, to_casadi
from .sos import lyapunov_program
from .system import ClosedLoop, candidate, closed_loop
from .verdict import describe

__all__ = ["RegionOfAttraction", "region_of_attraction", "CONFIRM"]

CONFIRM = 1e-6
"""An SDP's level counts only when branch-and-bound proves it at ``(1 - CONFIRM) rho``."""


@dataclass
class RegionOfAttraction:
    """The answer of :func:`region_of_attraction`.

    Attributes
    ----------
    rho : float
        The certified level: ``Vdot < 0`` on ``{0 < V <= rho}`` (proven by branch-and-bound), so that level
        set is an inner estimate of the region of attraction. 0 when nothing could be proven.
    V : casadi.SX
        V in the fused state ``blocks.fuse(diagram).x``; ``V_text`` prints it in ``e = x - x_op``.
    V_text : str
    degree : int
    method : str
        How the candidate level was found (``"sos"``, ``"sos-regions"``, ``"taylor-sos"``, ``"bnb"``).
    sdp_rho : float or None
        The SDP's level (a candidate; never reported as proven unless confirmed).
    upper : float
        V at a state where ``Vdot >= 0`` (outward-rounded): rho* <= upper (inf if none was found).
    upper_x : ndarray or None
        That state.
    lowered : bool
        Whether the candidate had to be lowered before branch-and-bound proved it.
    proof : BoxProof or None
        Branch-and-bound material at ``rho``.
    sos : dict or None
        SDP material (multipliers, Gram matrices, status).
    equilibria : list of blocks.OperatingPoint
        Other equilibria found by ``trim`` from the states that bound the level set, with ``V`` at each
        in ``equilibria_V`` (no certified level can contain one).
    equilibria_V : list of float
    area : float
        Area (volume for n > 2) of ``{V <= rho}``: exact for quadratic V, else a grid estimate (a sample).
    simulated_area : float or None
        Area of the grid initial states (over ``simulated_box``) whose simulation converges to the
        equilibrium: an estimate of the true region, sampled.
    simulated_box : ndarray or None
        Half-widths about ``x_op`` of that grid.
    history : list of (float, float)
        (rho, area) of each V of the search.
    x_op : ndarray
    notes : list of str
    seconds : float
    """

    rho: float
    V: Any
    V_text: str
    degree: int
    method: str
    sdp_rho: float | None
    upper: float
    upper_x: Any
    lowered: bool
    proof: BoxProof | None
    sos: dict | None
    equilibria: list
    equilibria_V: list
    area: float
    simulated_area: float | None
    simulated_box: Any
    history: list
    x_op: Any
    notes: list = field(default_factory=list)
    seconds: float = 0.0
    _V_fn: Any = field(default=None, repr=False)

    def V_at(self, X: Any) -> np.ndarray:
        """V at states ``X`` (N, nx) of the diagram."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return np.asarray(self._V_fn.map(X.shape[0])(X.T)).ravel()

    def __str__(self) -> str:
        lines = [f"certified region of attraction: {{V <= {self.rho:.10g}}} ({self.method}, degree {self.degree})",
                 f"  V = {self.V_text}",
                 f"  SDP level {self.sdp_rho}, upper bound {self.upper:.10g}, lowered: {self.lowered}",
                 f"  area {self.area:.6g} (certified set), simulated region {self.simulated_area}"]
        lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)


def _volume_quadratic(P: np.ndarray, rho: float) -> float:
    n = P.shape[0]
    return math.pi ** (n / 2) / math.gamma(n / 2 + 1) * rho ** (n / 2) / math.sqrt(np.linalg.det(P))


def _grid(b: np.ndarray, k: int) -> tuple[np.ndarray, float]:
    axes = [np.linspace(-bi, bi, k) for bi in b]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(b))
    return X, float(np.prod(2 * b))


def _area(problem: Problem, rho: float, P2: np.ndarray | None, k: int = 201) -> float:
    if P2 is not None:
        return _volume_quadratic(P2, rho)
    b = bounding_box(problem, rho)
    if b is None:
        return float("nan")
    X, vol = _grid(b, k if problem.n == 2 else 25)
    v, _ = problem.values(X)
    return vol * float(np.mean(v <= rho))


def _quadratic(V: Any, e: Any) -> np.ndarray | None:
    try:
        p = polynomials(e, ca.SX.zeros(e.numel()), V).V
    except NotPolynomial:
        return None
    if p.degree != 2 or any(sum(k) != 2 for k in p.terms):
        return None
    n = int(e.numel())
    P = np.zeros((n, n))
    for k, c in p.terms.items():
        idx = [i for i, a in enumerate(k) for _ in range(a)]
        if idx[0] == idx[1]:
            P[idx[0], idx[0]] += c
        else:
            P[idx[0], idx[1]] += c / 2
            P[idx[1], idx[0]] += c / 2
    return P


def _simulated(loop: ClosedLoop, b: np.ndarray, k: int, t_final: float) -> float:
    """Area of the grid states whose fixed-step RK4 run ends near the equilibrium (a sample)."""
    X, vol = _grid(b, k)
    f = ca.Function("f", [loop.e], [loop.f]).map(X.shape[0])
    h = min(0.01, 1.0 / max(1e-12, float(np.max(np.abs(np.linalg.eigvals(loop.A))))))  # inside RK4's stability
    E = X.T.copy()
    scale = float(np.max(b))
    with np.errstate(all="ignore"):
        for _ in range(int(round(t_final / h))):
            k1 = np.asarray(f(E))
            k2 = np.asarray(f(E + 0.5 * h * k1))
            k3 = np.asarray(f(E + 0.5 * h * k2))
            k4 = np.asarray(f(E + h * k3))
            E = E + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            E = np.where(np.abs(E) > 1e3 * scale, np.nan, E)
    ok = np.all(np.isfinite(E), axis=0) & (np.linalg.norm(E, axis=0) < 1e-3 * scale)
    return vol * float(np.mean(ok))


def _equilibria(diagram: Any, loop: ClosedLoop, problem: Problem, point: Any) -> tuple[list, list]:
    from ..symbolic.trim import trim
    found, values = [], []
    if point is None:
        return found, values
    for s in (1.0, 1.5, 2.0, 3.0):
        try:
            op = trim(diagram, loop.context, x0=loop.x_op + s * point)
        except Exception:  # noqa: BLE001 - a guess that does not converge is no equilibrium
            continue
        x = np.asarray(op.x, dtype=float).ravel()
        e = x - loop.x_op
        if np.linalg.norm(e) < 1e-6 * (1 + np.linalg.norm(point)):
            continue
        if any(np.linalg.norm(x - np.asarray(o.x).ravel()) < 1e-6 * (1 + np.linalg.norm(x)) for o in found):
            continue
        found.append(op)
        values.append(float(problem.values(e[None, :])[0][0]))
    return found, values


def _confirm(problem: Problem, candidate_rho: float, ball: Any, max_boxes: int) -> tuple[float, BoxProof | None, bool]:
    """The largest level proven by branch-and-bound at or below ``(1 - CONFIRM) candidate_rho``."""
    first = (1 - CONFIRM) * candidate_rho
    proof = branch_and_bound(problem, first, ball=ball, max_boxes=max_boxes)
    if proof.status == "proven":
        return first, proof, False
    bad = first
    good, good_proof = None, None
    for f in (1 - 1e-4, 1 - 1e-3, 1 - 1e-2, 0.95, 0.8, 0.6, 0.4, 0.2, 0.1, 0.05):
        p = branch_and_bound(problem, f * first, ball=ball, max_boxes=max_boxes)
        if p.status == "proven":
            good, good_proof = f * first, p
            break
        bad = f * first
    if good is None:
        return 0.0, proof, True
    for _ in range(6):  # narrow the gap between the proven and the failing level
        mid = 0.5 * (good + bad)
        p = branch_and_bound(problem, mid, ball=ball, max_boxes=max_boxes)
        if p.status == "proven":
            good, good_proof = mid, p
        else:
            bad = mid
        if (bad - good) < 1e-4 * good:
            break
    return good, good_proof, True


def _search_V(loop: ClosedLoop, polys: Any, degree: int, iterations: int, solver: str, options: Any,
              box: np.ndarray) -> tuple[Any, float, list, dict]:
    """Alternation between the multipliers (fixed V) and V (fixed multipliers, rho = 1)."""
    e = loop.e
    V = polys.V
    history = []
    best = None
    X, vol = _grid(box, 161 if loop.n == 2 else 21)
    for it in range(iterations):
        pol = polys if it == 0 else polynomials(e, loop.f, to_casadi(V, e))
        lev = sos_level(pol, solver=solver, options=options)
        rho = lev["rho"]
        if not np.isfinite(rho) or rho <= 0:
            break
        vals = V(np.c_[X, np.zeros((X.shape[0], pol.nv - loop.n))]) if pol.nv > loop.n else V(X)
        area = vol * float(np.mean(vals <= rho))
        history.append((rho, area))
        if best is None or area > best[2] * (1 + 1e-3):
            best = (V, rho, area, lev)
        elif it > 1:
            break  # stalled
        prob = Problem(e, to_casadi(V, e), loop.f)
        targets = level_points(prob, rho, k=48)
        lams = lev["lambdas"]
        fdeg = max(max(fi.degree for fi in fs) for fs in pol.fields)
        d = (max(l.degree for l in lams) + fdeg)// 2  # (x'x)^d (V - 1) as high as lambda Vdot
        nxt = lyapunov_program(degree, lams, pol.fields, list(zip(pol.regions, pol.xi_bounds)), loop.n, pol.nv,
                               d, loop.A, targets, solver=solver, options=options)
        if nxt["V"] is None:
            break
        V = _states_only(nxt["V"], loop.n)
    return best[0], best[1], history, best[3]


def _states_only(V, n):
    from .polynomial import Poly
    return Poly(n, {k[:n]: c for k, c in V.terms.items() if not any(k[n:])})


@reject_unknown_keywords
def region_of_attraction(diagram: Any, op: Any = None, V: Any = None, degree: int = 2, *, method: str = "auto",
                         iterations: int = 8, rho_scan: float | None = None, max_boxes: int = 400000,
                         simulate_grid: int = 41, simulate_time: float = 20.0, equilibria: bool = True,
                         solver: str = "CLARABEL", solver_options: dict | None = None) -> RegionOfAttraction:
    """The largest level set ``{V <= rho}`` on which ``Vdot < 0`` is proven: an inner estimate of the region
    of attraction of the equilibrium ``op``.

    Parameters
    ----------
    diagram : Diagram
        A continuous-time diagram of symbolic blocks (see :func:`blocks.stability.check`).
    op : Context, optional
        The equilibrium (``blocks.trim``); default: the diagram's default context.
    V : None, array_like, callable or casadi.SX
        As in :func:`~blocks.stability.check`; None: the Lyapunov function of the linearization.
        With ``degree > 2`` the starting point of the search.
    degree : int
        Even degree of V; above 2, V is searched (polynomial closed loops, with or without pieces).
    method : {"auto", "sos", "sos-regions", "taylor-sos", "bnb"}
        How the candidate level is found; ``"bnb"`` uses the upper bound from the local search.
    iterations : int
        Most rounds of the V search.
    rho_scan : float, optional
        Largest level scanned for states with ``Vdot >= 0`` (default 1000 times the proven ball's level).
    max_boxes : int
        Budget of each branch-and-bound.
    simulate_grid : int
        Points per axis of the simulated grid (0: no simulated estimate; n > 2: at most 9 per axis).
    simulate_time : float
        Length of each grid simulation [s].
    equilibria : bool
        Look for the equilibria that bound the region (``blocks.trim`` from the bounding states).
    solver, solver_options : str, dict
        The cvxpy solver of the SDPs and its options.

    Returns
    -------
    RegionOfAttraction
    """
    t0 = time.perf_counter()
    if degree < 2 or degree % 2:
        raise ParameterError(f"region_of_attraction: degree must be even and >= 2, got {degree}", parameter="degree")
    if method not in METHODS:
        raise ParameterError(f"region_of_attraction: method must be one of {METHODS}, got {method!r}",
                             parameter="method")
    loop = closed_loop(diagram, op)
    Ve, _ = candidate(loop, V)
    problem = Problem(loop.e, Ve, loop.f)
    notes: list = []
    ball = prove_ball(problem, 4.0)
    if ball is None:
        raise ParameterError("region_of_attraction: no level set about the equilibrium could be proven (the "
                             "linearization's quadratic part does not dominate Vdot with this V)", parameter="V")
    scan = rho_scan if rho_scan is not None else 1e3 * ball.rho
    upper, upper_e = upper_bound(problem, rho_max=scan)
    sdp_rho, material, used = None, None, "bnb"
    history: list = []
    if method != "bnb":
        b = bounding_box(problem, upper if np.isfinite(upper) else scan)
        kind, polys = classify(loop.e, loop.f, Ve, None if b is None else (-b, b))
        if polys is not None and (method == "auto" or method == polys.method):
            used = polys.method
            if degree > 2:
                if polys.method == "taylor-sos":
                    raise ParameterError("region_of_attraction: the V search (degree > 2) needs a polynomial "
                                         "closed loop (with or without pieces)", parameter="degree")
                box = 3.0 * (b if b is not None else bounding_box(problem, ball.rho * 100))
                Vp, sdp_rho, history, material = _search_V(loop, polys, degree, iterations, solver,
                                                           solver_options, box)
                Ve = to_casadi(Vp, loop.e)
                problem = Problem(loop.e, Ve, loop.f)
                ball = prove_ball(problem, sdp_rho) or ball
                upper, upper_e = upper_bound(problem, rho_max=10 * sdp_rho)
            else:
                material = sos_level(polys, solver=solver, options=solver_options)
                sdp_rho = material["rho"]
            notes.append(f"SDP ({used}, {len(polys.vdots)} region(s)): level {sdp_rho:.10g}, "
                         f"status {material['status']}")
        elif degree > 2:
            raise ParameterError("region_of_attraction: the V search (degree > 2) needs a polynomial closed loop",
                                 parameter="degree")
    if sdp_rho is not None and np.isfinite(sdp_rho) and sdp_rho > 0:
        cand = min(sdp_rho, upper) if np.isfinite(upper) else sdp_rho
        if np.isfinite(upper) and sdp_rho > upper:
            notes.append(f"the SDP's level {sdp_rho:.10g} is above a state with Vdot >= 0 at V = {upper:.10g}: "
                         f"the SDP answer is wrong (numerical), the upper bound is the candidate")
    else:
        cand = upper if np.isfinite(upper) else scan
    rho, proof, lowered = _confirm(problem, cand, ball, max_boxes)
    if lowered:
        notes.append(f"branch-and-bound did not confirm (1 - {CONFIRM:g}) x {cand:.10g}; the level was lowered "
                     f"to {rho:.10g}, which it proves")
    P2 = _quadratic(Ve, loop.e)
    area = _area(problem, rho, P2) if rho > 0 else 0.0
    eqs, eqv = _equilibria(diagram, loop, problem, upper_e) if equilibria else ([], [])
    sim_area, sim_box = None, None
    if simulate_grid and rho > 0:
        b = bounding_box(problem, rho)
        if b is not None:
            sim_box = 2.0 * b
            sim_area = _simulated(loop, sim_box, simulate_grid if loop.n == 2 else min(simulate_grid, 9),
                                  simulate_time)
    Vx = loop.in_x(Ve)
    Vfn = ca.Function("V", [loop.fused.x], [Vx])
    return RegionOfAttraction(float(rho), Vx, describe(loop, Ve), degree, used, sdp_rho, float(upper),
                              None if upper_e is None else loop.x_op + upper_e, lowered, proof, material, eqs, eqv,
                              float(area), sim_area, sim_box, history, loop.x_op, notes, time.perf_counter() - t0,
                              Vfn)
