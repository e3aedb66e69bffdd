"""What one integration step is: the table of explicit Runge-Kutta schemes every path integrates with.

Each scheme is a Butcher tableau (``c``, ``a``, ``b``, and for an error-controlled scheme the
weights ``b_low`` of its embedded lower-order solution), kept as exact fractions, with its order.
Every path derives its step from this one table:

* the interpreted fixed-step driver (:mod:`blocks.sim.fixed_step`) combines its stage
  derivatives with the tableau's weights;
* the CasADi step of the fused and batch paths (:func:`blocks.symbolic.step.step_function`) is
  built from it as an expression;
* the C of the structured fused step (:mod:`blocks.compiled.stages`) and the ``doStep`` of an
  exported FMU (``fmu/c/step.c``, through ``model_step.h``) are written by :func:`c_step_lines`
  from it; an FMU's error-controlled method reads the tableau's coefficients as C arrays
  (:func:`c_tableau_lines`).

One arithmetic form is shared by every path, so a path's results do not depend on how a
coefficient was written: a stage point is ``x + (h / d) * (n_1 k_1 + n_2 k_2 + ...)`` with the
row's common denominator ``d`` and integer numerators ``n_j`` (``h / d`` is ``h`` when ``d = 1``,
``n_j k_j`` is ``k_j`` when ``n_j = 1``, zero entries are left out, the sum runs left to right),
and the new state is the same form of ``b`` (:attr:`ExplicitRK.rows`, :attr:`ExplicitRK.weights`).
The interpreted driver, whose weights multiply numpy rows, uses ``h * b_j`` with ``b_j`` reduced
(``h / 6``, ``h / 3`` for RK4).

A new fixed-step method is one :func:`_add` entry here: ``solver=`` of :func:`blocks.simulate`,
:func:`blocks.batch_simulate` and ``method=`` of :func:`fmu.export_fmu` take every fixed-step
name of the table. The error-controlled ``"dopri5"`` is offered by ``fmu.export_fmu`` only: the
engine's adaptive solvers are scipy's (``"rk45"`` is scipy's RK45 and nothing else).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Sequence

__all__ = ["ExplicitRK", "Combination", "SCHEMES", "FIXED_STEP", "ERROR_CONTROLLED", "scheme",
           "c_step_lines", "c_tableau_lines"]


@dataclass(frozen=True)
class Combination:
    """``(h / den) * (num_1 k_{j_1} + num_2 k_{j_2} + ...)``: a row of the tableau in common-denominator form.

    Attributes
    ----------
    den : int
        The row's common denominator (>= 1).
    terms : tuple of (int, int)
        ``(j, num)`` for every nonzero entry, ``j`` the stage index (0-based), in increasing ``j``.
    """

    den: int
    terms: tuple[tuple[int, int], ...]

    @classmethod
    def of(cls, row: Sequence[Fraction]) -> "Combination":
        den = math.lcm(*(f.denominator for f in row)) if row else 1
        return cls(den, tuple((j, int(f * den)) for j, f in enumerate(row) if f != 0))


@dataclass(frozen=True)
class ExplicitRK:
    """An explicit Runge-Kutta scheme: its Butcher tableau and order.

    Attributes
    ----------
    name : str
        The name the solver options take (``solver="rk4"``, ``method="rk4"``).
    title : str
        What it is, for messages and documentation.
    order : int
        Order of the solution it advances (global error O(h^order)).
    c : tuple of Fraction
        Stage times as fractions of the step, ``c[0] = 0``.
    a : tuple of tuple of Fraction
        Row ``i`` (``i`` entries) gives stage ``i``'s point from the stages before it.
    b : tuple of Fraction
        Weights of the advancing solution.
    b_low : tuple of Fraction or None
        Weights of the embedded solution of order ``order_low`` (error-controlled schemes only).
    order_low : int or None
        Order of the embedded solution.
    """

    name: str
    title: str
    order: int
    c: tuple[Fraction, ...]
    a: tuple[tuple[Fraction, ...], ...]
    b: tuple[Fraction, ...]
    b_low: tuple[Fraction, ...] | None = None
    order_low: int | None = None

    @property
    def stages(self) -> int:
        """Number of stages (derivative evaluations per step, the first one included)."""
        return len(self.b)

    @property
    def error_controlled(self) -> bool:
        """Whether the scheme carries an embedded error estimate (and is offered with step control only)."""
        return self.b_low is not None

    @property
    def fsal(self) -> bool:
        """First same as last: the last stage point is the advancing solution (its stage is the next step's first)."""
        return self.c[-1] == 1 and tuple(self.a[-1]) + (Fraction(0),) == tuple(self.b)

    @property
    def rows(self) -> tuple[Combination, ...]:
        """Stage points 1 .. stages-1 in common-denominator form (stage 0 is the step's start)."""
        return tuple(Combination.of(r) for r in self.a[1:])

    @property
    def weights(self) -> Combination:
        """The new state's combination of the stages, in common-denominator form."""
        return Combination.of(self.b)

    @property
    def error_weights(self) -> tuple[Fraction, ...]:
        """``b - b_low``: the weights of the error estimate (error-controlled schemes only)."""
        if self.b_low is None:
            raise ValueError(f"scheme '{self.name}' has no embedded error estimate")
        return tuple(x - y for x, y in zip(self.b, self.b_low))


def _frac(v: str | int) -> Fraction:
    return Fraction(v)


def _check(s: ExplicitRK) -> None:
    """The tableau is explicit and consistent (a row sums to its ``c``, the weights to 1)."""
    n = s.stages
    assert len(s.c) == n and len(s.a) == n and s.c[0] == 0, s.name
    for i, row in enumerate(s.a):
        assert len(row) == i and sum(row, Fraction(0)) == s.c[i], (s.name, i)
    assert sum(s.b, Fraction(0)) == 1, s.name
    if s.b_low is not None:
        assert len(s.b_low) == n and sum(s.b_low, Fraction(0)) == 1 and s.order_low is not None, s.name


SCHEMES: dict[str, ExplicitRK] = {}


def _add(name: str, title: str, order: int, c: Sequence, a: Sequence[Sequence], b: Sequence,
         b_low: Sequence | None = None, order_low: int | None = None) -> None:
    s = ExplicitRK(name, title, order, tuple(map(_frac, c)), tuple(tuple(map(_frac, r)) for r in a),
                   tuple(map(_frac, b)), None if b_low is None else tuple(map(_frac, b_low)), order_low)
    _check(s)
    SCHEMES[name] = s


# -- the table --------------------------------------------------------------------------------------------
_add("euler", "forward Euler", 1, c=[0], a=[[]], b=[1])
_add("heun", "Heun's method (explicit trapezoidal rule)", 2, c=[0, 1], a=[[], [1]], b=["1/2", "1/2"])
_add("ralston3", "Ralston's third-order method", 3, c=[0, "1/2", "3/4"],
     a=[[], ["1/2"], [0, "3/4"]], b=["2/9", "1/3", "4/9"])
_add("rk4", "classical Runge-Kutta (RK4)", 4, c=[0, "1/2", "1/2", 1],
     a=[[], ["1/2"], [0, "1/2"], [0, 0, 1]], b=["1/6", "1/3", "1/3", "1/6"])
_add("rk38", "Kutta's 3/8-rule fourth-order method", 4, c=[0, "1/3", "2/3", 1],
     a=[[], ["1/3"], ["-1/3", 1], [1, -1, 1]], b=["1/8", "3/8", "3/8", "1/8"])
_add("dopri5", "Dormand-Prince 5(4) with error control", 5, c=[0, "1/5", "3/10", "4/5", "8/9", 1, 1],
     a=[[], ["1/5"], ["3/40", "9/40"], ["44/45", "-56/15", "32/9"],
        ["19372/6561", "-25360/2187", "64448/6561", "-212/729"],
        ["9017/3168", "-355/33", "46732/5247", "49/176", "-5103/18656"],
        ["35/384", 0, "500/1113", "125/192", "-2187/6784", "11/84"]],
     b=["35/384", 0, "500/1113", "125/192", "-2187/6784", "11/84", 0],
     b_low=["5179/57600", 0, "7571/16695", "393/640", "-92097/339200", "187/2100", "1/40"], order_low=4)

#: Names of the fixed-step schemes (every path offers them), and of the error-controlled ones (FMUs only).
FIXED_STEP: tuple[str, ...] = tuple(n for n, s in SCHEMES.items() if not s.error_controlled)
ERROR_CONTROLLED: tuple[str, ...] = tuple(n for n, s in SCHEMES.items() if s.error_controlled)


def scheme(name: str) -> ExplicitRK:
    """The scheme of ``name`` (callers check the name first and raise their own typed error)."""
    return SCHEMES[name]


# -- C ----------------------------------------------------------------------------------------------------
def _c_num(v: int | Fraction) -> str:
    return repr(float(v))


def _c_scaled(h: str, f: Fraction) -> str:
    """``h * f`` in C as ``(h * num) / den`` with the trivial factors left out (``h / 2.``, ``h``)."""
    if f == 0:
        return "0."
    num = h if f.numerator == 1 else f"{h} * {_c_num(f.numerator)}"
    return num if f.denominator == 1 else f"{num} / {_c_num(f.denominator)}"


def _c_sum(comb: Combination, k: Callable[[int], str]) -> str:
    """The sum of a combination's terms at element ``i`` (C's ``+`` runs left to right, as the form)."""
    return " + ".join(f"{k(j)}[i]" if n == 1 else f"{_c_num(n)} * {k(j)}[i]" for j, n in comb.terms)


def _c_point(x: str, hd: str, comb: Combination, k: Callable[[int], str]) -> str:
    """``x + (h / d) * (sum)`` at element ``i``; a sum of one bare stage needs no parentheses."""
    bare = len(comb.terms) == 1 and comb.terms[0][1] == 1
    return f"{x}[i] + {hd} * {_c_sum(comb, k)}" if bare else f"{x}[i] + {hd} * ({_c_sum(comb, k)})"


def c_step_lines(s: ExplicitRK, *, n: str, x: str, xn: str, xs: str, k: Callable[[int], str],
                 stage: Callable[[int, str, str, str], list[str]], t: str = "t", h: str = "h",
                 real: str = "double", indent: str = "  ", loop: str | None = None) -> list[str]:
    """C statements of one step of fixed-step scheme ``s`` from ``(t, x)`` into ``xn``.

    The stage derivatives go to ``k(0) .. k(stages-1)``; ``k(0)`` must be computed first by the
    caller (it is the derivative at the step's start, whose evaluation also gives the signals).
    The statements declare ``i`` and the step's scaled coefficients; they assume no FMA
    contraction (``-ffp-contract=off``, or a target without FMA) for the operation order to be
    the one of :class:`Combination`.

    Parameters
    ----------
    s : ExplicitRK
        The scheme.
    n : str
        C expression of the state size.
    x, xn, xs : str
        C arrays of the state at the step's start, the new state and a stage point buffer.
    k : callable
        ``k(j)`` -> the C array of stage ``j``'s derivative.
    stage : callable
        ``stage(j, t_expr, point, out)`` -> C statements evaluating the derivative at time
        ``t_expr`` and state ``point`` into ``out`` (and returning on failure).
    t, h : str
        C names of the step's start time and size.
    loop : str, optional
        The C loop header over the entries combined (default ``for (i = 0; i < n; ++i)``); a caller
        that knows some entries' derivatives are zero may loop over the others and copy those.
    """
    head = loop if loop is not None else f"for (i = 0; i < {n}; ++i)"
    lines = [f"{indent}{{", f"{indent}  long long i;"]
    ind = indent + "  "
    for j, comb in enumerate(s.rows, start=1):
        hd = _c_scaled(h, Fraction(1, comb.den))
        lines.append(f"{ind}const {real} h_{j} = {hd}, t_{j} = {t} + {_c_scaled(h, s.c[j])};"
                     if s.c[j] else f"{ind}const {real} h_{j} = {hd}, t_{j} = {t};")
        lines.append(f"{ind}{head} {xs}[i] = {_c_point(x, f'h_{j}', comb, k)};")
        lines += [ind + ln for ln in stage(j, f"t_{j}", xs, k(j))]
    w = s.weights
    lines.append(f"{ind}const {real} h_b = {_c_scaled(h, Fraction(1, w.den))};")
    lines.append(f"{ind}{head} {xn}[i] = {_c_point(x, 'h_b', w, k)};")
    lines.append(f"{indent}}}")
    return lines


def c_tableau_lines(s: ExplicitRK, prefix: str = "BFNN_RK") -> list[str]:
    """C definitions of an error-controlled scheme's tableau: ``{prefix}_C``, ``_A``, ``_E`` and sizes.

    ``_A`` is the full lower-triangular matrix (zeros included), ``_E`` the error weights
    ``b - b_low``, ``{prefix}_EXP`` the step controller's exponent ``-1 / (order_low + 1)``.
    """
    n = s.stages
    rows = ", ".join("{" + ", ".join(_c_num(v) for v in (list(r) + [Fraction(0)] * (n - 1 - len(r)))) + "}"
                     for r in s.a)
    return [f"/* {s.title} ('{s.name}'), from blocks/schemes.py */",
            f"#define {prefix}_STAGES {n}",
            f"#define {prefix}_FSAL {int(s.fsal)}",
            f"#define {prefix}_EXP ({_c_num(Fraction(-1, s.order_low + 1))})",
            f"static const double {prefix}_C[{n}] = {{{', '.join(_c_num(v) for v in s.c)}}};",
            f"static const double {prefix}_A[{n}][{max(n - 1, 1)}] = {{{rows}}};",
            f"static const double {prefix}_E[{n}] = {{{', '.join(_c_num(v) for v in s.error_weights)}}};"]
