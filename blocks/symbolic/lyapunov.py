"""Derivatives of symbolic functions along a fused diagram's dynamics, and their evaluation.

:func:`lie_derivative` (``blocks.lie_derivative``) covers a scalar ``V`` built only from the fused
symbols, with its evaluation along a result. Stability arguments need a little more: expressions with extra
free symbols that are constants of the motion (ideal network weights ``W*``,
a candidate rate ``gamma``), vector-valued expressions (every term of a
derivative at once), and evaluation at arbitrary sample points (a grid over
the state space, random points) as well as along a simulation result.

* :func:`time_derivative`: ``d/dt e = (de/dx) xdot + de/dt`` along the fused
  flow, for any SX expression ``e`` (extra symbols are held constant;
  discrete states are constant between updates); the one derivative that
  :func:`lie_derivative` uses too.
* :func:`evaluate_at`: named expressions at ``n`` points given per symbol.
* :func:`evaluate_along`: named expressions at every sample of a result
  recorded with ``record_states=True``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

import casadi as ca

from ..errors import DeclarationError, SimulationError

__all__ = ["time_derivative", "evaluate_at", "evaluate_along", "free_symbols_outside", "lie_derivative",
           "LieDerivative"]


def time_derivative(fs: Any, expr: Any) -> Any:
    """Derivative of ``expr`` along the fused dynamics of ``fs`` (:class:`blocks.symbolic.FusedSystem`).

    Parameters
    ----------
    fs : FusedSystem
    expr : casadi.SX
        Any shape; it may contain the fused symbols ``t, x, z, u, p`` and any
        other SX symbols, which are treated as constants.

    Returns
    -------
    casadi.SX
        Same shape as ``expr``: ``jacobian(expr, x) xdot + jacobian(expr, t)``
        (``z`` and ``u`` held constant: between discrete updates, and for
        constant top-level inputs).
    """
    e = ca.SX(expr)
    flat = ca.reshape(e, e.numel(), 1)
    d = ca.jtimes(flat, fs.x, fs.xdot) + ca.jacobian(flat, fs.t)
    return ca.reshape(d, e.shape[0], e.shape[1])


def free_symbols_outside(expr: Any, symbols: Sequence[Any]) -> list[str]:
    """Names of the symbols of ``expr`` that are not among ``symbols`` (for error messages)."""
    known = set()
    for s in symbols:
        for i in range(s.numel()):
            known.add(s[i].name())
    return sorted({v.name() for v in ca.symvar(ca.SX(expr))} - known)


def _name(s: Any) -> str:
    if s.numel() == 0:
        return "(empty)"
    n = s[0].name()
    return n.rsplit("_", 1)[0] if s.numel() > 1 and n.endswith("_0") else n


def _function(symbols: Sequence[Any], exprs: Mapping[str, Any]) -> Any:
    flat = [ca.reshape(ca.SX(e), ca.SX(e).numel(), 1) for e in exprs.values()]
    missing = sorted({n for e in flat for n in free_symbols_outside(e, symbols)})
    if missing:
        raise DeclarationError(f"the expressions depend on symbols that were given no values: {missing[:8]}"
                               + (" ..." if len(missing) > 8 else "") + "; pass them in 'symbols'/'constants'")
    return ca.Function("evaluate", list(symbols), flat)


def evaluate_at(symbols: Sequence[Any], values: Sequence[Any], exprs: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Evaluate named expressions at ``n`` points.

    Parameters
    ----------
    symbols : sequence of casadi.SX
        The symbols (column vectors) the expressions depend on.
    values : sequence of array_like
        One per symbol: shape ``(n, numel)`` (a row per point) or ``(numel,)``
        (the same value at every point).
    exprs : mapping of str to casadi.SX

    Returns
    -------
    dict of str to ndarray
        Each expression as ``(n, numel)`` (``(n,)`` for a scalar).
    """
    if len(symbols) != len(values):
        raise DeclarationError(f"{len(symbols)} symbols but {len(values)} value arrays")
    rows = []
    n = 1
    for s, v in zip(symbols, values):
        a = np.asarray(v, dtype=float)
        k = s.numel()
        if a.ndim <= 1:
            if a.size != k:
                raise DeclarationError(f"symbol '{_name(s)}' has {k} element(s), got a value of {a.size}")
            a = a.reshape(1, k)
        elif a.shape[1] != k:
            raise DeclarationError(f"symbol '{_name(s)}' has {k} element(s), got points of width {a.shape[1]}")
        rows.append(a)
        if a.shape[0] != 1:
            if n != 1 and a.shape[0] != n:
                raise DeclarationError(f"inconsistent numbers of points: {n} and {a.shape[0]}")
            n = a.shape[0]
    fn = _function(symbols, exprs).map(n)
    args = [np.tile(a.T, (1, n)) if a.shape[0] == 1 else a.T for a in rows]
    out = fn(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    res = {}
    for name, e, o in zip(exprs, exprs.values(), out):
        arr = np.array(o, dtype=float).T
        res[name] = arr[:, 0] if ca.SX(e).numel() == 1 else arr
    return res


def evaluate_along(fs: Any, result: Any, exprs: Mapping[str, Any],
                   constants: Sequence[tuple[Any, Any]] | None = None) -> dict[str, np.ndarray]:
    """Evaluate named expressions of a fused system at every sample of ``result``.

    Parameters
    ----------
    fs : FusedSystem
        The fused system of the diagram that produced ``result``.
    result : blocks.Result
        Simulated with ``record_states=True`` (``result.x``, ``result.z``).
    exprs : mapping of str to casadi.SX
        Expressions in ``fs.t, fs.x, fs.z, fs.u, fs.p`` and the symbols of ``constants``.
    constants : sequence of (casadi.SX, array_like), optional
        Extra symbols and their values (the same at every sample); pairs, because
        CasADi symbols are not hashable.

    Returns
    -------
    dict of str to ndarray
        Each expression as ``(n_samples, numel)`` (``(n_samples,)`` for a scalar).
    """
    if result.x is None:
        raise SimulationError("the result has no recorded states: simulate with record_states=True")
    n = len(result.t)
    params = []
    for path, sl in fs.param_slices.items():
        if path not in result.params:
            raise DeclarationError(f"the result has no value of parameter '{path}': it was produced by "
                                   f"another diagram", parameter=path)
        params.append(np.asarray(result.params[path], dtype=float).ravel())
    p = np.concatenate(params) if params else np.zeros(0)
    x = np.asarray(result.x, dtype=float).reshape(n, -1)
    z = np.asarray(result.z, dtype=float).reshape(n, -1) if fs.z.numel() else np.zeros((n, 0))
    symbols = [fs.t, fs.x, fs.z, fs.u, fs.p]
    values = [np.asarray(result.t, dtype=float).reshape(n, 1), x, z, fs.u0, p]
    for s, v in (constants or ()):
        symbols.append(s)
        values.append(np.asarray(v, dtype=float).ravel())
    return evaluate_at(symbols, values, exprs)


def lie_derivative(diagram: Any, V: Callable[[Any], Any] | Any, context: Any = None) -> "LieDerivative":
    """The derivative of a scalar function of the state along the diagram's dynamics.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic-capable.
    V : callable or casadi.SX
        ``V(fs) -> SX`` built from the :class:`~blocks.symbolic.fusion.FusedSystem` symbols
        (``fs.state("plant")``, ``fs.param("ctrl.K1")``, ``fs.t``), or an SX expression in ``fs.x`` etc.
    context : Context, optional
        Values of the parameters and inputs the system is fused with (default context if omitted).

    Returns
    -------
    LieDerivative
        ``.V`` and ``.Vdot`` (SX, ``Vdot = dV/dx f + dV/dt``, from :func:`time_derivative`) and
        ``.along(result)`` evaluating both along a result recorded with ``record_states=True``.
    """
    from .fusion import fuse
    fs = fuse(diagram, context)
    expr = ca.SX(V(fs) if callable(V) else V)
    if expr.numel() != 1:
        raise DeclarationError(f"V must be a scalar, got shape {expr.shape}")
    return LieDerivative(fs, expr, time_derivative(fs, expr))


@dataclass
class LieDerivative:
    """A scalar V of the state and its derivative along the fused dynamics (see :func:`lie_derivative`).

    Attributes
    ----------
    fused : FusedSystem
        The fused system V is a function of.
    V, Vdot : casadi.SX
        The function and its derivative along the dynamics (1x1).
    """

    fused: Any
    V: Any
    Vdot: Any
    _fn: Any = field(default=None, repr=False)

    def function(self) -> Any:
        """``casadi.Function(t, x, z, u, p) -> (V, Vdot)``."""
        if self._fn is None:
            self._fn = ca.Function("lyap", self.fused.args, [self.V, self.Vdot], ["t", "x", "z", "u", "p"],
                                   ["V", "Vdot"])
        return self._fn

    def along(self, result: Any) -> tuple[np.ndarray, np.ndarray]:
        """V(t_k) and Vdot(t_k) at every sample of ``result``.

        Parameters
        ----------
        result : blocks.Result
            A run of the fused diagram, simulated with ``record_states=True``.

        Returns
        -------
        (ndarray, ndarray)
            V and Vdot, shape ``(n_samples,)`` each.
        """
        out = evaluate_along(self.fused, result, {"V": self.V, "Vdot": self.Vdot})
        return out["V"], out["Vdot"]

