"""Tables and recorded data: LookupTable1D, LookupTable2D, FromData (arrays or a CSV file).

Breakpoints (and a data set's times) are structural, fixed at construction; table values
are declared parameters (swept like any other). All three are symbolic: on CasADi the
piecewise functions are sums over segments (see :mod:`blocks.library._interp`), so a
table of ``n`` breakpoints costs O(n) operations in fused and exported code.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError, ParameterError
from . import _interp
from ._common import block_shape, declare_shaped, lift, numeric

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

__all__ = ["LookupTable1D", "LookupTable2D", "FromData"]


def _breakpoints(block: Block, name: str, x: Any, minimum: int = 2) -> np.ndarray:
    arr = numeric(block, name, x)
    if arr.ndim != 1 or arr.size < minimum:
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be a 1-D array of at least "
                             f"{minimum} values, got shape {arr.shape}", block=block.name, parameter=name)
    if np.any(np.diff(arr) <= 0):
        k = int(np.argmax(np.diff(arr) <= 0))
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be strictly increasing, but "
                             f"{name}[{k}] = {arr[k]} >= {name}[{k + 1}] = {arr[k + 1]}",
                             block=block.name, parameter=name)
    return arr


def _choice(block: Block, what: str, value: Any, allowed: Sequence[str]) -> str:
    if value not in allowed:
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be one of "
                               f"{', '.join(repr(a) for a in allowed)}, got {value!r}", block=block.name,
                               parameter=what)
    return value


class LookupTable1D(Block):
    """``y = f(u)`` interpolated in a table of breakpoints ``x`` and values ``y`` (element-wise in ``u``).

    Methods: ``"linear"`` (piecewise linear), ``"nearest"`` (the value of the nearest
    breakpoint; a tie goes to the lower one), ``"cubic"`` (the not-a-knot cubic spline,
    scipy's ``interp1d(kind="cubic")``). Outside ``[x[0], x[-1]]``: ``"clip"`` holds the
    end values, ``"extrapolate"`` extends the end segments (``nearest`` always holds).

    Parameters
    ----------
    x : array_like, (n,)
        Breakpoints (unit of ``u``), strictly increasing; n >= 2 (>= 4 for cubic is advised).
    y : array_like, (n,)
        Table values (unit of ``y``); declared as parameter ``y``.
    method : {"linear", "nearest", "cubic"}, default "linear"
    extrapolation : {"clip", "extrapolate"}, default "clip"
        Outside ``[x[0], x[-1]]``: hold the end values (``"clip"``, the default here: a table's data is
        not trusted beyond its range) or extend the end segments (``"extrapolate"``, Simulink's default
        for its 1-D Lookup Table, "Linear" extrapolation). Give ``extrapolation="extrapolate"`` to get
        Simulink's behaviour.
    shape, name
        Shape of ``u`` and ``y`` (the table is applied to each element); default: from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, x: Any, y: Any, method: str = "linear", extrapolation: str = "clip", *,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        self.x = _breakpoints(self, "x", x)
        vals = numeric(self, "y", y)
        if vals.shape != self.x.shape:
            raise ParameterError(f"LookupTable1D '{self.name}': y must have one value per breakpoint, shape "
                                 f"{self.x.shape}, got {vals.shape}", block=self.name, parameter="y")
        self.method = _choice(self, "method", method, ("linear", "nearest", "cubic"))
        self.extrapolation = _choice(self, "extrapolation", extrapolation, ("clip", "extrapolate"))
        self._basis = _interp.cubic_basis(self.x) if method == "cubic" else None
        self.declare_parameter("y", vals, doc="table values")
        self.declare_output("y", declare_shaped(self, shape, {}), self.calc_y)
        if shape is None:
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, u, tab = ctx.xp, ctx.u["u"], ctx.p["y"]
        clip = self.extrapolation == "clip"
        if self.method == "linear":
            out = _interp.linear(xp, self.x, tab, u, clip)
        elif self.method == "nearest":
            out = _interp.nearest(xp, self.x, tab, u)
        else:
            out = _interp.cubic(xp, self.x, self._basis, tab, u, clip)
        return out if xp.symbolic or np.ndim(out) else float(out)


class LookupTable2D(Block):
    """``y = f(u0, u1)`` interpolated on a rectangular grid (bilinear or nearest), element-wise.

    Equal to scipy's ``RegularGridInterpolator((x0, x1), table, method)``, with
    ``bounds_error=False, fill_value=None`` for ``"extrapolate"`` and the inputs clipped to
    the grid for ``"clip"``.

    Parameters
    ----------
    x0 : array_like, (n0,)
        Breakpoints of ``u0``, strictly increasing.
    x1 : array_like, (n1,)
        Breakpoints of ``u1``, strictly increasing.
    table : array_like, (n0, n1)
        Values ``table[i, j] = f(x0[i], x1[j])``; declared as parameter ``table``.
    method : {"linear", "nearest"}, default "linear"
    extrapolation : {"clip", "extrapolate"}, default "clip"
        Outside the grid: hold the edge values (the default here) or extend the edge cells linearly
        (Simulink's default for its 2-D Lookup Table).
    shape, name
        Shape of ``u0``, ``u1`` and ``y``; default: from the wiring; and the block's name.

    Ports: u0, u1 : inputs, ``shape``; y : output, ``shape``; direct feedthrough. Sample time: inherited.
    """

    def __init__(self, x0: Any, x1: Any, table: Any, method: str = "linear", extrapolation: str = "clip", *,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        self.x0 = _breakpoints(self, "x0", x0)
        self.x1 = _breakpoints(self, "x1", x1)
        tab = numeric(self, "table", table)
        if tab.shape != (self.x0.size, self.x1.size):
            raise ParameterError(f"LookupTable2D '{self.name}': table must have shape (len(x0), len(x1)) = "
                                 f"{(self.x0.size, self.x1.size)}, got {tab.shape}", block=self.name,
                                 parameter="table")
        self.method = _choice(self, "method", method, ("linear", "nearest"))
        self.extrapolation = _choice(self, "extrapolation", extrapolation, ("clip", "extrapolate"))
        self.declare_parameter("table", tab, doc="table values, (len(x0), len(x1))")
        self.declare_output("y", declare_shaped(self, shape, {}, ("u0", "u1")), self.calc_y)
        if shape is None:
            self.declare_inferred_shape()

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, T = ctx.xp, ctx.p["table"]
        a, b = ctx.u["u0"], ctx.u["u1"]
        clip = self.extrapolation == "clip"
        if not xp.symbolic:
            if self.method == "nearest":
                i = np.searchsorted(0.5 * (self.x0[1:] + self.x0[:-1]), np.asarray(a, dtype=float), side="left")
                j = np.searchsorted(0.5 * (self.x1[1:] + self.x1[:-1]), np.asarray(b, dtype=float), side="left")
                out = np.asarray(T)[i, j]
            else:
                i, f = _interp.locate(self.x0, a, clip)
                j, g = _interp.locate(self.x1, b, clip)
                T = np.asarray(T)
                out = ((1 - f) * (1 - g) * T[i, j] + f * (1 - g) * T[i + 1, j] + (1 - f) * g * T[i, j + 1]
                       + f * g * T[i + 1, j + 1])
            return out if np.ndim(out) else float(out)
        cols = []
        for j in range(self.x1.size):
            column = [T[i, j] for i in range(self.x0.size)]
            cols.append(_interp.nearest(xp, self.x0, column, a) if self.method == "nearest"
                        else _interp.linear(xp, self.x0, column, a, clip))
        if self.method == "nearest":
            return _interp.nearest(xp, self.x1, cols, b)
        return _interp.linear(xp, self.x1, cols, b, clip)


class FromData(Block):
    """A signal played back from samples: ``y(t)`` from times ``t`` and values ``values``.

    ``method="linear"`` interpolates linearly between samples; ``"hold"`` holds each
    sample until the next (right-continuous: ``values[i]`` on ``t[i] <= t < t[i+1]``).
    Before ``t[0]`` the first value is held; after ``t[-1]`` the last one (``after="hold"``)
    or, for linear, the last segment is extended (``after="extrapolate"``).

    At its switches: the sample times are known switch times
    (:meth:`~blocks.Block.declare_switch_times`), so every solver lands on each of them
    (fixed-step and adaptive alike) and every stage of a step uses the segment of the step's
    start (held value, or that segment's line): an integrator of the output is exact with a
    fixed step, at the tolerance with an adaptive one.

    Parameters
    ----------
    t : array_like, (n,)
        Sample times [s], strictly increasing.
    values : array_like, (n,) or (n, m)
        Samples (the output shape is ``values.shape[1:]``).
    method : {"linear", "hold"}, default "linear"
    after : {"hold", "extrapolate"}, default "hold"
    name : str, optional
        Block name.

    Ports: y : output, ``values.shape[1:]``; no inputs. Sample time: continuous (a function of time).

    See Also
    --------
    FromData.from_csv : the same from the columns of a CSV file.
    """

    def __init__(self, t: Any, values: Any, method: str = "linear", after: str = "hold", *,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.t = _breakpoints(self, "t", t, minimum=1 if method == "hold" else 2)
        vals = numeric(self, "values", values)
        if vals.ndim not in (1, 2) or vals.shape[0] != self.t.size:
            raise ParameterError(f"FromData '{self.name}': values must have shape (len(t),) or (len(t), m) = "
                                 f"({self.t.size}, ...), got {vals.shape}", block=self.name, parameter="values")
        self.method = _choice(self, "method", method, ("linear", "hold"))
        self.after = _choice(self, "after", after, ("hold", "extrapolate"))
        if method == "hold" and after == "extrapolate":
            raise DeclarationError(f"FromData '{self.name}': after='extrapolate' needs method='linear'",
                                   block=self.name, parameter="after")
        self.values = vals
        self._rows = [ca.DM(v) if vals.ndim == 2 else float(v) for v in vals] if ca is not None else None
        self.declare_output("y", block_shape(self, vals.shape[1:]), self.calc_y, feedthrough=())
        self.declare_switch_times(self.next_switch)

    def next_switch(self, ctx: LocalContext) -> float:
        """The first sample time strictly after ``ctx.t`` [s] (``inf`` after the last)."""
        i = int(np.searchsorted(self.t, float(ctx.t), side="right"))
        return float(self.t[i]) if i < self.t.size else np.inf

    @classmethod
    def from_csv(cls, path: str | Path, columns: Sequence[str] | None = None, time_column: str = "t",
                 method: str = "linear", after: str = "hold", *, name: str | None = None) -> "FromData":
        """A :class:`FromData` from a CSV file with a header row.

        Parameters
        ----------
        path : str or Path
            The file; comma-separated, first row the column names.
        columns : sequence of str, optional
            Value columns (one gives a scalar output, several a vector in this order);
            default every column but the time column.
        time_column : str, default "t"
            Name of the time column [s].
        method, after : str
            As for :class:`FromData`.
        name : str, optional
            Block name.

        Raises
        ------
        ParameterError
            if the file is missing or unreadable, a column is unknown, or a value is not a number;
            the message names the file.
        """
        path = Path(path)
        who = f"FromData.from_csv({str(path)!r})"
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise ParameterError(f"{who}: cannot read the file: {exc.strerror}", block=name,
                                 parameter="path") from None
        if len(rows) < 2:
            raise ParameterError(f"{who}: needs a header row and at least one data row", block=name, parameter="path")
        header = [h.strip() for h in rows[0]]
        if time_column not in header:
            from ..errors import suggest
            raise ParameterError(f"{who}: no time column {time_column!r}" + suggest(time_column, header)
                                 + f" (columns: {', '.join(header)})", block=name, parameter="time_column")
        cols = [h for h in header if h != time_column] if columns is None else list(columns)
        for c in cols:
            if c not in header:
                from ..errors import suggest
                raise ParameterError(f"{who}: no column {c!r}" + suggest(c, header)
                                     + f" (columns: {', '.join(header)})", block=name, parameter="columns")
        try:
            data = np.array([[float(r[header.index(c)]) for c in [time_column] + cols] for r in rows[1:] if r],
                            dtype=float)
        except (ValueError, IndexError) as exc:
            raise ParameterError(f"{who}: a value is not a number ({exc})", block=name, parameter="path") from None
        values = data[:, 1] if len(cols) == 1 else data[:, 1:]
        return cls(data[:, 0], values, method, after, name=name)

    def calc_y(self, ctx: LocalContext) -> Any:
        xp, t = ctx.xp, ctx.t
        if not xp.symbolic:
            tm, x = ctx.t_mode, self.t  # the segment is the one of the step's start
            if self.method == "hold":
                return _interp.hold(xp, x, self.values, tm)
            if tm < x[0] or (tm >= x[-1] and self.after == "hold"):
                out = self.values[0] if tm < x[0] else self.values[-1]
            else:
                i = min(int(np.searchsorted(x, tm, side="right")) - 1, x.size - 2)
                out = self.values[i] + (self.values[i + 1] - self.values[i]) * ((t - x[i]) / (x[i + 1] - x[i]))
            return out if np.ndim(out) else float(out)
        rows = self._rows
        if self.method == "hold":
            return lift(xp, _interp.hold(xp, self.t, rows, ctx.t_mode))
        if self.after == "extrapolate":
            t = xp.maximum(t, float(self.t[0]))
        return _interp.linear(xp, self.t, rows, t, clip=self.after == "hold")
