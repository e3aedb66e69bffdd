"""TwoLinkArm, Wall, DesiredTrajectory, FixedTarget and ImpedanceReference against independent values."""

import math

import numpy as np
import pytest
import scipy.linalg

import blocks
from blocks.backend import NUMPY as xp
from blocks.errors import DeclarationError, ParameterError
from bfnn_blocks import (DesiredTrajectory, FixedTarget, ImpedanceReference, TwoLinkArm, Wall, arm_model as am)

from .helpers import num_ctx, params_of


# ----------------------------------------------------------------------------- arm
def test_arm_initial_state_follows_q0_qdot0():
    arm = TwoLinkArm(q0=(0.3, 1.0), qdot0=(0.1, -0.2), name="arm")
    assert np.array_equal(arm.initial_state(params_of(arm)), [0.3, 1.0, 0.1, -0.2])
    d = _single(arm)
    ctx = d.create_context()
    ctx.set_parameter("arm.q0", [0.5, 0.7])
    assert np.allclose(ctx.state("arm"), [0.5, 0.7, 0.1, -0.2])


def _single(block):
    b = blocks.DiagramBuilder()
    b.add(block)
    for name, port in block.input_ports.items():
        if port.default is None:
            b.export_input(f"{block.name}.{name}", name=name)
    return b.build()


def test_arm_gravity_compensation_holds_still_and_outputs():
    """tau_x = G_x keeps the arm at rest (eq. (1) with xdot = 0), and x, xdot are the kinematics."""
    arm = TwoLinkArm(name="arm")
    p = params_of(arm)
    q = np.array([1.9, -1.7])
    Gx = am.cartesian_dynamics(xp, q, np.zeros(2), p)[2]
    ctx = num_ctx(arm, x=np.r_[q, 0, 0], u={"tau_x": Gx, "f_e": np.zeros(2)})
    assert np.abs(arm.derivatives(ctx)).max() < 1e-12
    # a contact force of f_e needs tau_x = G_x + f_e to hold still
    fe = np.array([9.0, -2.0])
    ctx = num_ctx(arm, x=np.r_[q, 0, 0], u={"tau_x": Gx + fe, "f_e": fe})
    assert np.abs(arm.derivatives(ctx)).max() < 1e-12
    qd = np.array([0.3, -0.4])
    ctx = num_ctx(arm, x=np.r_[q, qd], u={"tau_x": Gx, "f_e": np.zeros(2)})
    assert np.allclose(arm.calc_x(ctx), [math.cos(1.9) + math.cos(0.2), math.sin(1.9) + math.sin(0.2)], atol=1e-15)
    assert np.allclose(arm.calc_xdot(ctx), am.jacobian(xp, q, p) @ qd, atol=1e-15)


def test_arm_joint_torque_variant_matches_cartesian():
    a_c, a_j = TwoLinkArm(), TwoLinkArm(input="joint")
    q, qd = np.array([1.2, 0.9]), np.array([0.5, -0.3])
    taux, fe = np.array([4.0, -7.0]), np.array([2.0, 1.0])
    J = am.jacobian(xp, q, params_of(a_c))
    dc = a_c.derivatives(num_ctx(a_c, x=np.r_[q, qd], u={"tau_x": taux, "f_e": fe}))
    dj = a_j.derivatives(num_ctx(a_j, x=np.r_[q, qd], u={"tau_q": J.T @ taux, "f_e": fe}))
    assert np.abs(dc - dj).max() < 1e-12
    assert np.array_equal(dc[:2], qd)


@pytest.mark.parametrize("name,value", [("m1", -1.0), ("m2", 0.0), ("l1", -0.5), ("I2", -0.83), ("g", -9.8)])
def test_arm_bad_link_parameter_is_named(name, value):
    with pytest.raises(ParameterError) as err:
        TwoLinkArm(**{name: value})
    assert err.value.parameter == name and name in str(err.value)


def test_arm_singular_start_and_unknown_keyword():
    with pytest.raises(ParameterError) as err:
        TwoLinkArm(q0=(0.3, 0.0))
    assert err.value.parameter == "q0"
    with pytest.raises(DeclarationError) as err:
        TwoLinkArm(mass1=3.0)
    assert err.value.parameter == "mass1"
    with pytest.raises(ParameterError):
        TwoLinkArm(input="torque")


# ----------------------------------------------------------------------------- wall
def test_wall_force_and_contact_guard():
    w = Wall(k_w=800.0, x_w=1.1)
    for x1, f in [(1.0, 0.0), (1.1, 0.0), (1.15, 40.0), (1.3, 160.0)]:
        ctx = num_ctx(w, u={"x": [x1, 0.4]})
        assert np.allclose(w.calc_f(ctx), [f, 0.0], atol=1e-12)
        assert w.contact_guard(ctx) == pytest.approx(x1 - 1.1)
    ev = w.events[0]
    assert ev.name == "contact" and ev.direction == 0 and not ev.terminal and ev.reset is None
    with pytest.raises(ParameterError) as err:
        Wall(k_w=-1.0)
    assert err.value.parameter == "k_w"


