"""The table of explicit Runge-Kutta schemes (blocks.schemes) and the step every path derives from it.

Truths: the order conditions of a Butcher tableau, in exact rational arithmetic; the closed form
``x(t) = exp(sin t)`` of ``dx/dt = cos(t) x`` (time-varying: the stage times ``c`` count), against
which each fixed-step scheme must reach its order (log-log slope of the error at t = 1 within 0.2)
on the interpreted driver, the fused flat CasADi step, the fused C step written around a call node
(blocks.compiled.stages) and inside an FMU run by FMPy.
"""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

import blocks
from blocks import schemes as S
from blocks.block import Block
from blocks.errors import SolverConfigError

_T = ca.SX.sym("t")
_X = ca.SX.sym("x")
# a function that is never inlined: the fused step becomes the C of blocks.compiled.stages
_GROWTH = ca.Function("growth", [_T, _X], [ca.cos(_T) * _X], {"never_inline": True})


class Growth(Block):
    """``dx/dt = cos(t) x``, ``x(0) = 1``; with ``called``, symbolically through a call node."""

    def __init__(self, called: bool = False, name: str | None = None):
        super().__init__(name)
        self.called = called
        self.declare_state((1,), [1.0])
        self.declare_output("y", (1,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        if c.xp.symbolic:
            return _GROWTH(c.t, c.x) if self.called else ca.cos(c.t) * c.x
        return np.cos(c.t) * c.x


def growth(called: bool = False) -> blocks.Diagram:
    b = blocks.DiagramBuilder("growth")
    b.add(Growth(called, name="g"))
    b.export_output("g.y", "y")
    return b.build()


STEPS = (0.05, 0.025, 0.0125)
NEW = ("heun", "ralston3", "rk38")


def slope(errors) -> float:
    return float(np.polyfit(np.log(STEPS), np.log(errors), 1)[0])


def _trees(order):
    """The order conditions up to ``order`` as functions of (A, b, c): sum b_i Phi_i = 1 / gamma."""
    def dot(u, v):
        return sum((x * y for x, y in zip(u, v)), Fraction(0))

    def conds(A, b, c):
        n = len(b)
        Ac = [dot(A[i], c) for i in range(n)]
        Ac2 = [dot(A[i], [x * x for x in c]) for i in range(n)]
        AAc = [dot(A[i], Ac) for i in range(n)]
        out = [(1, dot(b, [1] * n), Fraction(1)),
               (2, dot(b, c), Fraction(1, 2)),
               (3, dot(b, [x * x for x in c]), Fraction(1, 3)), (3, dot(b, Ac), Fraction(1, 6)),
               (4, dot(b, [x ** 3 for x in c]), Fraction(1, 4)),
               (4, dot(b, [x * y for x, y in zip(c, Ac)]), Fraction(1, 8)),
               (4, dot(b, Ac2), Fraction(1, 12)), (4, dot(b, AAc), Fraction(1, 24))]
        return [(q, lhs, rhs) for q, lhs, rhs in out if q <= order]
    return conds


def _square(s):
    n = s.stages
    return [list(r) + [Fraction(0)] * (n - len(r)) for r in s.a]


@pytest.mark.parametrize("name", list(S.SCHEMES))
def test_each_tableau_meets_the_order_conditions_of_its_order_and_no_more(name):
    s = S.SCHEMES[name]
    A, c = _square(s), list(s.c)
    q = min(s.order, 4)
    assert all(lhs == rhs for _, lhs, rhs in _trees(q)(A, list(s.b), c)), name
    if s.order < 4:  # its order exactly: some condition of the next order fails
        assert any(lhs != rhs for k, lhs, rhs in _trees(s.order + 1)(A, list(s.b), c) if k == s.order + 1)
    if s.error_controlled:
        assert all(lhs == rhs for _, lhs, rhs in _trees(s.order_low)(A, list(s.b_low), c))
        assert s.fsal


def test_the_common_denominator_form_is_the_tableau():
    for s in S.SCHEMES.values():
        for row, comb in zip(s.a[1:], s.rows):
            assert [Fraction(n, comb.den) for _, n in comb.terms] == [f for f in row if f != 0]
        w = s.weights
        assert sum(Fraction(n, w.den) for _, n in w.terms) == 1


def test_names_mean_one_thing_on_every_path(tmp_path):
    assert set(S.FIXED_STEP) >= {"euler", "heun", "ralston3", "rk4", "rk38"} and S.ERROR_CONTROLLED == ("dopri5",)
    with pytest.raises(SolverConfigError, match="error-controlled method inside exported FMUs.*'rk45'"):
        blocks.simulate(growth(), 0.1, solver="dopri5")
    with pytest.raises(SolverConfigError, match="unknown solver 'rk38x'.*'rk38'"):
        blocks.simulate(growth(), 0.1, solver="rk38x")
    with pytest.raises(SolverConfigError, match="fused=True needs a fixed-step solver.*heun"):
        blocks.simulate(growth(), 0.1, solver="rk45", fused=True)


def _interpreted(name, h):
    return blocks.simulate(growth(), 1.0, solver=name, dt=h)["g.y"][-1, 0]


def _fused(name, h, called=False):
    res = blocks.simulate(growth(called), 1.0, solver=name, dt=h, fused=True)
    return res["g.y"][-1, 0]


@pytest.mark.parametrize("name", NEW + ("euler", "rk4"))
def test_each_fixed_step_scheme_reaches_its_order_interpreted(name):
    truth = math.exp(math.sin(1.0))
    errors = [abs(_interpreted(name, h) - truth) for h in STEPS]
    print(f"{name}: interpreted errors {errors}, slope {slope(errors):.3f}")
    assert abs(slope(errors) - S.SCHEMES[name].order) < 0.2


@pytest.mark.parametrize("called", [False, True], ids=["flat_casadi_step", "c_stages"])
@pytest.mark.parametrize("name", NEW)
def test_each_new_scheme_reaches_its_order_fused(name, called):
    truth = math.exp(math.sin(1.0))
    errors = [abs(_fused(name, h, called) - truth) for h in STEPS]
    print(f"{name} fused ({'C stages' if called else 'flat'}): errors {errors}, slope {slope(errors):.3f}")
    assert abs(slope(errors) - S.SCHEMES[name].order) < 0.2
    # the compiled step is the interpreted step: the same tableau, to rounding
    assert abs(_fused(name, 0.025, called) - _interpreted(name, 0.025)) < 1e-13


@pytest.mark.parametrize("name", NEW)
def test_each_new_scheme_reaches_its_order_inside_an_fmu_run_by_fmpy(name, tmp_path):
    fmu = pytest.importorskip("fmu")
    from fmpy import simulate_fmu
    path = fmu.export_fmu(growth(), tmp_path / f"growth_{name}.fmu", method=name, step=0.1)
    truth = math.exp(math.sin(1.0))
    errors = []
    for h in STEPS:
        res = simulate_fmu(str(path), stop_time=1.0, output_interval=0.5, output=["y[0]"],
                           start_values={"fixedInternalStepSize": h})
        assert res["time"][-1] == pytest.approx(1.0)
        errors.append(abs(float(res["y[0]"][-1]) - truth))
    print(f"{name} FMU: errors {errors}, slope {slope(errors):.3f}")
    assert abs(slope(errors) - S.SCHEMES[name].order) < 0.2
    # the FMU's generated step is the engine's: same scheme, same error to rounding
    assert abs(errors[1] - abs(_interpreted(name, 0.025) - truth)) < 1e-13
