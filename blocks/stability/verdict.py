"""``check``: is ``Vdot < 0`` on the level set ``{V <= rho}`` of a diagram's closed loop? A verdict, not samples.

The answer is ``"proven"`` only when interval branch-and-bound with outward rounding (:mod:`.bnb`) settles
every box of the level set; ``"counterexample"`` when a state with ``V <= rho`` and ``Vdot >= 0`` is found
and confirmed with outward rounding (local search, :mod:`.counterexample`, or a box centre); else
``"undecided"``. The SOS program (:mod:`.sos`), when the loop has a polynomial form, is reported beside it as
material: its level is a candidate, re-checked, never the proof on its own.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import casadi as ca

from ..keywords import reject_unknown_keywords
from ..errors import ParameterError
from .bnb import BoxProof, Problem, bounding_box, branch_and_bound
from .counterexample import search
from .methods import METHODS, classify, sos_level
from .system import ClosedLoop, candidate, closed_loop

__all__ = ["StabilityVerdict", "Counterexample", "check", "describe"]


@dataclass
class Counterexample:
    """A state where the claim fails: ``V(x) <= rho`` and ``Vdot(x) >= 0`` (confirmed with outward rounding).

    Attributes
    ----------
    x : ndarray, shape (nx,)
        The state (the diagram's continuous state vector).
    V, Vdot : float
        Their values there (floats).
    simulation : blocks.Result or None
        A run of the diagram from ``x`` (``record_states=True``).
    """

    x: np.ndarray
    V: float
    Vdot: float
    simulation: Any = None


@dataclass
class StabilityVerdict:
    """The answer of :func:`check`.

    Attributes
    ----------
    verdict : str
        ``"proven"``, ``"counterexample"`` or ``"undecided"``.
    rho : float
        The level checked.
    V : casadi.SX
        V as an expression of the fused state ``blocks.fuse(diagram).x``.
    V_text : str
        V printed in the state names (``e = x - x_op``).
    method : str
        The method that produced the verdict's material (``"sos"``, ``"sos-regions"``, ``"taylor-sos"`` or
        ``"bnb"``); the proof itself is always the branch-and-bound.
    margin : float
        The largest Vdot found on ``{V = rho}`` by the local search (negative: the level set is inside
        the region where V decreases; a sample, not a bound).
    counterexample : Counterexample or None
    boxes : BoxProof or None
        Branch-and-bound material: the settled boxes, their counts, the proven ball around the equilibrium.
    sos : dict or None
        SOS material: the SDP's rho, its status, the multipliers and the Gram matrices.
    x_op : ndarray
        The equilibrium.
    notes : list of str
    seconds : float
    """

    verdict: str
    rho: float
    V: Any
    V_text: str
    method: str
    margin: float
    counterexample: Counterexample | None = None
    boxes: BoxProof | None = None
    sos: dict | None = None
    x_op: Any = None
    notes: list = field(default_factory=list)
    seconds: float = 0.0

    def __str__(self) -> str:
        lines = [f"{self.verdict}: Vdot < 0 on {{0 < V <= {self.rho:.8g}}}" if self.verdict == "proven" else
                 f"{self.verdict} at rho = {self.rho:.8g}",
                 f"  V = {self.V_text}", f"  method: {self.method}; largest Vdot found on V = rho: {self.margin:.4g}"]
        if self.counterexample is not None:
            c = self.counterexample
            lines.append(f"  counterexample x = {np.round(c.x, 9).tolist()}: V = {c.V:.9g}, Vdot = {c.Vdot:.3g}")
        if self.boxes is not None:
            lines.append(f"  branch-and-bound: {self.boxes.status}, {self.boxes.counts}, {self.boxes.reason}")
        lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)


def describe(loop: ClosedLoop, V: Any, digits: int = 6) -> str:
    """V printed with the state names, ``e_i = x_i - x_op,i`` (coefficients to ``digits`` digits)."""
    from .methods import polynomials
    from .polynomial import NotPolynomial
    names = [f"e[{n}]" for n in loop.names]
    try:
        p = polynomials(loop.e, ca.SX.zeros(loop.n), V).V
    except NotPolynomial:
        return str(V)
    terms = []
    for k, c in sorted(p.terms.items(), key=lambda kv: (-sum(kv[0]), kv[0]), reverse=True):
        mono = "*".join(f"{names[i]}" + (f"^{a}" if a > 1 else "") for i, a in enumerate(k) if a)
        terms.append(f"{c:+.{digits}g}" + (f"*{mono}" if mono else ""))
    return " ".join(terms).lstrip("+") if terms else "0"


def simulate_from(diagram: Any, loop: ClosedLoop, x: np.ndarray, t_final: float) -> Any:
    """A run of the diagram from continuous state ``x`` (other values as at the operating point)."""
    from ..simulator import simulate
    ctx = loop.context.copy()
    ctx.x = np.asarray(x, dtype=float).copy()
    try:
        return simulate(diagram, t_final, solver="rk45", rtol=1e-9, atol=1e-12, context=ctx, record_states=True,
                        max_wall_time=20.0)
    except Exception as exc:  # noqa: BLE001 - a failing run is part of the answer, not an error of check
        return exc


@reject_unknown_keywords
def check(diagram: Any, V: Any = None, rho: float | None = None, op: Any = None, *, method: str = "auto",
          max_boxes: int = 400000, simulate: bool = True, t_final: float = 10.0, sos: bool = True,
          solver: str = "CLARABEL", solver_options: dict | None = None) -> StabilityVerdict:
    """Decide whether ``Vdot < 0`` on ``{0 < V <= rho}`` for the closed loop of ``diagram`` about ``op``.

    Parameters
    ----------
    diagram : Diagram
        A continuous-time diagram of symbolic blocks, autonomous at the operating point (inputs, parameters
        and discrete states held at the context's values).
    V : None, array_like (nx, nx), callable or casadi.SX
        None: ``(x - x_op)' P (x - x_op)`` with ``A'P + PA = -I`` for the linearization ``A`` at ``op``; a
        matrix ``P`` (same form); a function of the continuous state vector (CasADi column; it may take
        ``xp=``); or an expression of ``blocks.fuse(diagram).x``. ``V(x_op)`` must be 0.
    rho : float
        The level (> 0).
    op : Context, optional
        The equilibrium (``blocks.trim`` finds one); default: the diagram's default context.
    method : {"auto", "sos", "sos-regions", "taylor-sos", "bnb"}
        Which SOS material to compute; ``"bnb"`` skips the SDP. The proof is the branch-and-bound in every case.
    max_boxes : int
        Budget of the branch-and-bound.
    simulate : bool
        Simulate the diagram from a counterexample.
    t_final : float
        Length of that simulation [s].
    sos : bool
        Compute the SOS material when the loop has a polynomial form.
    solver, solver_options : str, dict
        The cvxpy solver of the SDP and its options.

    Returns
    -------
    StabilityVerdict

    Raises
    ------
    NotAnEquilibriumError
        When ``op`` is not an equilibrium (naming the state and the residual).
    """
    t0 = time.perf_counter()
    if rho is None or not rho > 0:
        raise ParameterError(f"check: rho must be a level > 0, got {rho}; for the largest certified level use "
                             f"blocks.stability.region_of_attraction", parameter="rho")
    if method not in METHODS:
        raise ParameterError(f"check: method must be one of {METHODS}, got {method!r}", parameter="method")
    loop = closed_loop(diagram, op)
    Ve, _ = candidate(loop, V)
    problem = Problem(loop.e, Ve, loop.f)
    text = describe(loop, Ve)
    notes: list = []
    box = bounding_box(problem, rho)
    point, best = search(problem, rho, box=box)
    used = "bnb"
    material = None
    if sos and method != "bnb":
        kind, polys = classify(loop.e, loop.f, Ve, None if box is None else (-box, box))
        if polys is not None and (method == "auto" or method == polys.method):
            used = polys.method
            material = sos_level(polys, solver=solver, options=solver_options)
            material["pieces"] = len(polys.vdots)
            notes.append(f"SOS ({used}, {len(polys.vdots)} region(s)): the SDP's level is {material['rho']:.10g} "
                         f"({material['status']}); a candidate, re-checked by branch-and-bound")
    boxes = None
    if point is None:
        boxes = branch_and_bound(problem, rho, max_boxes=max_boxes)
        if boxes.status == "counterexample":
            point = boxes.counterexample
    if point is not None:
        v, d = problem.values(point[None, :])
        x = loop.x_op + point
        run = simulate_from(diagram, loop, x, t_final) if simulate else None
        cex = Counterexample(x, float(v[0]), float(d[0]), run)
        verdict = "counterexample"
        best = max(best, float(d[0])) if np.isfinite(best) else float(d[0])
    else:
        cex = None
        verdict = "proven" if boxes.status == "proven" else "undecided"
        if verdict == "undecided":
            notes.append(f"branch-and-bound undecided: {boxes.reason}")
    if boxes is not None and boxes.ball is not None and verdict == "proven":
        notes.append(f"ball about the equilibrium proved from the Hessian of Vdot: V <= {boxes.ball.rho:.4g} "
                     f"(bound {boxes.ball.hessian_bound:.4g} on its eigenvalues)")
    Vx = loop.in_x(Ve)
    return StabilityVerdict(verdict, float(rho), Vx, text, used, float(best), cex, boxes, material, loop.x_op,
                            notes, time.perf_counter() - t0)