# ----------------------------------------------------------------------------- trajectories
def test_circle_trajectory_derivatives_and_geometry():
    tr = DesiredTrajectory()
    h = 1e-5
    for t in np.linspace(0, 7, 15):
        c = lambda tt: num_ctx(tr, t=tt)
        xd = tr.calc_x_d(c(t))
        assert np.linalg.norm(xd - [1.0, 1.0]) == pytest.approx(0.3, abs=1e-15)
        fd_v = (tr.calc_x_d(c(t + h)) - tr.calc_x_d(c(t - h))) / (2 * h)
        fd_a = (tr.calc_xdot_d(c(t + h)) - tr.calc_xdot_d(c(t - h))) / (2 * h)
        assert np.abs(fd_v - tr.calc_xdot_d(c(t))).max() < 1e-9
        assert np.abs(fd_a - tr.calc_xddot_d(c(t))).max() < 1e-9
    assert np.allclose(tr.calc_x_d(num_ctx(tr, t=0.0)), [0.7, 1.0])   # eq. (33) at t = 0
    assert np.allclose(tr.calc_x_d(num_ctx(tr, t=math.pi / 2)), [1.0, 1.3])
    ft = FixedTarget(point=(1.2, 0.9))
    assert np.array_equal(ft.calc_x_d(num_ctx(ft)), [1.2, 0.9])
    assert np.array_equal(ft.calc_zero(num_ctx(ft)), [0.0, 0.0])


# ----------------------------------------------------------------------------- impedance reference
def test_impedance_reference_acceleration_formula():
    imp = ImpedanceReference(D_m=np.array([[0.2, 0.05], [0.05, 0.1]]), C_m=np.diag([20, 30]), G_m=np.diag([100, 50]))
    p = params_of(imp)
    x = np.array([0.8, 1.1, 0.2, -0.1])
    u = {"f_e": np.array([5.0, 0.0]), "x_d": np.array([0.7, 1.0]), "xdot_d": np.array([0.0, 0.3]),
         "xddot_d": np.array([0.3, 0.0])}
    ctx = num_ctx(imp, x=x, u=u)
    xdd = imp.calc_xddot_r(ctx)
    # eq. (5) for x_r must hold with this acceleration
    res = p["D_m"] @ (xdd - u["xddot_d"]) + p["C_m"] @ (x[2:] - u["xdot_d"]) + p["G_m"] @ (x[:2] - u["x_d"]) + u["f_e"]
    assert np.abs(res).max() < 1e-12
    assert np.array_equal(imp.derivatives(ctx), np.r_[x[2:], xdd])


def test_impedance_against_wall_matches_analytic_admittance():
    """Reference pressed into the wall (perfect tracking x = x_r): exact linear solution and the static force.

    Steady state f = G_m k_w (x_d - x_w) / (G_m + k_w); the transient is compared with expm of the
    linear contact dynamics D_m xddot + C_m xdot + (G_m + k_w) x = G_m x_d + k_w x_w.
    """
    Dm, Cm, Gm, kw, xw, xd = 0.1, 20.0, 100.0, 1000.0, 1.1, 1.2
    b = blocks.DiagramBuilder()
    b.add(FixedTarget(point=(xd, 1.0), name="tgt"))
    b.add(ImpedanceReference(x_r0=(1.12, 1.0), xdot_r0=(0.0, 0.0), name="imp"))
    b.add(Wall(k_w=kw, x_w=xw, name="wall"))
    for port in ("x_d", "xdot_d", "xddot_d"):
        b.connect(f"tgt.{port}", f"imp.{port}")
    b.connect("imp.x_r", "wall.x")
    b.connect("wall.f", "imp.f_e")
    res = blocks.simulate(b.build(), 0.5, solver="rk4", dt=1e-4, record=["imp.x_r", "wall.f"])
    A = np.array([[0, 1], [-(Gm + kw) / Dm, -Cm / Dm]])
    x_eq = (Gm * xd + kw * xw) / (Gm + kw)
    for t in (0.01, 0.05, 0.2):
        k = int(round(t / 1e-4))
        exact = x_eq + (scipy.linalg.expm(A * t) @ np.array([1.12 - x_eq, 0.0]))[0]
        assert abs(res["imp.x_r"][k, 0] - exact) < 1e-9
    f_ideal = Gm * kw * (xd - xw) / (Gm + kw)
    print(f"final contact force {res['wall.f'][-1, 0]:.9f} N, ideal {f_ideal:.9f} N")
    assert res["wall.f"][-1, 0] == pytest.approx(f_ideal, rel=1e-9)
    assert np.abs(res["imp.x_r"][:, 1] - 1.0).max() < 1e-15   # no force along y: the reference stays on x_d


def test_impedance_bad_parameters():
    with pytest.raises(ParameterError) as err:
        ImpedanceReference(D_m=np.diag([0.1, -0.1]))
    assert err.value.parameter == "D_m"
    with pytest.raises(ParameterError) as err:
        ImpedanceReference(G_m=np.array([[100.0, 5.0], [0.0, 100.0]]))
    assert err.value.parameter == "G_m"
