"""Integrator, StateSpace, TransferFunction against python-control's own evaluation of the same system."""

import control as ct
import numpy as np
import pytest

from blocks.errors import DeclarationError, ParameterError
import blocks
import blocks.library as L

from .harness import evaluate, output

RNG = np.random.default_rng(20261214)


def _random_ss(n, m, p, dt=0, zero_d=False):
    A = RNG.normal(size=(n, n)) - 2 * np.eye(n)
    D = np.zeros((p, m)) if zero_d else RNG.normal(size=(p, m))
    return ct.ss(A, RNG.normal(size=(n, m)), RNG.normal(size=(p, n)), D, dt)


def _frequency_response(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D if A.size else D.astype(complex)


# ----------------------------------------------------------------------------- Integrator
def test_integrator_derivative_output_and_initial_state():
    it = L.Integrator(2, x0=[1.0, -3.0], name="i")
    assert it.output_ports["y"].feedthrough == () and it.state_shape == (2,)
    u, x = np.array([0.5, 2.0]), np.array([4.0, 5.0])
    np.testing.assert_array_equal(evaluate(it, it.derivatives, (2,), x=x, u={"u": u}), u)
    np.testing.assert_array_equal(output(it, x=x, u={"u": u}), x)
    np.testing.assert_array_equal(it.initial_state({"x0": np.array([1.0, -3.0])}), [1.0, -3.0])
    np.testing.assert_array_equal(it.initial_state({"x0": np.array([7.0, 8.0])}), [7.0, 8.0])  # follows the parameter
    assert L.Integrator(x0=[[1.0, 2.0], [3.0, 4.0]]).state_shape == (2, 2)
    assert L.Integrator().state_shape == ()
    with pytest.raises(ParameterError, match=r"Integrator 'i2': x0 of shape \(3,\) does not fit the block shape \(2,\)") as e:
        L.Integrator(2, x0=[1.0, 2.0, 3.0], name="i2")
    assert e.value.parameter == "x0"


# ----------------------------------------------------------------------------- continuous StateSpace
@pytest.mark.parametrize("n, m, p", [(3, 2, 2), (1, 1, 1), (4, 1, 3)])
def test_state_space_matches_control_dynamics_and_output(n, m, p):
    sys = _random_ss(n, m, p)
    x0 = RNG.normal(size=n)
    blk = L.StateSpace(sys, x0=x0, name="plant")
    assert blk.input_ports["u"].shape == (m,) and blk.output_ports["y"].shape == (p,)
    assert blk.output_ports["y"].feedthrough == ("u",)
    np.testing.assert_array_equal(blk.initial_state({"x0": x0}), x0)
    for _ in range(3):
        x, u = RNG.normal(size=n), RNG.normal(size=m)
        np.testing.assert_allclose(evaluate(blk, blk.derivatives, (n,), x=x, u={"u": u}),
                                   sys.dynamics(0.0, x, u), rtol=0, atol=1e-13)
        np.testing.assert_allclose(output(blk, x=x, u={"u": u}), sys.output(0.0, x, u), rtol=0, atol=1e-13)


def test_state_space_without_d_has_no_feedthrough_and_guards_d_overrides():
    blk = L.StateSpace(_random_ss(2, 1, 2, zero_d=True), name="p")
    assert blk.output_ports["y"].feedthrough == ()
    blk.check_parameters({"D": np.zeros((2, 1))})
    with pytest.raises(ParameterError, match="'p': D was zero at construction") as e:
        blk.check_parameters({"D": np.ones((2, 1))})
    assert e.value.parameter == "D"


def test_state_space_of_the_issue_example():
    blk = L.StateSpace(ct.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1))), x0=[1.0, 0.0], name="plant")
    assert blk.input_ports["u"].shape == (1,) and blk.output_ports["y"].shape == (2,)
    assert blk.output_ports["y"].feedthrough == ()
    np.testing.assert_array_equal(evaluate(blk, blk.derivatives, (2,), x=[1.0, 2.0], u={"u": [3.0]}), [2.0, 3.0])


def test_state_space_from_matrices_static_and_autonomous():
    static = L.StateSpace((np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 2.0]]))
    assert static.state_shape is None and static.discrete_state_shape is None
    np.testing.assert_array_equal(output(static, u={"u": [3.0, 4.0]}), [11.0])
    auto = L.StateSpace(([[-1.0]], np.zeros((1, 0)), [[2.0]], np.zeros((1, 0))), x0=[1.5])
    assert auto.input_ports == {}
    np.testing.assert_array_equal(evaluate(auto, auto.derivatives, (1,), x=[1.5]), [-1.5])
    np.testing.assert_array_equal(output(auto, x=[1.5]), [3.0])
    scalar = L.StateSpace((-2.0, 1.0, 3.0, 0.0))
    assert scalar.input_ports["u"].shape == (1,) and scalar.state_shape == (1,)


