"""BLF (18)-(19), phi and rho of (20)-(21), and the virtual control block."""

import math

import casadi as ca
import numpy as np
import pytest

import blocks
from blocks.backend import CASADI, NUMPY
from blocks.errors import ParameterError, TerminalEventError
from bfnn_blocks import BLFVirtualControl
from bfnn_blocks.blf import blf_phi, blf_phi_derivative, blf_rho, blf_value, sinc

from .helpers import num_ctx

RNG = np.random.default_rng(3)


def phi_direct(z, mu):
    """The printed formula of (20), fine away from z = 0."""
    return mu * mu / (2 * math.pi * z) * math.sin(math.pi * z * z / (mu * mu))


def test_phi_rho_identity_and_printed_formula():
    worst_id = worst_phi = 0.0
    for _ in range(200):
        mu = RNG.uniform(0.1, 2.0)
        z = RNG.uniform(-0.999, 0.999) * mu
        rp = blf_rho(NUMPY, z, mu) * blf_phi(NUMPY, z, mu)
        ref = mu * mu / math.pi * math.tan(math.pi * z * z / (2 * mu * mu))
        worst_id = max(worst_id, abs(rp - ref) / max(abs(ref), 1e-300))
        assert blf_value(NUMPY, z, mu) == pytest.approx(ref, rel=1e-15)
        worst_phi = max(worst_phi, abs(blf_phi(NUMPY, z, mu) - phi_direct(z, mu)) / abs(phi_direct(z, mu)))
    print(f"rho*phi identity rel. err {worst_id:.1e}; phi vs printed (20) rel. err {worst_phi:.1e}")
    assert worst_id < 1e-12 and worst_phi < 1e-13


def test_phi_at_zero_and_around_the_series_switch():
    for xp in (NUMPY,):
        assert blf_phi(xp, 0.0, 0.5) == 0.0
        assert blf_phi_derivative(xp, 0.0, 0.5) == 0.5
    # the series/direct switch at u = 0.1 (z = mu sqrt(0.1/pi)) is seamless
    mu = 0.5
    zs = mu * math.sqrt(0.1 / math.pi)
    for z in (zs * (1 - 1e-9), zs * (1 + 1e-9), 1e-3, 1e-8):
        assert blf_phi(NUMPY, z, mu) == pytest.approx(phi_direct(z, mu), rel=2e-16 if z > 1e-4 else 1e-15)
    assert sinc(NUMPY, 1e-30) == 1.0 and sinc(NUMPY, 0.0) == 1.0


def test_symbolic_phi_is_finite_and_differentiable_at_zero():
    z, mu = ca.SX.sym("z"), ca.SX.sym("mu")
    phi = blf_phi(CASADI, z, mu)
    f = ca.Function("f", [z, mu], [phi, ca.jacobian(phi, z), ca.jacobian(blf_value(CASADI, z, mu), z),
                                   blf_rho(CASADI, z, mu), blf_phi_derivative(CASADI, z, mu)])
    val, dval, dV, rho, dphi = (float(v) for v in f(0.0, 0.5))
    assert val == 0.0 and dval == 0.5 and dV == 0.0 and rho == 0.0 and dphi == 0.5
    for zz in RNG.uniform(-0.49, 0.49, 50):
        val, dval, dV, rho, dphi = (float(v) for v in f(zz, 0.5))
        assert math.isfinite(dval)
        assert dval == pytest.approx(dphi, rel=1e-12, abs=1e-14)     # analytic dphi/dz = AD of phi
        assert dV == pytest.approx(rho, rel=1e-12, abs=1e-14)        # rho = dV/dz of the BLF (18)


def test_mu_to_infinity_gives_the_quadratic_limit():
    """(19): V -> z^2/2; also phi -> z/2 and rho -> z, with error O((z/mu)^4)."""
    for z in (0.01, 0.3, 2.0):
        for mu in (1e2, 1e4):
            r = (z / mu) ** 4
            assert blf_value(NUMPY, z, mu) == pytest.approx(0.5 * z * z, rel=10 * r + 1e-15)
            assert blf_phi(NUMPY, z, mu) == pytest.approx(0.5 * z, rel=10 * r + 1e-15)
            assert blf_rho(NUMPY, z, mu) == pytest.approx(z, rel=10 * r + 1e-15)


