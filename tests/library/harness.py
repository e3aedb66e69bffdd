"""Evaluate a library block's functions directly on both backends, without the engine.

``evaluate`` builds a :class:`blocks.LocalContext` on the numpy backend (scalar
parameters as floats, as the engine passes them) and one on the CasADi backend in
which time, states, inputs and *parameters* are SX symbols, turns the CasADi result
into a ``casadi.Function``, evaluates that at the same numbers, and checks the two
agree. It returns the numpy value, to be compared with independent truth by the test.
"""

from __future__ import annotations

from typing import Any, Callable

import casadi as ca
import numpy as np

from blocks.backend import CASADI, NUMPY
from blocks.block import Block, LocalContext

SYMBOLIC_TOL = 1e-14


def _cshape(shape: tuple[int, ...]) -> tuple[int, int]:
    if len(shape) == 0:
        return (1, 1)
    if len(shape) == 1:
        return (shape[0], 1)
    return shape  # type: ignore[return-value]


def _sym(name: str, shape: tuple[int, ...]) -> ca.SX:
    return ca.SX.sym(name, *_cshape(shape))


def _dm(value: Any, shape: tuple[int, ...]) -> ca.DM:
    return ca.DM(np.asarray(value, dtype=float).reshape(_cshape(shape)))


def contexts(block: Block, t: float = 0.0, x: Any = None, z: Any = None, u: dict | None = None,
             p: dict | None = None):
    """The numpy context, the symbolic context, and the (symbols, numbers) pairs of the latter."""
    params = {n: spec.default for n, spec in block.parameters.items()}
    params.update({n: np.asarray(v, dtype=float) for n, v in (p or {}).items()})
    u = {n: np.asarray(v, dtype=float) for n, v in (u or {}).items()}
    x = None if x is None else np.asarray(x, dtype=float).reshape(block.state_shape)
    z = None if z is None else np.asarray(z, dtype=float).reshape(block.discrete_state_shape)
    num = LocalContext(block.name, NUMPY, t, x, z, dict(u),
                       {n: float(v) if v.ndim == 0 else v for n, v in params.items()})
    pairs = [(ca.SX.sym("t"), ca.DM(t))]
    sx = xs = None
    if x is not None:
        xs = _sym("x", x.shape)
        pairs.append((xs, _dm(x, x.shape)))
    if z is not None:
        sx = _sym("z", z.shape)
        pairs.append((sx, _dm(z, z.shape)))
    us = {}
    for n, v in u.items():
        us[n] = _sym(f"u_{n}", v.shape)
        pairs.append((us[n], _dm(v, v.shape)))
    ps = {}
    for n, v in params.items():
        ps[n] = _sym(f"p_{n}", v.shape)
        pairs.append((ps[n], _dm(v, v.shape)))
    sym = LocalContext(block.name, CASADI, pairs[0][0], xs, sx, us, ps)
    return num, sym, pairs


def evaluate(block: Block, fn: Callable[[LocalContext], Any], shape: tuple[int, ...] | None = None,
             tol: float = SYMBOLIC_TOL, **values: Any) -> np.ndarray:
    """``fn(ctx)`` on numpy, checked against the same function on CasADi symbols; returns the numpy value.

    ``shape`` is the expected numpy shape of the result (checked when given).
    """
    num, sym, pairs = contexts(block, **values)
    y_num = np.asarray(fn(num), dtype=float)
    if shape is not None:
        assert y_num.shape == tuple(shape), f"numpy result shape {y_num.shape}, expected {shape}"
    expr = fn(sym)
    if not isinstance(expr, (ca.SX, ca.DM)):
        expr = ca.DM(np.asarray(expr, dtype=float))
    f = ca.Function("f", [s for s, _ in pairs], [ca.SX(expr)])
    y_sym = np.array(f(*[v for _, v in pairs]).full())
    assert y_sym.size == y_num.size, f"CasADi result shape {y_sym.shape} vs numpy {y_num.shape}"
    y_sym = y_sym.reshape(y_num.shape)  # (n, 1) columns and 1x1 scalars back to numpy shapes
    scale = max(1.0, float(np.max(np.abs(y_num)))) if y_num.size else 1.0
    np.testing.assert_allclose(y_sym, y_num, rtol=0, atol=tol * scale)
    return y_num


def output(block: Block, port: str = "y", **values: Any) -> np.ndarray:
    """Value of output ``port`` on both backends (checked equal), with the declared shape."""
    spec = block.output_ports[port]
    return evaluate(block, spec.calc, spec.shape, **values)
