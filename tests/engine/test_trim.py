"""blocks.trim against analytic operating points: pendulum, two-link arm, tank, and a point that does not exist."""

from __future__ import annotations

import math

import numpy as np
import pytest

import blocks
from blocks import Block
from blocks import library as L
from blocks.backend import NUMPY
from blocks.errors import OperatingPointError, UnknownNameError
from tests.engine._blocks import Pendulum

G_L, DAMP = 9.81, 0.2   # the test pendulum: g / l and damping


def _pendulum(symbolic=True):
    class NumericPendulum(Pendulum):
        pass

    NumericPendulum.symbolic = symbolic
    b = blocks.DiagramBuilder()
    b.add(NumericPendulum(name="pend"))
    b.export_input("pend.u", name="tau")
    b.export_output("pend.y", name="y")
    return b.build()


def test_pendulum_upright_and_its_linearization():
    d = _pendulum()
    op = blocks.trim(d, x0={"pend": [2.8, 0.3]}, u0={"tau": 0.0})
    np.testing.assert_allclose(op.states["pend"], [math.pi, 0.0], rtol=0, atol=1e-12)
    assert op.method == "newton" and op.residual < 1e-12
    np.testing.assert_allclose(op.outputs["y"], [math.pi, 0.0], atol=1e-12)
    lin = blocks.linearize(d, op)                   # upright: A = [[0, 1], [g/l, -b]]
    np.testing.assert_allclose(lin.A, [[0.0, 1.0], [G_L, -DAMP]], rtol=0, atol=1e-12)
    assert max(np.linalg.eigvals(lin.A).real) == pytest.approx((-DAMP + math.sqrt(DAMP ** 2 + 4 * G_L)) / 2)


def test_pendulum_held_at_an_angle_by_a_free_torque_and_simulated_from_there():
    d = _pendulum()
    op = blocks.trim(d, x0={"pend": [2.5, 0.0]}, fixed=["pend"], free=["tau"])
    assert float(op.inputs["tau"][0]) == pytest.approx(G_L * math.sin(2.5), abs=1e-12)
    res = blocks.simulate(d, 1.0, context=op, solver="rk45", rtol=1e-10, atol=1e-12)
    assert np.abs(res["pend.y"][-1] - [2.5, 0.0]).max() < 1e-8      # it stays there


