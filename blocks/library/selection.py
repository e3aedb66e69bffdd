"""Signal selection: Switch (choose one of two inputs by a control signal) and MinMax."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError
from ._common import declare_shaped, scalar, variadic_names

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

__all__ = ["Switch", "MinMax"]

_CRITERIA = (">=", ">", "!=")


class Switch(Block):
    """Pass ``u0`` while the control ``u1`` meets the criterion, else ``u2`` (Simulink's Switch).

    Equation: ``y = u0 if u1 >= threshold else u2`` (or ``u1 > threshold``, ``u1 != 0``).
    Both branches are computed (``xp.where``), so the block is symbolic; its Jacobian is that
    of the selected branch. A non-terminal witness event ``switch`` (guard ``u1 - threshold``)
    lets event-locating solvers stop at the switching instant.

    Parameters
    ----------
    threshold : float, default 0.0
        Threshold on the control input (unit of ``u1``); a declared parameter.
    criterion : {">=", ">", "!="}, default ">="
        Test applied to ``u1`` (``"!="`` compares with 0 and ignores ``threshold``).
    shape, name
        Shape of ``u0``, ``u2`` and ``y``; default: from the wiring; and the block's name.

    Ports: u0, u2 : inputs, ``shape``; u1 : input, control, scalar; y : output, ``shape``; direct feedthrough
    from all inputs. Sample time: inherited.
    """

    def __init__(self, threshold: float = 0.0, criterion: str = ">=", *, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        if criterion not in _CRITERIA:
            raise DeclarationError(f"Switch '{self.name}': criterion must be one of {', '.join(_CRITERIA)}, got "
                                   f"{criterion!r}", block=self.name, parameter="criterion")
        self.criterion = criterion
        self.declare_parameter("threshold", scalar(self, "threshold", threshold), doc="threshold on u1")
        shp = declare_shaped(self, shape, {}, ("u0",))
        self.declare_input("u1", ())
        self.declare_input("u2", shp)
        self.declare_output("y", shp, self.calc_y)
        self.declare_event("switch", self.guard, direction=0)
        if shape is None:
            self.declare_inferred_shape(("u0", "u2", "y"))

    def guard(self, ctx: LocalContext) -> Any:
        """``u1 - threshold`` (``u1`` for ``"!="``)."""
        return ctx.u["u1"] - (0.0 if self.criterion == "!=" else ctx.p["threshold"])

    def calc_y(self, ctx: LocalContext) -> Any:
        u, c = ctx.u, ctx.u["u1"]
        th = ctx.p["threshold"]
        cond = c >= th if self.criterion == ">=" else (c > th if self.criterion == ">" else c != 0)
        if not ctx.xp.symbolic:
            return u["u0"] if cond else u["u2"]
        return ctx.xp.where(cond, u["u0"], u["u2"])


class MinMax(Block):
    """Element-wise minimum or maximum of several inputs, or of the elements of one input.

    With ``n_inputs >= 2``: ``y = min(u0, u1, ...)`` element-wise. With ``n_inputs = 1``:
    ``y = min_i u[i]``, a scalar (Simulink's MinMax with one input). ``max`` likewise. NaN
    propagates (numpy's ``minimum``; CasADi's ``fmin`` in the compiled code).

    Parameters
    ----------
    function : {"min", "max"}, default "min"
        Which extreme.
    n_inputs : int, default 2
        Number of inputs.
    shape, name
        Shape of every input (and of ``y`` when ``n_inputs >= 2``); default: from the wiring; and the block's name.

    Ports: u0, u1, ... : inputs, ``shape`` (``u`` when there is one); y : output, ``shape`` (a scalar for one
    input); direct feedthrough. Sample time: inherited.
    """

    def __init__(self, function: str = "min", n_inputs: int = 2, *, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        if function not in ("min", "max"):
            raise DeclarationError(f"MinMax '{self.name}': function must be 'min' or 'max', got {function!r}",
                                   block=self.name, parameter="function")
        if not isinstance(n_inputs, (int, np.integer)) or isinstance(n_inputs, bool) or n_inputs < 1:
            raise DeclarationError(f"MinMax '{self.name}': n_inputs must be an int >= 1, got {n_inputs!r}",
                                   block=self.name, parameter="n_inputs")
        self.function = function
        self._names = variadic_names("u", int(n_inputs))
        shp = declare_shaped(self, shape, {}, self._names)
        self.declare_output("y", shp if n_inputs > 1 else (), self.calc_y)
        if shape is None:
            self.declare_inferred_shape(self._names + ([] if n_inputs == 1 else ["y"]))

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u = ctx.xp, ctx.u
        if len(self._names) == 1:
            v = u["u"]
            if xp.symbolic:
                return ca.mmin(v) if self.function == "min" else ca.mmax(v)
            return np.min(v) if self.function == "min" else np.max(v)
        op = xp.minimum if self.function == "min" else xp.maximum
        y = u[self._names[0]]
        for n in self._names[1:]:
            y = op(y, u[n])
        return y
