"""A diagram's closed loop in error coordinates about an equilibrium, its candidate V, and the evaluator.

The state is the diagram's continuous state vector (the order :func:`blocks.linearize` uses); the
analysis works with ``e = x - x_op``. Parameters, discrete states and top-level inputs are held at the
values of the operating point's context.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import scipy.linalg

import casadi as ca

from ..backend import CASADI
from ..context import Context
from ..errors import DeclarationError, LinearizationError, NotAnEquilibriumError, ParameterError
from ..symbolic.fusion import fuse
from ..symbolic.lyapunov import evaluate_at

__all__ = ["ClosedLoop", "closed_loop", "candidate", "evaluate", "EQUILIBRIUM_TOL"]

EQUILIBRIUM_TOL = 1e-9
"""Largest |dx/dt| (relative to 1 + |x|) accepted at an equilibrium."""


@dataclass
class ClosedLoop:
    """``de/dt = f(e)`` with ``e = x - x_op``.

    Attributes
    ----------
    fused : FusedSystem
    e : casadi.SX
        The error-coordinate symbol (n x 1).
    f : casadi.SX
        ``f(e)`` (n x 1), every other symbol replaced by its value at the point.
    x_op : ndarray, shape (n,)
    A : ndarray, shape (n, n)
        ``df/de`` at 0.
    names : list of str
        State names.
    context : Context
        The operating point's context.
    residual : ndarray
        ``f(0)``: zero at an exact equilibrium.
    """

    fused: Any
    e: Any
    f: Any
    x_op: np.ndarray
    A: np.ndarray
    names: list
    context: Any
    residual: np.ndarray

    @property
    def n(self) -> int:
        return int(self.e.numel())

    def in_x(self, expr_e: Any) -> Any:
        """An expression of ``e`` rewritten in the fused state ``x`` (``e = x - x_op``)."""
        return ca.substitute(ca.SX(expr_e), self.e, self.fused.x - ca.DM(self.x_op))


def closed_loop(diagram: Any, op: Context | None = None, tol: float = EQUILIBRIUM_TOL) -> ClosedLoop:
    """The closed loop of ``diagram`` about the equilibrium ``op`` (default: the diagram's default context).

    Raises
    ------
    NotAnEquilibriumError
        When ``dx/dt`` at the point exceeds ``tol`` (the message names the state and the residual).
    LinearizationError
        For a loop with discrete updates or that depends on time.
    """
    ctx = op if op is not None else diagram.create_context()
    fs = fuse(diagram, ctx)
    if fs.updates:
        raise LinearizationError("blocks.stability: the diagram has discrete updates (a sampled-data loop); "
                                 "its proofs cover continuous-time loops only: replace the discrete blocks by "
                                 "their continuous counterparts")
    if fs.x.numel() == 0:
        raise LinearizationError("blocks.stability: the diagram has no continuous state")
    f = ca.substitute(fs.xdot, ca.vertcat(fs.z, fs.u, fs.p), ca.vertcat(ca.DM(fs.z0), ca.DM(fs.u0), ca.DM(fs.p0)))
    if ca.depends_on(f, fs.t):
        raise LinearizationError("blocks.stability: the closed loop depends on time (a source or a time-varying "
                                 "block); stability of a level set needs an autonomous loop: hold the sources "
                                 "constant")
    f = ca.substitute(f, fs.t, ca.DM(ctx.t))
    x_op = np.asarray(fs.x0, dtype=float).ravel()
    r = np.asarray(ca.Function("f0", [fs.x], [f])(x_op), dtype=float).ravel()
    worst = int(np.argmax(np.abs(r)))
    if not np.abs(r[worst]) <= tol * (1.0 + np.max(np.abs(x_op))):
        raise NotAnEquilibriumError(
            f"blocks.stability: the point is not an equilibrium: d/dt {fs.state_names[worst]} = {r[worst]:.6g} "
            f"(largest of the residual {np.round(r, 9).tolist()}, tolerance {tol:g}); find one with "
            f"blocks.trim(diagram) and pass it as op=", residual=r, names=fs.state_names, point=ctx)
    e = ca.SX.sym("e", fs.x.numel())
    fe = ca.substitute(f, fs.x, ca.DM(x_op) + e)
    A = np.asarray(ca.Function("A", [e], [ca.jacobian(fe, e)])(np.zeros(e.numel())), dtype=float)
    return ClosedLoop(fs, e, fe, x_op, A, list(fs.state_names), ctx, r)


def candidate(loop: ClosedLoop, V: Any) -> tuple[Any, str]:
    """The Lyapunov candidate as an SX expression of ``loop.e``, and how it was given.

    ``V`` is None (``e'Pe`` with ``A'P + PA = -I``), a matrix ``P``, a callable of the state vector
    (called with a CasADi column; with ``xp=`` the CasADi namespace if it takes that keyword), or an SX
    expression of the fused state symbol ``fs.x``.
    """
    n = loop.n
    e = loop.e
    if V is None:
        if np.max(np.linalg.eigvals(loop.A).real) >= 0:
            raise LinearizationError(
                f"blocks.stability: the linearization at the point is not asymptotically stable (eigenvalues "
                f"{np.round(np.linalg.eigvals(loop.A), 6).tolist()}): no quadratic Lyapunov function solves "
                f"A'P + PA = -I; pass V=")
        P = scipy.linalg.solve_continuous_lyapunov(loop.A.T, -np.eye(n))
        P = 0.5 * (P + P.T)
        return ca.mtimes([e.T, ca.DM(P), e]), "lyapunov(A'P+PA=-I)"
    if isinstance(V, (ca.SX, ca.MX)) or (hasattr(V, "is_symbolic") and not isinstance(V, np.ndarray)):
        expr = ca.SX(V)
        fs = loop.fused
        known = {fs.x[i].name() for i in range(fs.x.numel())}
        extra = sorted({s.name() for s in ca.symvar(expr)} - known)
        if extra:
            raise DeclarationError(f"blocks.stability: V depends on symbols other than the fused state "
                                   f"(blocks.fuse(diagram).x): {extra[:6]}")
        out = ca.substitute(expr, fs.x, ca.DM(loop.x_op) + e)
        how = "expression"
    elif callable(V):
        x = ca.DM(loop.x_op) + e
        kw = {"xp": CASADI} if "xp" in inspect.signature(V).parameters else {}
        out = ca.SX(V(x, **kw))
        how = "function"
    else:
        P = np.asarray(V, dtype=float)
        if P.shape != (n, n):
            raise ParameterError(f"blocks.stability: V as a matrix must be {n}x{n} (the continuous state "
                                 f"{loop.names}), got shape {P.shape}", parameter="V")
        P = 0.5 * (P + P.T)
        if np.min(np.linalg.eigvalsh(P)) <= 0:
            raise ParameterError("blocks.stability: V = (x - x_op)' P (x - x_op) needs P positive definite",
                                 parameter="V")
        return ca.mtimes([e.T, ca.DM(P), e]), "matrix"
    if out.numel() != 1:
        raise DeclarationError(f"blocks.stability: V must be a scalar, got shape {out.shape}")
    v0 = float(ca.Function("v0", [e], [out])(np.zeros(n)))
    if abs(v0) > 1e-12:
        raise ParameterError(f"blocks.stability: V must vanish at the equilibrium, V(x_op) = {v0:.6g}",
                             parameter="V")
    return out, how


def evaluate(diagram: Any, expr: Any, states: Any, context: Context | None = None) -> np.ndarray:
    """Evaluate an expression of the fused symbols at given continuous states, in one call.

    Parameters
    ----------
    diagram : Diagram
    expr : casadi.SX or callable
        In the symbols of ``blocks.fuse(diagram)`` (``fs.x``, ``fs.p``, ``fs.t``, ...), any shape; or
        ``expr(fs) -> SX`` (``lambda fs: fs.state("plant")[0] ** 2``).
    states : array_like, shape (N, nx) or (nx,)
        Continuous states, in the order of ``fs.state_names``.
    context : Context, optional
        Values of time, parameters, discrete states and inputs (default context if omitted).

    Returns
    -------
    ndarray
        Shape ``(N,)`` for a scalar expression, else ``(N, numel)`` (``(...)`` without the first axis for
        one state given as a vector).

    Examples
    --------
    >>> import numpy as np, blocks
    >>> from blocks import library as L
    >>> b = blocks.DiagramBuilder(); _ = b.add(L.Integrator(name="i")); _ = b.add(L.Gain(-2.0, name="k"))
    >>> b.connect("i.y", "k.u"); b.connect("k.y", "i.u"); d = b.build()
    >>> from blocks.stability import evaluate
    >>> evaluate(d, lambda fs: fs.xdot * fs.x, [[1.0], [3.0]]).tolist()
    [-2.0, -18.0]
    """
    ctx = context if context is not None else diagram.create_context()
    fs = fuse(diagram, ctx)
    e = ca.SX(expr(fs) if callable(expr) else expr)
    X = np.asarray(states, dtype=float)
    one = X.ndim == 1
    X = np.atleast_2d(X)
    if X.shape[1] != fs.x.numel():
        raise ParameterError(f"evaluate: states must have {fs.x.numel()} columns ({fs.state_names}), got "
                             f"shape {X.shape}", parameter="states")
    out = evaluate_at(fs.args, [np.array([ctx.t]), X, fs.z0, fs.u0, fs.p0], {"e": e})["e"]
    return out[0] if one else out
