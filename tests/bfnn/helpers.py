"""Evaluate a block's functions directly, on numpy and on CasADi, without a diagram."""

from __future__ import annotations

from typing import Any, Callable

import casadi as ca
import numpy as np

from blocks import LocalContext
from blocks.backend import CASADI, NUMPY


def params_of(block, **over) -> dict[str, Any]:
    """Parameter dict as the engine passes it (floats for scalars, arrays otherwise)."""
    p = {k: s.default.copy() for k, s in block.parameters.items()}
    for k, v in over.items():
        p[k] = block.validate_parameter(k, v)
    return {k: (float(v) if np.ndim(v) == 0 else v) for k, v in p.items()}


def num_ctx(block, t=0.0, x=None, z=None, u=None, p=None) -> LocalContext:
    p = params_of(block) if p is None else p
    raw = {k: np.asarray(v, dtype=float) for k, v in p.items()}
    if x is None and block.state_shape is not None:
        x = block.initial_state(raw)
    if z is None and block.discrete_state_shape is not None:
        z = block.initial_discrete_state(raw)
    u = {k: (float(v) if np.ndim(v) == 0 else np.asarray(v, dtype=float)) for k, v in (u or {}).items()}
    return LocalContext(block.name, NUMPY, t, None if x is None else np.array(x, float),
                        None if z is None else np.array(z, float), u, p)


def _sym(name: str, shape) -> ca.SX:
    shape = tuple(shape)
    if len(shape) == 0:
        return ca.SX.sym(name)
    if len(shape) == 1:
        return ca.SX.sym(name, shape[0])
    return ca.SX.sym(name, *shape)


def _dm(v, shape) -> ca.DM:
    a = np.asarray(v, dtype=float)
    if len(shape) <= 1:
        return ca.DM(a.reshape(-1, 1))
    return ca.DM(a)


def casadi_eval(block, fn: Callable[[LocalContext], Any], ctx: LocalContext, symbolic_params: bool = False):
    """Evaluate ``fn`` on CasADi symbols and substitute the numbers of the numpy context ``ctx``."""
    syms, vals = [], []
    t = ca.SX.sym("t")
    syms.append(t)
    vals.append(ca.DM(ctx.t))
    x = z = None
    if ctx.x is not None:
        x = _sym("x", block.state_shape)
        syms.append(x); vals.append(_dm(ctx.x, block.state_shape))
    if ctx.z is not None:
        z = _sym("z", block.discrete_state_shape)
        syms.append(z); vals.append(_dm(ctx.z, block.discrete_state_shape))
    u = {}
    for name, value in ctx.u.items():
        shape = block.input_ports[name].shape
        u[name] = _sym("u_" + name, shape)
        syms.append(u[name]); vals.append(_dm(value, shape))
    if symbolic_params:
        p = {}
        for name, value in ctx.p.items():
            shape = block.parameters[name].shape
            p[name] = _sym("p_" + name, shape)
            syms.append(p[name]); vals.append(_dm(value, shape))
    else:
        p = dict(ctx.p)
    sctx = LocalContext(block.name, CASADI, t, x, z, u, p)
    out = fn(sctx)
    if not isinstance(out, (ca.SX, ca.DM)):
        out = ca.SX(out)
    f = ca.Function("f", syms, [out])
    return np.array(f(*vals)).astype(float)


def same(a, b) -> float:
    """Largest absolute difference of two values of the same size (shapes flattened)."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b))) if a.size else 0.0
