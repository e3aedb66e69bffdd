"""Logic as real signals: RelationalOperator, LogicalOperator, CompareToConstant, CompareToZero, IntervalTest,
and the edge detectors DetectIncrease, DetectDecrease, DetectChange, DetectRisePositive, DetectFallNegative.

A logic value is a real signal equal to 1.0 (true) or 0.0 (false); an input is true where it is
nonzero. The outputs are piecewise constant: where a comparison switches the output jumps and its
derivative is 0 on either side (``linearize`` gives 0). The comparisons declare no events; with an
adaptive solver, give a ``max_step`` when the switching time matters, or compare a sampled signal.

The edge detectors are discrete: at each hit they compare ``u(t_k)`` with the input of the previous
hit (``initial`` before the first) and hold the result until the next hit. Their sample time is
inherited from what feeds them (it must be discrete), or ``period=``.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError
from ._common import Param, declare_shaped, numeric, shape_is_open, variadic_names
from .discrete import declare_rate
from .feedthrough import FeedthroughBlock

__all__ = ["CombinatorialLogic", "RelationalOperator", "LogicalOperator", "CompareToConstant", "CompareToZero", "IntervalTest",
           "DetectIncrease", "DetectDecrease", "DetectChange", "DetectRisePositive", "DetectFallNegative",
           "RELATIONS", "LOGICAL_OPERATORS"]

#: Simulink's relational operators, each ``f(a, b) -> condition`` on both backends
RELATIONS: dict[str, Callable[[Any, Any], Any]] = {
    "==": lambda a, b: a == b, "~=": lambda a, b: a != b, "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b, ">=": lambda a, b: a >= b,
}


def _relation(block: Block, op: str) -> str:
    op = "~=" if op == "!=" else op
    if op not in RELATIONS:
        raise DeclarationError(f"{type(block).__name__} '{block.name}': operator must be one of "
                               f"{', '.join(RELATIONS)} (or '!='), got {op!r}", block=block.name, parameter="operator")
    return op


def _truth(xp: Any, cond: Any) -> Any:
    return xp.where(cond, 1.0, 0.0)


class _Comparison(FeedthroughBlock):
    """``y = 1.0 if a <op> b else 0.0`` for the two sides :meth:`sides` gives."""

    def __init__(self, operator: str = "<=", *, shape: Any = None, name: str | None = None,
                 _parameters: Any = None) -> None:
        super().__init__(shape=shape, name=name, _parameters=_parameters)
        self.operator = _relation(self, operator)

    def sides(self, ctx: LocalContext) -> tuple[Any, Any]:
        raise NotImplementedError

    def calc(self, ctx: LocalContext) -> Any:
        return _truth(ctx.xp, RELATIONS[self.operator](*self.sides(ctx)))


class RelationalOperator(_Comparison):
    """``y = 1.0 if u0 <op> u1 else 0.0`` element-wise (Simulink's Relational Operator).

    Parameters
    ----------
    operator : {"==", "~=", "<", "<=", ">", ">="}, default "<="
        The comparison (``"!="`` is accepted for ``"~="``).
    shape, name
        Shape of ``u0``, ``u1`` and ``y`` (the wiring's when not given); the block's name.
    """

    inputs = ("u0", "u1")

    def sides(self, ctx: LocalContext) -> tuple[Any, Any]:
        return ctx.u["u0"], ctx.u["u1"]


class CompareToConstant(_Comparison):
    """``y = 1.0 if u <op> constant else 0.0`` element-wise (Simulink's Compare To Constant).

    Parameters
    ----------
    operator : {"==", "~=", "<", "<=", ">", ">="}, default "<="
        How ``u`` compares with the constant.
    constant : array_like, default 3.0
        The right-hand side (Simulink's default), a declared parameter.
    shape, name
        Shape of ``u`` and ``y``: ``shape``, that of ``constant``, or the wiring's; the block's name.
    """

    def __init__(self, operator: str = "<=", constant: Any = 3.0, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(operator, shape=shape, name=name, _parameters={"constant": Param(constant, "right-hand side")})

    def sides(self, ctx: LocalContext) -> tuple[Any, Any]:
        return ctx.u["u"], ctx.p["constant"]


class CompareToZero(CompareToConstant):
    """``y = 1.0 if u <op> 0 else 0.0`` element-wise (Simulink's Compare To Zero): a :class:`CompareToConstant` of 0.

    Parameters
    ----------
    operator, shape, name
        As for :class:`CompareToConstant`.
    """

    def __init__(self, operator: str = "<=", *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(operator, 0.0, shape=shape, name=name)


#: Simulink's logical operators: name -> (fold over the inputs' truth values, negate the result)
LOGICAL_OPERATORS = ("AND", "OR", "NAND", "NOR", "XOR", "NXOR", "NOT")


class LogicalOperator(Block):
    """``y = u0 AND u1 AND ...`` (or OR, NAND, NOR, XOR, NXOR; NOT of one input), 1.0 or 0.0 element-wise.

    An input is true where it is nonzero (Simulink's Logical Operator on real inputs). XOR is true
    for an odd number of true inputs, NXOR for an even number.

    Parameters
    ----------
    operator : {"AND", "OR", "NAND", "NOR", "XOR", "NXOR", "NOT"}, default "AND"
        The operation.
    n_inputs : int, optional
        Number of inputs: default 2 (1 for NOT, which takes exactly one).
    shape, name
        Shape of every input and of ``y`` (the wiring's when not given); the block's name.

    Ports: ``u0, u1, ...`` (``u`` for one input) and ``y`` of ``shape``; direct feedthrough. Sample time:
    inherited.
    """

    def __init__(self, operator: str = "AND", n_inputs: int | None = None, *, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        op = str(operator).upper()
        if op not in LOGICAL_OPERATORS:
            raise DeclarationError(f"LogicalOperator '{self.name}': operator must be one of "
                                   f"{', '.join(LOGICAL_OPERATORS)}, got {operator!r}", block=self.name,
                                   parameter="operator")
        n = (1 if op == "NOT" else 2) if n_inputs is None else int(n_inputs)
        if (op == "NOT") != (n == 1) or n < 1:
            raise DeclarationError(f"LogicalOperator '{self.name}': {op} takes "
                                   f"{'one input' if op == 'NOT' else 'two or more inputs'}, got n_inputs={n_inputs}",
                                   block=self.name, parameter="n_inputs")
        self.operator = op
        self._names = variadic_names("u", n)
        self.declare_output("y", declare_shaped(self, shape, {}, self._names), self.calc_y)
        if shape is None:
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, op = ctx.xp, self.operator
        truth = [_truth(xp, ctx.u[n] != 0) for n in self._names]
        if op == "NOT":
            return 1.0 - truth[0]
        if op in ("AND", "NAND"):
            y = truth[0]
            for t in truth[1:]:
                y = y * t
        elif op in ("OR", "NOR"):
            y = truth[0]
            for t in truth[1:]:
                y = xp.maximum(y, t)
        else:                                    # XOR, NXOR: the parity of the true inputs
            y = truth[0]
            for t in truth[1:]:
                y = y + t - 2.0 * y * t
        return 1.0 - y if op in ("NAND", "NOR", "NXOR") else y


class IntervalTest(FeedthroughBlock):
    """``y = 1.0 if lower <= u <= upper else 0.0`` element-wise (Simulink's Interval Test).

    Parameters
    ----------
    lower, upper : array_like, default -1.0, 1.0
        The interval's ends, ``lower <= upper`` (Simulink's defaults).
    closed_lower, closed_upper : bool, default True
        Whether each end belongs to the interval.
    shape, name
        Shape of ``u`` and ``y``: ``shape``, that of the ends, or the wiring's; the block's name.
    """

    def __init__(self, lower: Any = -1.0, upper: Any = 1.0, *, closed_lower: bool = True, closed_upper: bool = True,
                 shape: Any = None, name: str | None = None) -> None:
        from ..checks import ordered
        super().__init__(shape=shape, name=name, _parameters={
            "lower": Param(lower, "lower end"), "upper": Param(upper, "upper end", ordered("lower", "upper"))})
        self.closed_lower, self.closed_upper = bool(closed_lower), bool(closed_upper)

    def calc(self, ctx: LocalContext) -> Any:
        u, p, xp = ctx.u["u"], ctx.p, ctx.xp
        above = _truth(xp, u >= p["lower"] if self.closed_lower else u > p["lower"])
        below = _truth(xp, u <= p["upper"] if self.closed_upper else u < p["upper"])
        return above * below


class _EdgeDetector(Block):
    """Compare each hit's input with the previous hit's; the subclasses say how."""

    def __init__(self, *, initial: Any = 0.0, period: float | None = None, offset: float = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        declare_rate(self, period, offset)
        values = {"initial": Param(initial, "the input before the first hit")}
        shp = declare_shaped(self, shape, values)
        self.declare_discrete_state(shp, initial=self._initial_input)
        self.declare_output("y", shp, self.calc_y, feedthrough=("u",))
        self.declare_update(self.update)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    @staticmethod
    def _initial_input(p: dict[str, Any]) -> Any:
        return p["initial"]

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        raise NotImplementedError

    def calc_y(self, ctx: LocalContext) -> Any:
        return _truth(ctx.xp, self._detect(ctx.xp, ctx.u["u"], ctx.z))

    def update(self, ctx: LocalContext) -> Any:
        """Store this hit's input."""
        return ctx.u["u"]


_EDGE_DOC = """

    Parameters
    ----------
    initial : array_like, default 0.0
        The input before the first hit (Simulink's "initial condition").
    period : float, optional
        Sample period [s]; default inherited (from a discrete source).
    offset : float, default 0.0
        Time of the first hit [s], with a period only.
    shape, name
        Shape of ``u`` and ``y`` (``shape``, that of ``initial`` or the wiring's); the block's name.

    Ports: ``u``, ``y`` of ``shape``; ``y`` 1.0 or 0.0, held between hits, direct feedthrough.
    """


class DetectIncrease(_EdgeDetector):
    __doc__ = "``y[k] = 1.0 if u[k] > u[k-1] else 0.0`` (Simulink's Detect Increase)." + _EDGE_DOC

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        return u > previous


class DetectDecrease(_EdgeDetector):
    __doc__ = "``y[k] = 1.0 if u[k] < u[k-1] else 0.0`` (Simulink's Detect Decrease)." + _EDGE_DOC

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        return u < previous


class DetectChange(_EdgeDetector):
    __doc__ = "``y[k] = 1.0 if u[k] != u[k-1] else 0.0`` (Simulink's Detect Change)." + _EDGE_DOC

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        return u != previous


class DetectRisePositive(_EdgeDetector):
    __doc__ = ("``y[k] = 1.0 if u[k] > 0 and u[k-1] <= 0 else 0.0`` (Simulink's Detect Rise Positive)."
               + _EDGE_DOC)

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        return _truth(xp, u > 0) * _truth(xp, previous <= 0) > 0.5


class DetectFallNegative(_EdgeDetector):
    __doc__ = ("``y[k] = 1.0 if u[k] < 0 and u[k-1] >= 0 else 0.0`` (Simulink's Detect Fall Negative)."
               + _EDGE_DOC)

    def _detect(self, xp: Any, u: Any, previous: Any) -> Any:
        return _truth(xp, u < 0) * _truth(xp, previous >= 0) > 0.5


class CombinatorialLogic(Block):
    """A truth table: ``y = table[i]`` with ``i`` the binary number of the inputs' truth (Simulink's Combinatorial Logic).

    The input is a vector of ``n`` logic values (nonzero is true); row ``i = sum_j 2^(n-1-j) [u[j] != 0]``
    (the first element the most significant bit, Simulink's row order) gives ``y``.

    Parameters
    ----------
    table : array_like, shape (2**n,) or (2**n, m)
        The outputs of the ``2**n`` rows (a column of scalars, or ``m`` outputs per row); a declared parameter.
    name : str, optional
        Block name.

    Ports: ``u`` of ``(n,)``; ``y`` scalar, or ``(m,)``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, table: Any, *, name: str | None = None) -> None:
        super().__init__(name)
        tab = numeric(self, "table", table)
        rows = tab.shape[0] if tab.ndim in (1, 2) else 0
        n = int(round(np.log2(rows))) if rows else 0
        if rows < 2 or 2 ** n != rows:
            raise DeclarationError(f"CombinatorialLogic '{self.name}': table must have 2**n rows (n >= 1 inputs), got "
                                   f"shape {tab.shape}", block=self.name, parameter="table")
        self._n, self._rows, self._two_d = n, rows, tab.ndim == 2
        self.declare_parameter("table", tab, doc="the output of each row")
        self.declare_input("u", (n,))
        self.declare_output("y", tab.shape[1:], self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u, tab = ctx.xp, ctx.u["u"], ctx.p["table"]
        index = 0.0
        for j in range(self._n):
            index = index + 2.0 ** (self._n - 1 - j) * _truth(xp, u[j] != 0)
        row = (lambda i: tab[i, :].T) if self._two_d and xp.symbolic else (lambda i: tab[i])
        y = row(0)
        for i in range(1, self._rows):
            y = xp.where(index > i - 0.5, row(i), y)
        return y
