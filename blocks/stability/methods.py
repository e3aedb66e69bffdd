"""Which method fits a closed loop, and the SOS candidate level of each polynomial method.

:func:`classify` reads the fused expression: ``"sos"`` (polynomial), ``"sos-regions"`` (polynomial pieces
of ``fmin``/``fmax``/``fabs``/``if_else``), ``"taylor-sos"`` (smooth non-polynomial functions, with or
without pieces) or ``"bnb"`` (anything else, or too large for the SDPs). :func:`sos_level` returns the SDP's
candidate rho with its material; :mod:`.bnb` decides what is proven.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

import casadi as ca

from .polynomial import NotPolynomial, Poly, pieces
from .sos import level_program

__all__ = ["Polynomials", "classify", "polynomials", "sos_level", "METHODS"]

METHODS = ("auto", "sos", "sos-regions", "taylor-sos", "bnb")


@dataclass
class Polynomials:
    """The closed loop and V as polynomials, per region (see :mod:`.polynomial`)."""

    method: str
    V: Poly
    fields: list          # per piece: list of n Poly (f_i)
    vdots: list           # per piece: Poly
    regions: list         # per piece: list of Poly (g >= 0)
    xi_bounds: list       # per piece
    n: int
    nv: int
    box: Any = None
    notes: list = field(default_factory=list)


def _trim(p: Poly, nv: int) -> Poly:
    return Poly(nv, {k[:nv]: v for k, v in p.terms.items()})


def polynomials(e: Any, f: Any, V: Any, box: Any = None, *, order: int = 3, max_xi: int = 3) -> Polynomials:
    """The polynomial pieces of ``f`` and ``V`` (Taylor models valid on ``box`` when given).

    Raises
    ------
    NotPolynomial
        When no polynomial form exists (or V itself is not polynomial).
    """
    n = int(e.numel())
    F = ca.Function("fV", [e], [ca.densify(ca.vertcat(f, V))])
    ps, nv = pieces(F, n, box=box, order=order, max_xi=max_xi)
    used = n + max((len(p.xi_bounds) for p in ps), default=0)
    V0 = None
    fields, vdots, regions, xib = [], [], [], []
    for p in ps:
        exprs = [_trim(q, used) for q in p.exprs]
        Vp = exprs[n]
        if any(any(k[n:]) for k in Vp.terms) or (V0 is not None and Vp.key() != V0.key()):
            raise NotPolynomial("V is not one polynomial of the state")
        V0 = Vp
        fi = exprs[:n]
        vd = Poly(used)
        for i in range(n):
            vd = vd + Vp.diff(i) * fi[i]
        fields.append(fi)
        vdots.append(vd)
        regions.append([_trim(g, used) for g in p.regions])
        xib.append(p.xi_bounds)
    has_xi = used > n
    method = "taylor-sos" if has_xi else ("sos-regions" if len(ps) > 1 else "sos")
    return Polynomials(method, V0, fields, vdots, regions, xib, n, used, box)


def classify(e: Any, f: Any, V: Any, box: Any = None, max_vars: int = 4) -> tuple[str, Polynomials | None]:
    """The method for this closed loop and V, with the polynomial pieces when one applies."""
    n = int(e.numel())
    if n > max_vars:
        return "bnb", None
    try:
        return "sos-or-regions", polynomials(e, f, V)
    except NotPolynomial:
        pass
    if box is None:
        return "bnb", None
    try:
        polys = polynomials(e, f, V, box)
    except NotPolynomial:
        return "bnb", None
    if polys.nv > max_vars:
        return "bnb", None
    return "taylor-sos", polys


def sos_level(polys: Polynomials, *, lambda_degree: int = 2, solver: str = "CLARABEL",
              options: dict | None = None) -> dict:
    """Drake's program (one condition per piece): the SDP's largest rho and its certificate."""
    out = level_program(polys.V, list(zip(polys.vdots, polys.regions, polys.xi_bounds)), polys.n, polys.nv,
                        lambda_degree=lambda_degree, solver=solver, options=options)
    return out
