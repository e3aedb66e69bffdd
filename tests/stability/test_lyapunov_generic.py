"""blocks.symbolic.lyapunov: time derivatives and evaluation of symbolic expressions, against analytic results."""

import numpy as np
import pytest

import casadi as ca

import blocks
from blocks import library as L
from blocks.errors import DeclarationError, SimulationError
from blocks.symbolic.lyapunov import evaluate_along, evaluate_at, time_derivative

A = np.array([[0.0, 1.0], [-4.0, -0.6]])
P = np.array([[3.0, 0.5], [0.5, 1.0]])


def _plant():
    b = blocks.DiagramBuilder(name="lin")
    b.add(L.StateSpace((A, np.zeros((2, 1)), np.eye(2), np.zeros((2, 1))), x0=[1.0, -0.5], name="plant"))
    b.add(L.Constant(np.array([0.0]), name="zero"))
    b.connect("zero.y", "plant.u")
    return b.build()


def test_time_derivative_of_quadratic_form_is_the_lyapunov_matrix_equation():
    d = _plant()
    fs = blocks.fuse(d)
    x = fs.state("plant")
    V = ca.dot(x, ca.DM(P) @ x)
    Vdot = time_derivative(fs, V)
    Q = A.T @ P + P @ A  # d/dt x^T P x = x^T (A^T P + P A) x
    pts = np.random.default_rng(0).normal(size=(50, 2))
    out = evaluate_at([fs.x, fs.p], [pts, fs.p0], {"Vdot": Vdot, "vec": time_derivative(fs, x)})
    np.testing.assert_allclose(out["Vdot"], np.einsum("ni,ij,nj->n", pts, Q, pts), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out["vec"], pts @ A.T, rtol=1e-13, atol=1e-13)


def test_time_dependence_and_extra_constant_symbols():
    d = _plant()
    fs = blocks.fuse(d)
    x = fs.state("plant")
    c = ca.SX.sym("c")
    e = c * fs.t * x[0]  # d/dt = c x0 + c t (A x)_0
    pts = np.random.default_rng(1).normal(size=(10, 2))
    tt = np.linspace(0, 2, 10).reshape(-1, 1)
    out = evaluate_at([fs.t, fs.x, fs.p, c], [tt, pts, fs.p0, [2.5]], {"d": time_derivative(fs, e)})
    np.testing.assert_allclose(out["d"], 2.5 * pts[:, 0] + 2.5 * tt[:, 0] * (pts @ A.T)[:, 0], rtol=1e-13)


def test_evaluate_along_a_result_matches_the_recorded_states():
    d = _plant()
    fs = blocks.fuse(d)
    x = fs.state("plant")
    r = blocks.simulate(d, 1.0, solver="rk4", dt=1e-3, record_states=True, record=["plant.y"])
    k = ca.SX.sym("k", 2)
    out = evaluate_along(fs, r, {"V": ca.dot(x, ca.DM(P) @ x), "kx": ca.dot(k, x)}, [(k, [1.0, -2.0])])
    X = r["plant.y"]
    np.testing.assert_allclose(out["V"], np.einsum("ni,ij,nj->n", X, P, X), rtol=1e-12)
    np.testing.assert_allclose(out["kx"], X[:, 0] - 2 * X[:, 1], rtol=1e-12, atol=1e-14)
    # and the analytic solution x(t) = expm(A t) x0 (RK4 at dt = 1e-3: 1e-10)
    from scipy.linalg import expm
    xe = np.array([expm(A * t) @ [1.0, -0.5] for t in r.t])
    np.testing.assert_allclose(out["V"], np.einsum("ni,ij,nj->n", xe, P, xe), rtol=1e-9)


def test_errors_are_typed_and_name_the_problem():
    d = _plant()
    fs = blocks.fuse(d)
    c = ca.SX.sym("gain_c")
    with pytest.raises(DeclarationError, match="gain_c"):
        evaluate_at([fs.x], [np.zeros((3, 2))], {"e": c * fs.x[0]})
    with pytest.raises(DeclarationError, match="2 element"):
        evaluate_at([fs.x], [np.zeros(3)], {"e": fs.x[0]})
    r = blocks.simulate(d, 0.01, solver="rk4", dt=1e-3, record=["plant.y"])
    with pytest.raises(SimulationError, match="record_states=True"):
        evaluate_along(fs, r, {"e": fs.x[0]})