def _signals(t):
    """Smooth test signals x(t), x_r(t) and their derivatives."""
    x = np.array([0.8 + 0.1 * math.sin(2 * t), 1.0 + 0.05 * math.cos(3 * t)])
    xd = np.array([0.2 * math.cos(2 * t), -0.15 * math.sin(3 * t)])
    xr = np.array([0.75 + 0.2 * t * t, 1.02 - 0.1 * math.sin(t)])
    xrd = np.array([0.4 * t, -0.1 * math.cos(t)])
    xrdd = np.array([0.4, 0.1 * math.sin(t)])
    return {"x": x, "xdot": xd, "x_r": xr, "xdot_r": xrd, "xddot_r": xrdd}


def test_alpha1dot_is_the_time_derivative_of_alpha1():
    blf = BLFVirtualControl()
    h = 1e-6
    for t in (0.0, 0.3, 0.7):
        a = lambda tt: blf.calc_alpha1(num_ctx(blf, u=_signals(tt)))
        fd = (a(t + h) - a(t - h)) / (2 * h)
        an = blf.calc_alpha1dot(num_ctx(blf, u=_signals(t)))
        assert np.abs(fd - an).max() < 1e-6 * (1 + np.abs(an).max())
        ctx = num_ctx(blf, u=_signals(t))
        z1 = _signals(t)["x"] - _signals(t)["x_r"]
        K1 = np.diag([40.0, 60.0])
        phi = np.array([phi_direct(z1[0], 0.5), phi_direct(z1[1], 0.5)])
        assert np.allclose(blf.calc_alpha1(ctx), -K1 @ phi + _signals(t)["xdot_r"], rtol=1e-14, atol=1e-14)
        assert np.allclose(blf.calc_z2(ctx), _signals(t)["xdot"] - blf.calc_alpha1(ctx), atol=1e-15)


def test_barrier_guard_and_terminal_event():
    blf = BLFVirtualControl(mu=(0.5, 0.2))
    ev = {e.name: e for e in blf.events}
    assert set(ev) == {"barrier_x", "barrier_y"} and all(e.terminal and e.direction == -1 for e in ev.values())
    ctx = num_ctx(blf, u={**_signals(0.0), "x": np.array([1.0, 1.0]), "x_r": np.array([0.6, 1.1])})
    assert ev["barrier_x"].guard(ctx) == pytest.approx(0.25 - 0.16)
    assert ev["barrier_y"].guard(ctx) == pytest.approx(0.04 - 0.01)
    # in a run: x moves away from x_r at 1 m/s, so |z1_x| reaches mu_x = 0.5 at t = 0.5 s
    from blocks import library as L
    b = blocks.DiagramBuilder()
    b.add(L.FromFunction(lambda t, xp: xp.stack([1.0 * t, 0.0 * t]), shape=2, name="xs"))
    b.add(L.Constant(np.zeros(2), name="zero"))
    b.add(BLFVirtualControl(name="blf"))
    b.connect("xs.y", "blf.x")
    for port in ("xdot", "x_r", "xdot_r", "xddot_r"):
        b.connect("zero.y", f"blf.{port}")
    with pytest.raises(TerminalEventError) as err:
        blocks.simulate(b.build(), 2.0, solver="rk4", dt=0.01, record=["blf.z1"])
    assert "barrier constraint reached: |z1_x| = mu_x" in str(err.value)
    assert err.value.time == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("kw,name", [({"mu": (0.0, 0.5)}, "mu"), ({"mu": (0.5, -1.0)}, "mu"),
                                     ({"K1": np.diag([40.0, -1.0])}, "K1"),
                                     ({"K1": np.array([[40.0, 1.0], [1.0, 60.0]])}, "K1")])
def test_bad_blf_parameters_are_named(kw, name):
    with pytest.raises(ParameterError) as err:
        BLFVirtualControl(**kw)
    assert err.value.parameter == name
