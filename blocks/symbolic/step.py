"""One step of a fused closed loop, as the compiled paths run it.

The step (the discrete work due at the step's start: held outputs of the discrete
rates that hit, then their updates; then one RK4 or Euler step, and the signals
and event guards at the start after the updates) is built from
:func:`blocks.symbolic.fuse`'s expressions; :func:`parametric_parts` then moves
what depends on parameters and constant inputs alone out of it, to be computed
once per run.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from ..context import layout_of
from ..errors import BlocksError
from .fusion import FusedSystem

__all__ = ["discrete_work", "step_function", "parametric_parts"]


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
    reads the values of the instant's outputs, from the state before any update.
    """
    x, z, u, p, t = fs.x, fs.z, fs.u, fs.p, fs.t
    h = ca.SX.sym("h")
    n_up = len(fs.updates)
    flags = ca.SX.sym("flags", n_up)
    z_after = discrete_work(fs, flags)  # the discrete work at t
    f = ca.Function("rhs", [t, x, z, u, p], [fs.xdot])
    if method == "euler":
        x_next = x + h * f(t, x, z_after, u, p)
    else:
        k1 = f(t, x, z_after, u, p)
        k2 = f(t + h / 2, x + h / 2 * k1, z_after, u, p)
        k3 = f(t + h / 2, x + h / 2 * k2, z_after, u, p)
        k4 = f(t + h, x + h * k3, z_after, u, p)
        x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    sig = ca.Function("sig", [t, x, z, u, p], [ca.vertcat(ca.vertcat(*fs.signals.values()) if fs.signals
                                                          else ca.SX(0, 1),
                                                          ca.vertcat(*[g for _, _, g in fs.guards]) if fs.guards
                                                          else ca.SX(0, 1))])
    out = sig(t, x, z_after, u, p)
    # the signals and the first RK4 stage are evaluated at the same point: merge what they share
    outs = ca.cse([x_next, z_after, out]) if hasattr(ca, "cse") else [x_next, z_after, out]
    return ca.Function("step", [x, z, t, h, flags, u, p], outs)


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
