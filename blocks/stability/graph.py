"""Walking a CasADi SX function op by op in another algebra (intervals, polynomials).

An SX :class:`casadi.Function` is a straight-line program over work slots: each instruction reads slots
(or an input nonzero, or a constant) and writes one slot. :func:`walk` replays that program with the
values of an *algebra*: any object with one method per operation (``add``, ``mul``, ``sin``, ...) and
``const``. The interval evaluator (:mod:`.intervals`) and the polynomial extractor
(:mod:`.polynomial`) are two such algebras, so both see exactly the expression CasADi evaluates.
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

from ..errors import SymbolicUnsupportedError

__all__ = ["walk", "program", "op_names", "DISCONTINUOUS", "PIECEWISE"]

_BINARY = {ca.OP_ADD: "add", ca.OP_SUB: "sub", ca.OP_MUL: "mul", ca.OP_DIV: "div", ca.OP_POW: "pow",
           ca.OP_CONSTPOW: "pow", ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax", ca.OP_LT: "lt", ca.OP_LE: "le",
           ca.OP_EQ: "eq", ca.OP_NE: "ne", ca.OP_AND: "and_", ca.OP_OR: "or_", ca.OP_IF_ELSE_ZERO: "if_else_zero",
           ca.OP_ATAN2: "atan2", ca.OP_COPYSIGN: "copysign", ca.OP_HYPOT: "hypot"}
_UNARY = {ca.OP_NEG: "neg", ca.OP_SQ: "sq", ca.OP_TWICE: "twice", ca.OP_SQRT: "sqrt", ca.OP_SIN: "sin",
          ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_TANH: "tanh",
          ca.OP_ATAN: "atan", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh",
          ca.OP_FABS: "fabs", ca.OP_SIGN: "sign", ca.OP_INV: "inv", ca.OP_NOT: "not_", ca.OP_FLOOR: "floor",
          ca.OP_CEIL: "ceil", ca.OP_ERF: "erf", ca.OP_LOG1P: "log1p", ca.OP_EXPM1: "expm1", ca.OP_ASSIGN: "assign"}

DISCONTINUOUS = {"lt", "le", "eq", "ne", "and_", "or_", "not_", "if_else_zero", "sign", "floor", "ceil", "copysign"}
"""Operations whose result jumps: a mean-value form is not valid across them."""
PIECEWISE = {"fmin", "fmax", "fabs"}
"""Continuous operations made of polynomial pieces."""

_CACHE: dict[int, tuple[Any, list]] = {}


def program(fn: Any) -> list[tuple[str, tuple, int, float]]:
    """The instructions of an SX function as ``(op, inputs, output, constant)``; cached per function."""
    key = id(fn)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is fn:
        return hit[1]
    prog = []
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        ins = tuple(fn.instruction_input(k))
        outs = tuple(fn.instruction_output(k))
        if op == ca.OP_INPUT:
            prog.append(("input", ins, outs[0], 0.0))
        elif op == ca.OP_OUTPUT:
            prog.append(("output", ins, outs, 0.0))
        elif op == ca.OP_CONST:
            prog.append(("const", (), outs[0], float(fn.instruction_constant(k))))
        elif op in _BINARY:
            prog.append((_BINARY[op], ins[:2], outs[0], 0.0))
        elif op in _UNARY:
            prog.append((_UNARY[op], ins[:1], outs[0], 0.0))
        else:
            raise SymbolicUnsupportedError(f"blocks.stability: the expression uses CasADi operation #{op}, which "
                                           f"the interval and polynomial evaluators do not know")
    _CACHE[key] = (fn, prog)
    return prog


def op_names(fn: Any) -> set[str]:
    """The names of the operations an SX function uses (``{"add", "sin", ...}``)."""
    return {ins[0] for ins in program(fn)} - {"input", "output", "const"}


def walk(fn: Any, inputs: Sequence[Sequence[Any]], algebra: Any) -> list[list[Any]]:
    """Evaluate ``fn`` with the values of ``algebra``.

    Parameters
    ----------
    fn : casadi.Function
        An SX function (``ca.Function(name, [x], [e1, e2])``, dense outputs).
    inputs : sequence of sequence
        For each input, one algebra value per nonzero.
    algebra : object
        With ``const(c)`` and one method per operation name of :data:`_BINARY` / :data:`_UNARY`.

    Returns
    -------
    list of list
        For each output, one algebra value per nonzero (``algebra.const(0.0)`` where structurally zero).
    """
    w: list[Any] = [None] * fn.sz_w()
    outs = [[algebra.const(0.0)] * fn.nnz_out(i) for i in range(fn.n_out())]
    for op, ins, out, c in program(fn):
        if op == "input":
            w[out] = inputs[ins[0]][ins[1]]
        elif op == "output":
            outs[out[0]][out[1]] = w[ins[0]]
        elif op == "const":
            w[out] = algebra.const(c)
        elif op == "assign":
            w[out] = w[ins[0]]
        elif len(ins) == 2:
            w[out] = getattr(algebra, op)(w[ins[0]], w[ins[1]])
        else:
            w[out] = getattr(algebra, op)(w[ins[0]])
    return outs
