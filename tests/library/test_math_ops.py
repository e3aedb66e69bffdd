"""Gain, Sum, Product on numpy and CasADi against hand-computed values."""

import numpy as np
import pytest

from blocks import ALL
from blocks.errors import DeclarationError, ParameterError
import blocks.library as L

from .harness import output

RNG = np.random.default_rng(7)


def test_matrix_gain_shapes_and_value():
    K = RNG.normal(size=(3, 2))
    g = L.Gain(K, name="k")
    assert g.input_ports["u"].shape == (2,) and g.output_ports["y"].shape == (3,)
    assert g.output_ports["y"].feedthrough == ALL
    u = np.array([0.3, -1.2])
    expected = [K[i, 0] * u[0] + K[i, 1] * u[1] for i in range(3)]
    np.testing.assert_allclose(output(g, u={"u": u}), expected, rtol=0, atol=1e-15)


def test_row_gain_of_the_issue_example():
    g = L.Gain(-np.array([[2.0, 3.0]]))
    assert g.input_ports["u"].shape == (2,) and g.output_ports["y"].shape == (1,)
    np.testing.assert_allclose(output(g, u={"u": [1.0, 0.5]}), [-3.5], rtol=0, atol=0)


def test_scalar_gain_any_shape_and_sweepable():
    g = L.Gain(2.5, shape=(2, 2))
    u = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(output(g, u={"u": u}), 2.5 * u)
    np.testing.assert_array_equal(output(g, u={"u": u}, p={"K": -1.0}), -u)
    assert L.Gain(3.0).input_ports["u"].shape == ()


def test_gain_errors():
    with pytest.raises(ParameterError, match=r"Gain 'g': a 1-D K of shape \(2,\) is ambiguous.*reshape\(1, -1\)") as e:
        L.Gain([1.0, 2.0], name="g")
    assert e.value.parameter == "K"
    with pytest.raises(ParameterError, match=r"takes u of shape \(2,\), but shape=\(3,\)"):
        L.Gain(np.eye(2), shape=3)
    with pytest.raises(ParameterError, match="K must be finite"):
        L.Gain(np.array([[1.0, np.nan]]))
    with pytest.raises(DeclarationError, match="unknown keyword argument 'gain'"):
        L.Gain(1.0, gain=2.0)


def test_sum_signs():
    s = L.Sum("+-+", shape=2, name="s")
    assert list(s.input_ports) == ["u0", "u1", "u2"]
    u = {"u0": [1.0, 2.0], "u1": [10.0, 20.0], "u2": [0.5, 0.25]}
    np.testing.assert_array_equal(output(s, u=u), [1.0 - 10.0 + 0.5, 2.0 - 20.0 + 0.25])
    neg = L.Sum("-")
    assert list(neg.input_ports) == ["u"]  # single-input blocks name their input u
    assert output(neg, u={"u": 4.0}) == -4.0
    assert output(L.Sum("--"), u={"u0": 1.0, "u1": 2.0}) == -3.0


def test_product_ops_elementwise():
    p = L.Product("**/", shape=(2,))
    u = {"u0": [2.0, 3.0], "u1": [4.0, -1.0], "u2": [8.0, 0.5]}
    np.testing.assert_array_equal(output(p, u=u), [2.0 * 4.0 / 8.0, 3.0 * -1.0 / 0.5])
    assert output(L.Product("/"), u={"u": 4.0}) == 0.25
    assert output(L.Product("/*"), u={"u0": 4.0, "u1": 2.0}) == 0.5


@pytest.mark.parametrize("cls, text", [(L.Sum, "+*"), (L.Sum, ""), (L.Product, "*+"), (L.Sum, 3)])
def test_operator_string_errors(cls, text):
    with pytest.raises(DeclarationError, match="must be a non-empty string of") as e:
        cls(text, name="op")
    assert e.value.block == "op"
