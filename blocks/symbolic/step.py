"""One step of a fused closed loop, as the compiled paths run it.

The step (the discrete work due at the step's start: held outputs of the discrete
rates that hit, then their updates; then one step of a scheme of :mod:`blocks.schemes`, and the signals
and event guards at the start after the updates) is built from
:func:`blocks.symbolic.fuse`'s expressions; :func:`parametric_parts` then moves
what depends on parameters and constant inputs alone out of it, to be computed
once per run.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import casadi as ca

from ..context import layout_of
from ..errors import BlocksError
from ..schemes import Combination, ExplicitRK, scheme
from .fusion import FusedSystem

__all__ = ["discrete_work", "step_function", "rk_step", "StructuredParts", "structured_parts", "has_calls", "parametric_parts"]


def discrete_work(fs: FusedSystem, flags: Any) -> Any:
    """The discrete state after the discrete work of an instant, as an expression of ``flags``.

    With discrete rates, every output in the sorted order (the flagged rates computed and held),
    then the flagged updates; without, the flagged updates from one evaluation.

    Parameters
    ----------
    fs : FusedSystem
        The fused diagram; the result is an expression of its ``t, x, z, u, p``.
    flags : casadi.SX
        One entry per ``fs.updates`` entry, 1 where it hits at ``t`` (shape (len(fs.updates), 1)).

    Returns
    -------
    casadi.SX
        The discrete state after the instant's work, shape (nz, 1).
    """
    x, z, u, p, t = fs.x, fs.z, fs.u, fs.p, fs.t
    if fs.hit is not None:
        return fs.hit(t, x, z, u, p, flags)
    if not fs.updates:
        return z
    pieces = [z[i] for i in range(z.numel())]
    z_slots = layout_of(fs.diagram).z_slots
    for k, (_, _, path, znew) in enumerate(fs.updates):
        s = z_slots[path]
        for i in range(s.start, s.stop):
            pieces[i] = ca.if_else(flags[k] > 0.5, znew[i], pieces[i])
    return ca.vertcat(*pieces)


def step_function(fs: FusedSystem, method: str) -> Any:
    """(x, z, t, h, flags, u, p) -> (x_next, z_next, signals and guards at t after the updates).

    ``flags`` has one entry per ``fs.updates`` entry (its hit at ``t``); every update due at ``t``
    reads the values of the instant's outputs, from the state before any update. ``method`` names a
    fixed-step scheme of :mod:`blocks.schemes`. One SX function: every stage is a copy of the
    right-hand side (see :func:`structured_parts` for large loops).
    """
    x, z, u, p, t = fs.x, fs.z, fs.u, fs.p, fs.t
    h = ca.SX.sym("h")
    flags = ca.SX.sym("flags", len(fs.updates))
    z_after = discrete_work(fs, flags)
    if fs.tm is None:
        f = ca.Function("rhs", [t, x, z, u, p], [fs.xdot])
        x_next = rk_step(scheme(method), lambda tj, xj: f(tj, xj, z_after, u, p), t, x, h)
    else:  # every stage takes the modes of time-switched blocks at the step's start t (the grid snaps it)
        f = ca.Function("rhs", [t, x, z, u, p, fs.tm], [fs.xdot_modes])
        x_next = rk_step(scheme(method), lambda tj, xj: f(tj, xj, z_after, u, p, t), t, x, h)
    out = signals_and_guards(fs)
    sig = ca.Function("sig", [t, x, z, u, p], [out])
    # the signals and the first RK4 stage are evaluated at the same point: merge what they share
    outs = ca.cse([x_next, z_after, sig(t, x, z_after, u, p)])
    return ca.Function("step", [x, z, t, h, flags, u, p], outs)


def _scaled(h: Any, f: Fraction) -> Any:
    """``h * f`` as ``(h * num) / den`` with the trivial factors left out (``h / 2``, ``h``)."""
    num = h if f.numerator == 1 else h * f.numerator
    return num if f.denominator == 1 else num / f.denominator


def _combine(x: Any, h: Any, comb: Combination, ks: list) -> Any:
    """``x + (h / d) * (n_1 k_1 + ...)``, the sum left to right (the form of :mod:`blocks.schemes`)."""
    total = None
    for j, n in comb.terms:
        term = ks[j] if n == 1 else n * ks[j]
        total = term if total is None else total + term
    return x + _scaled(h, Fraction(1, comb.den)) * total


def rk_step(s: ExplicitRK, f: Any, t: Any, x: Any, h: Any) -> Any:
    """The new state of one step of scheme ``s`` as a CasADi expression; ``f(t, x)`` the right-hand side."""
    ks = [f(t, x)]
    for j, comb in enumerate(s.rows, start=1):
        tj = t + _scaled(h, s.c[j]) if s.c[j] else t
        ks.append(f(tj, _combine(x, h, comb, ks)))
    return _combine(x, h, s.weights, ks)


def signals_and_guards(fs: FusedSystem) -> Any:
    """Every signal, then every event guard, as one SX column in ``t, x, z, u, p``."""
    return ca.vertcat(ca.vertcat(*fs.signals.values()) if fs.signals else ca.SX(0, 1),
                      ca.vertcat(*[g for _, _, g in fs.guards]) if fs.guards else ca.SX(0, 1))


def has_calls(fn: Any) -> bool:
    """Whether SX Function ``fn`` calls other functions (call nodes: e.g. a switch of active slots)."""
    return any(fn.instruction_id(k) == ca.OP_CALL for k in range(fn.n_instructions()))


@dataclass(frozen=True)
class StructuredParts:
    """The pieces of a step whose right-hand side has call nodes, for a step written around them.

    Attributes
    ----------
    rhs : casadi.Function
        ``rhs(t, x, z, e) -> (xdot, sel)``: the right-hand side and the selected rows of
        :func:`signals_and_guards` (SX; ``e`` the per-run constants in place of ``u, p``).
    disc : casadi.Function or None
        With discrete rates, ``disc(t, x, z, flags, e) -> z_after``, the instant's whole discrete work.
    updates : tuple of (casadi.Function, int, int)
        Without discrete rates, each periodic update in the order of the step's flags:
        ``update_k(t, x, z, e) -> new`` and the slice ``start:stop`` of ``z`` it writes (a later
        update of the same block wins).
    constants : casadi.Function
        ``constants(u, p) -> e``: the parameter-only values, computed once per run.
    live : tuple of (casadi.Function, int, int)
        For each block that declares the live part of its state (``live_state_length``):
        ``live_k(z) -> n``, the number of leading entries of its state slot ``start:stop`` whose
        derivative may be nonzero (the rest have zero derivative while ``z`` holds: the step
        copies them instead of combining stages).
    """

    rhs: Any
    disc: Any
    updates: tuple
    constants: Any
    live: tuple = ()


def structured_parts(fs: FusedSystem, rows: list[int], prefix: str = "bfnn_") -> StructuredParts:
    """The right-hand side, the discrete work and the per-run constants of a step, apart.

    For a right-hand side with call nodes (a switch on the active slots of a network...), the step
    is written in C around these SX functions (:mod:`blocks.compiled.stages`): the right-hand side
    is generated once and called at each RK4 stage, an update runs only at its hits and writes its
    block's slot in place. The flat step (:func:`step_function`) inlines four copies of the
    right-hand side, one statement per state element and stage: for a loop of a few hundred states
    with call nodes that is megabytes of C (the compiler's time) and copies of every stage's state
    into each call's arguments (the run's). Both do the same IEEE operations in the same order.

    Parameters
    ----------
    fs : FusedSystem
        The fused diagram.
    rows : list of int
        Rows of :func:`signals_and_guards` the right-hand side returns as ``sel``.
    prefix : str
        Prefix of the functions' names (their C symbols).
    """
    x, z, u, p, t = fs.x, fs.z, fs.u, fs.p, fs.t
    flags = ca.SX.sym("flags", len(fs.updates))
    sel = signals_and_guards(fs)
    sel = sel[rows] if rows else ca.SX(0, 1)
    z_slots = layout_of(fs.diagram).z_slots
    if fs.hit is not None:  # discrete rates: the instant's work as one SX function of the flags
        pieces = [discrete_work(fs, flags)]
    else:  # each update alone, on its block's slot: an update not due is not evaluated
        pieces = [znew[z_slots[path].start:z_slots[path].stop] for _, _, path, znew in fs.updates]
    # what depends on parameters and constant inputs only is computed once per run
    (xdot, sel, *pieces), symbols, parametric = parametric_parts([fs.xdot, sel] + pieces, ca.vertcat(u, p))
    e = ca.vertcat(*symbols) if symbols else ca.SX.sym("e", 0)
    constants = ca.Function("constants", [u, p], [ca.vertcat(*parametric) if parametric else ca.SX(0, 1)])
    rhs = ca.Function(f"{prefix}rhs", [t, x, z, e], ca.cse([xdot, sel]))
    live = _live_parts(fs, prefix)
    if fs.hit is not None:
        return StructuredParts(rhs, ca.Function(f"{prefix}disc", [t, x, z, flags, e], pieces), (), constants, live)
    updates = tuple((ca.Function(f"{prefix}update_{k}", [t, x, z, e], [new]), z_slots[path].start,
                     z_slots[path].stop) for k, ((_, _, path, _), new) in enumerate(zip(fs.updates, pieces)))
    return StructuredParts(rhs, None, updates, constants, live)


def _live_parts(fs: FusedSystem, prefix: str) -> tuple:
    """``(live_k(z) -> n, start, stop)`` of each block declaring ``live_state_length(xp, z)``, by state slot."""
    from ..backend import CASADI
    lay = layout_of(fs.diagram)
    out = []
    for path, block in fs.diagram.flat.leaves.items():
        fn = getattr(block, "live_state_length", None)
        if fn is None or path not in lay.x_slots or path not in lay.z_slots:
            continue
        xs, zs = lay.x_slots[path], lay.z_slots[path]
        n = ca.SX(fn(CASADI, fs.z[zs.start:zs.stop]))
        out.append((ca.Function(f"{prefix}live_{len(out)}", [fs.z], [n]), xs.start, xs.stop))
    return tuple(sorted(out, key=lambda e: e[1]))


def parametric_parts(exprs: list[Any], par: Any) -> tuple[list[Any], list[Any], list[Any]]:
    """``casadi.extract_parametric`` with every extracted value written in ``par`` alone.

    CasADi 3.8.2 may return a parametric value in terms of symbols extracted before it (seen when
    one parameter-only argument feeds several call nodes, as the RK4 stages calling one network
    function do); substituting forward until none is left gives values of the parameters only.
    """
    out, symbols, parametric = ca.extract_parametric(exprs, par, {"extract_trivial": True})
    if symbols:
        sym = ca.vertcat(*symbols)
        vals = ca.vertcat(*parametric)
        for _ in range(len(symbols)):
            if not ca.depends_on(vals, sym):
                break
            vals = ca.substitute(vals, sym, vals)
        if ca.depends_on(vals, sym):
            raise BlocksError("could not separate the parameter-only parts of the fused step")
        parametric = [vals[i] for i in range(vals.numel())]
    return out, symbols, parametric