def test_two_link_arm_holds_a_posture_with_the_gravity_torques():
    from bfnn_blocks import TwoLinkArm, arm_model
    b = blocks.DiagramBuilder()
    b.add(TwoLinkArm(input="joint", name="arm"))
    b.export_input("arm.tau_q", name="tau")
    d = b.build()
    q = np.array([0.7, -1.1])
    op = blocks.trim(d, x0={"arm": [*q, 0.0, 0.0]}, fixed=["arm"], free=["tau"])
    p = arm_model.TABLE_I
    G = arm_model.gravity_vector(NUMPY, q, p)
    # and in closed form (uniform links, centre of mass at l/2, gravity along -y)
    g, m1, m2, l1, l2 = p["g"], p["m1"], p["m2"], p["l1"], p["l2"]
    G2 = m2 * g * l2 / 2 * math.cos(q[0] + q[1])
    G1 = (m1 * l1 / 2 + m2 * l1) * g * math.cos(q[0]) + G2
    np.testing.assert_allclose(op.inputs["tau"], G, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(op.inputs["tau"], [G1, G2], rtol=1e-12, atol=1e-10)
    assert np.abs(op.derivatives).max() < 1e-9


class Tank(Block):
    """A h' = q - k sqrt(h): a tank of cross-section A [m^2] filled by q [m^3/s], draining through an orifice."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("q")
        self.declare_state((), 1.0)
        self.declare_parameter("A", 2.0)
        self.declare_parameter("k", 0.5)
        self.declare_output("y", (), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return (c.u["q"] - c.p["k"] * c.xp.sqrt(c.x)) / c.p["A"]


@pytest.mark.parametrize("symbolic", [True, False])
def test_tank_at_a_given_level(symbolic):
    class T(Tank):
        pass

    T.symbolic = symbolic
    b = blocks.DiagramBuilder()
    b.add(T(name="tank"))
    b.export_input("tank.q", name="q")
    d = b.build()
    op = blocks.trim(d, y0={"tank.y": 1.5}, free=["q"], params={"tank.k": 0.8})
    assert op.method == ("newton" if symbolic else "scipy")    # 2 equations, 2 unknowns: h and q
    assert float(op.states["tank"]) == pytest.approx(1.5, abs=1e-9)
    assert float(op.inputs["q"]) == pytest.approx(0.8 * math.sqrt(1.5), abs=1e-9)
    # the linearization there: dh'/dh = -k / (2 A sqrt(h))
    if symbolic:
        assert blocks.linearize(d, op).A[0, 0] == pytest.approx(-0.8 / (2 * 2.0 * math.sqrt(1.5)), rel=1e-12)


def test_underdetermined_trim_gives_the_point_closest_to_the_guess():
    # h and q free, one equation q = k sqrt(h): min (h - 1)^2 + q^2 on that curve is h = 1 - k^2 / 2 (Simulink's trim)
    b = blocks.DiagramBuilder()
    b.add(Tank(name="tank"))
    b.export_input("tank.q", name="q")
    d = b.build()
    op = blocks.trim(d, x0={"tank": 1.0}, u0={"q": 0.0}, free=["q"], params={"tank.k": 0.8})
    assert op.method == "ipopt"
    assert float(op.states["tank"]) == pytest.approx(1 - 0.8 ** 2 / 2, abs=1e-8)
    assert float(op.inputs["q"]) == pytest.approx(0.8 * math.sqrt(0.68), abs=1e-8)


@pytest.mark.parametrize("symbolic", [True, False])
def test_no_operating_point_is_a_typed_error_with_the_residual(symbolic):
    # a torque above the largest gravity torque: sin(theta) = tau / (g/l) > 1 has no solution. The least
    # squares of (omega, c - b omega) with c = tau - g/l is at theta = pi/2, omega = b c / (1 + b^2)
    d = _pendulum(symbolic)
    with pytest.raises(OperatingPointError, match="no operating point") as e:
        blocks.trim(d, x0={"pend": [1.0, 0.0]}, u0={"tau": 20.0})
    err = e.value
    c = 20.0 - G_L
    np.testing.assert_allclose(err.residual, [DAMP * c / (1 + DAMP ** 2), c / (1 + DAMP ** 2)],
                               rtol=1e-8 if symbolic else 1e-5)   # scipy differentiates numerically
    assert err.names == ["der(pend[0])", "der(pend[1])"]
    assert math.cos(err.point.states["pend"][0]) == pytest.approx(0.0, abs=1e-3)


def test_nothing_free_reports_the_residual_of_the_given_point():
    d = _pendulum()
    with pytest.raises(OperatingPointError) as e:
        blocks.trim(d, x0={"pend": [math.pi / 2, 0.0]}, fixed=["pend"])
    np.testing.assert_allclose(e.value.residual, [0.0, -G_L], atol=1e-12)


def test_bad_trim_names():
    d = _pendulum()
    with pytest.raises(UnknownNameError, match="pend"):
        blocks.trim(d, fixed=["pendd"])
    with pytest.raises(UnknownNameError, match="tau"):
        blocks.trim(d, free=["tua"])
    with pytest.raises(UnknownNameError, match="out of range"):
        blocks.trim(d, y0={"y[2]": 0.0})


class Car(Block):
    """p' = v, m v' = F - c v^2."""

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("F")
        self.declare_state((2,), [0.0, 1.0])
        self.declare_parameter("m", 1200.0)
        self.declare_parameter("c", 0.4)
        self.declare_output("v", (), lambda c: c.x[1], feedthrough=())

    def derivatives(self, c):
        return c.xp.stack([c.x[1], (c.u["F"] - c.p["c"] * c.x[1] ** 2) / c.p["m"]])


def test_steady_motion_with_an_unconstrained_derivative():
    # cruising at 30 m/s: the position keeps moving (its derivative is free), the drag c v^2 is balanced
    b = blocks.DiagramBuilder()
    b.add(Car(name="car"))
    b.export_input("car.F", name="F")
    d = b.build()
    op = blocks.trim(d, y0={"car.v": 30.0}, free=["F"], unconstrained=["car[0]"], fixed=["car[0]"])
    assert float(op.inputs["F"]) == pytest.approx(0.4 * 30.0 ** 2, rel=1e-12)
    np.testing.assert_allclose(op.derivatives, [30.0, 0.0], atol=1e-9)


def _sqrt_loop():
    """x' = sqrt(x) + 1 > 0 wherever it is defined: no equilibrium, and NaN for every trial x < 0."""
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.MathFunction("sqrt", name="sq"))
    b.add(L.Sum("++", name="s"))
    b.add(L.Constant(1.0, name="c"))
    b.connect("i.y", "sq.u")
    b.connect("sq.y", "s.u0")
    b.connect("c.y", "s.u1")
    b.connect("s.y", "i.u")
    return b.build()


def test_an_infeasible_trim_keeps_the_solver_output_off_the_terminal(capfd):
    from blocks.errors import OperatingPointError
    capfd.readouterr()
    with pytest.raises(OperatingPointError, match=r"der\(i\)"):
        blocks.trim(_sqrt_loop())
    out, err = capfd.readouterr()
    assert "NaN detected" not in out + err and "CasADi" not in out + err, (out + err)[:500]
    with pytest.raises(OperatingPointError):
        blocks.trim(_sqrt_loop(), verbose=True)  # asked for: the solvers' own output is shown
    out, err = capfd.readouterr()
    assert "NaN detected" in out + err or "Ipopt" in out + err


def test_trim_without_any_equilibrium_names_the_derivative_nothing_moves():
    from blocks.errors import OperatingPointError
    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="c"))
    b.add(L.Integrator(name="i"))
    b.add(L.Integrator(name="j"))
    b.add(L.Gain(-1.0, name="k"))
    b.connect("c.y", "i.u")       # i' = 1 whatever the state
    b.connect("j.y", "k.u")
    b.connect("k.y", "j.u")       # j' = -j: its equilibrium exists
    with pytest.raises(OperatingPointError, match=r"der\(i\) = 1 depends on no free state or input") as err:
        blocks.trim(b.build())
    assert err.value.names == ["der(i)", "der(j)"] and err.value.residual[0] == 1.0
    assert err.value.point is not None and "der(j)" not in str(err.value)
