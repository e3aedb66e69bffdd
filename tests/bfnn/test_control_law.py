"""The control law (21): formula, options, and the error dynamics (23) it produces on the true arm."""

import numpy as np
import pytest

from blocks.backend import NUMPY as xp
from blocks.errors import ParameterError
from bfnn_blocks import ControlLaw, TwoLinkArm, arm_model as am

from .helpers import num_ctx, params_of

RNG = np.random.default_rng(2)


def _u(**extra):
    u = {"rho": RNG.normal(size=2), "z2": RNG.normal(size=2), "alpha1": RNG.normal(size=2),
         "alpha1dot": RNG.normal(size=2), "tau_e": RNG.normal(size=2)}
    u.update(extra)
    return u


def test_formula_with_estimates_sgn_and_tanh():
    D, C, G = RNG.normal(size=(2, 2)), RNG.normal(size=(2, 2)), RNG.normal(size=2)
    u = _u(D_hat=D, C_hat=C, G_hat=G)
    u["z2"] = np.array([0.3, 0.0])          # sgn(0) = 0
    Kp, Kr = np.diag([80.0, 70.0]), np.diag([20.0, 10.0])
    base = -u["rho"] + D @ u["alpha1dot"] + C @ u["alpha1"] + G - Kp @ u["z2"] + u["tau_e"]
    law = ControlLaw(Kp=Kp, Kr=Kr)
    assert np.allclose(law.calc_tau_x(num_ctx(law, u=u)), base - Kr @ np.array([1.0, 0.0]), rtol=1e-15, atol=1e-13)
    th = ControlLaw(Kp=Kp, Kr=Kr, sign="tanh", eps=0.1)
    assert np.allclose(th.calc_tau_x(num_ctx(th, u=u)), base - Kr @ np.tanh(u["z2"] / 0.1), rtol=1e-15, atol=1e-13)


def test_true_model_gives_the_error_dynamics_23():
    """With exact D_x, C_x, G_x and the measured contact force, D_x z2dot = -rho - C_x z2 - Kp z2 - Kr sgn(z2)."""
    law = ControlLaw(model="true")
    arm = TwoLinkArm()
    p = params_of(arm)
    for _ in range(10):
        q = np.array([1.8, -1.8]) + 0.3 * RNG.normal(size=2)
        qd = RNG.normal(size=2)
        u = _u(q=q, qdot=qd)
        J = am.jacobian(xp, q, p)
        xdot = J @ qd
        alpha1 = u["alpha1"]
        u["z2"] = xdot - alpha1
        tau_x = law.calc_tau_x(num_ctx(law, u=u))
        der = arm.derivatives(num_ctx(arm, x=np.r_[q, qd], u={"tau_x": tau_x, "f_e": u["tau_e"]}))
        xddot = J @ der[2:] + am.jacobian_dot(xp, q, qd, p) @ qd
        z2dot = xddot - u["alpha1dot"]
        Dx, Cx, _ = am.cartesian_dynamics(xp, q, qd, p)
        lhs = Dx @ z2dot
        rhs = -u["rho"] - Cx @ u["z2"] - 80.0 * u["z2"] - 20.0 * np.sign(u["z2"])
        assert np.abs(lhs - rhs).max() < 1e-10 * (1 + np.abs(rhs).max())


@pytest.mark.parametrize("kw,name", [({"Kp": np.diag([80.0, -1.0])}, "Kp"),
                                     ({"Kp": np.array([[80.0, 3.0], [0.0, 80.0]])}, "Kp"),
                                     ({"Kr": np.diag([20.0, 0.0])}, "Kr"),
                                     ({"Kr": np.array([[20.0, 1.0], [1.0, 20.0]])}, "Kr"),
                                     ({"eps": 0.0}, "eps"), ({"sign": "sat"}, "sign"), ({"model": "exact"}, "model"),
                                     ({"model": "true", "m1": -2.0}, "m1"), ({"m1": 2.0}, "m1")])
def test_bad_control_parameters_are_named(kw, name):
    with pytest.raises(ParameterError) as err:
        ControlLaw(**kw)
    assert err.value.parameter == name


def test_unknown_keyword_is_a_declaration_error_with_a_suggestion():
    from blocks.errors import DeclarationError
    with pytest.raises(DeclarationError) as err:
        ControlLaw(model="true", Kpp=3.0)
    assert err.value.parameter == "Kpp" and "Did you mean 'Kp'" in str(err.value)


def test_ports_of_both_models():
    assert set(ControlLaw().input_ports) == {"rho", "z2", "alpha1", "alpha1dot", "tau_e", "D_hat", "C_hat", "G_hat"}
    true = ControlLaw(model="true")
    assert set(true.input_ports) == {"rho", "z2", "alpha1", "alpha1dot", "tau_e", "q", "qdot"}
    assert "m1" in true.parameters