def test_state_space_errors():
    sys = _random_ss(2, 1, 1)
    with pytest.raises(ParameterError, match=r"'p': x0 must have 2 entries") as e:
        L.StateSpace(sys, x0=[1.0, 2.0, 3.0], name="p")
    assert e.value.parameter == "x0"
    with pytest.raises(ParameterError, match=r"B has shape \(3, 1\), expected \(2, 1\)") as e:
        L.StateSpace((np.eye(2), np.ones((3, 1)), np.ones((1, 2)), 0.0))
    assert e.value.parameter == "B"
    with pytest.raises(ParameterError, match="D has shape"):
        L.StateSpace((np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((2, 2))))
    with pytest.raises(DeclarationError, match="use blocks.library.TransferFunction"):
        L.StateSpace(ct.tf([1], [1, 1]))
    with pytest.raises(DeclarationError, match="sys must be a control.StateSpace or a tuple"):
        L.StateSpace("plant")
    with pytest.raises(ParameterError, match=r"unspecified sample time \(dt=True\)"):
        L.StateSpace(ct.ss(0.5, 1, 1, 0, True))
    with pytest.raises(ParameterError, match="A must be finite"):
        L.StateSpace(([[np.nan]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(DeclarationError, match="unknown keyword argument 'x_0'.*Did you mean 'x0'"):
        L.StateSpace(sys, x_0=[0.0, 0.0])


# ----------------------------------------------------------------------------- discrete StateSpace
def test_discrete_state_space_update_and_output_follow_control():
    sysd = _random_ss(3, 2, 2, dt=0.1)
    x0 = RNG.normal(size=3)
    blk = L.StateSpace(sysd, x0=x0, name="dctl")
    # a discrete block: state x_k, y_k = C x_k + D u_k at the hit, x_k+1 = A x_k + B u_k after it
    assert blk.state_shape is None and blk.discrete_state_shape == (3,)
    assert blk.sample_time == blocks.SampleTime.discrete(0.1) and blk.periodic_updates == []
    np.testing.assert_array_equal(blk.initial_discrete_state({"x0": x0}), x0)
    xk, u = RNG.normal(size=3), RNG.normal(size=2)
    new = evaluate(blk, blk.hit_update, (3,), z=xk, u={"u": u})
    np.testing.assert_allclose(new, sysd.dynamics(0.0, xk, u), rtol=0, atol=1e-13)
    np.testing.assert_allclose(output(blk, z=xk, u={"u": u}), sysd.output(0.0, xk, u), rtol=0, atol=1e-13)


# ----------------------------------------------------------------------------- TransferFunction
_S = [1j * w for w in (0.0, 0.1, 1.0, 3.7, 50.0)] + [0.5 + 2j, -0.3 + 0.2j]


@pytest.mark.parametrize("tf", [
    ct.tf([1.0], [1.0, 1.0]),
    ct.tf([2.0, 3.0, 1.0], [1.0, 2.0, 5.0]),                  # biproper: D != 0
    ct.tf([1.0, 0.5], [1.0, 3.0, 3.0, 1.0]),
    ct.tf([4.0], [1.0]),                                     # a pure gain: no state
    ct.tf([[[1.0], [1.0, 2.0]], [[3.0], [1.0, 0.0]]], [[[1.0, 1.0], [1.0, 3.0, 2.0]], [[1.0, 2.0], [1.0, 4.0]]]),
    ct.tf([[[1.0, 2.0], [0.0], [5.0]]], [[[1.0, 2.0, 2.0], [1.0], [1.0]]]),  # zero and constant entries
])
def test_transfer_function_realisation_has_the_same_frequency_response(tf):
    blk = L.TransferFunction(tf, name="g")
    A, B, C, D = blk.matrices()
    assert blk.input_ports["u"].shape == (tf.ninputs,) and blk.output_ports["y"].shape == (tf.noutputs,)
    for s in _S:
        truth = np.atleast_2d(ct.evalfr(tf, s))
        np.testing.assert_allclose(_frequency_response(A, B, C, D, s), truth, rtol=1e-10, atol=1e-12)
    assert (blk.output_ports["y"].feedthrough == ("u",)) == bool(np.any(D != 0))


def test_transfer_function_strictly_proper_has_no_feedthrough():
    blk = L.TransferFunction(ct.tf([1.0, 2.0], [1.0, 3.0, 5.0]))
    assert blk.output_ports["y"].feedthrough == ()
    assert blk.state_shape == (2,)


def test_discrete_transfer_function_realisation():
    tf = ct.tf([0.5, -0.2], [1.0, -1.2, 0.5], 0.05)
    blk = L.TransferFunction(tf)
    assert blk.discrete_state_shape == (2,) and blk.sample_time == blocks.SampleTime.discrete(0.05)
    A, B, C, D = blk.matrices()
    for w in (0.0, 1.0, 10.0, 60.0):
        zz = np.exp(1j * w * 0.05)
        np.testing.assert_allclose(_frequency_response(A, B, C, D, zz), np.atleast_2d(ct.evalfr(tf, zz)),
                                   rtol=1e-10, atol=1e-12)
    assert blk.to_control().dt == 0.05


def test_transfer_function_errors():
    with pytest.raises(ParameterError, match=r"'g': entry \(output 0, input 0\) is improper") as e:
        L.TransferFunction(ct.tf([1.0, 0.0, 0.0], [1.0, 1.0]), name="g")
    assert e.value.parameter == "tf"
    with pytest.raises(DeclarationError, match="expected a control.TransferFunction"):
        L.TransferFunction(([1.0], [1.0, 1.0]))
    with pytest.raises(ParameterError, match="dt=True"):
        L.TransferFunction(ct.tf([1.0], [1.0, 0.5], True))
    with pytest.raises(ParameterError, match="x0 must have 2 entries"):
        L.TransferFunction(ct.tf([1.0], [1.0, 1.0, 1.0]), x0=[1.0])
