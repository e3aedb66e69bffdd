"""Function: the user-callable block; symbolic detection, feedthrough, arguments, errors."""

import math

import numpy as np
import pytest

from blocks import ALL
from blocks.errors import DeclarationError
import blocks.library as L

from .harness import contexts, output


def test_symbolic_function_with_xp_params_and_time():
    def fn(t, a, b, xp, k):
        return xp.stack([k * xp.sin(a[0]) + b, a[1] * t])
    f = L.Function(fn, [(2,), ()], 2, time=True, params={"k": 2.0}, name="f")
    assert f.symbolic is True and list(f.input_ports) == ["u0", "u1"]
    y = output(f, t=3.0, u={"u0": [0.5, -2.0], "u1": 0.25})
    np.testing.assert_allclose(y, [2.0 * math.sin(0.5) + 0.25, -6.0], rtol=0, atol=1e-15)


def test_numeric_only_without_xp_and_named_inputs():
    f = L.Function(lambda pos, vel: np.hypot(pos, vel), {"pos": (), "vel": ()}, name="f")
    assert f.symbolic is False and list(f.input_ports) == ["pos", "vel"]
    num, _, _ = contexts(f, u={"pos": 3.0, "vel": 4.0})
    assert f.output_ports["y"].calc(num) == 5.0


def test_symbolic_override_for_operator_only_callables():
    f = L.Function(lambda u: 3.0 * u @ u, [(2,)], (), symbolic=True)
    assert list(f.input_ports) == ["u"]
    # u @ u on a CasADi column is not an inner product, so the harness would catch a false claim;
    # here the claim is false and the evaluation must fail, not silently differ
    with pytest.raises(RuntimeError, match="incompatible dimensions"):
        output(f, u={"u": [1.0, 2.0]})
    g = L.Function(lambda u: 3.0 * u * u, [(2,)], (2,), symbolic=True)
    np.testing.assert_array_equal(output(g, u={"u": [1.0, 2.0]}), [3.0, 12.0])


@pytest.mark.parametrize("ft, expected", [(True, ALL), ("all", ALL), (False, ()), ("u1", ("u1",)),
                                          (["u0"], ("u0",))])
def test_feedthrough_declaration(ft, expected):
    f = L.Function(lambda a, b: a, [(), ()], (), ft)
    assert f.output_ports["y"].feedthrough == expected


def test_input_outside_feedthrough_may_be_missing():
    f = L.Function(lambda a, b: 2.0 * a, [(), ()], (), feedthrough=("u0",))
    num, _, _ = contexts(f, u={"u0": 1.5})
    assert f.output_ports["y"].calc(num) == 3.0


def test_function_errors():
    with pytest.raises(DeclarationError, match=r"Function 'f': the callable '<lambda>'\(a\) cannot be called as "
                                               r"fn\(u0, u1\)"):
        L.Function(lambda a: a, [(), ()], name="f")
    with pytest.raises(DeclarationError, match="unknown input 'u7'.*Did you mean"):
        L.Function(lambda a, b: a, [(), ()], (), feedthrough=("u7",))
    with pytest.raises(DeclarationError, match=r"cannot be called as fn\(u, k=\.\.\.\)"):
        L.Function(lambda u: u, [()], params={"k": 1.0})
    with pytest.raises(DeclarationError, match="fn must be callable"):
        L.Function(None, [()])
    with pytest.raises(DeclarationError, match="unknown keyword argument 'output'.*Did you mean 'output_shape'"):
        L.Function(lambda u: u, [()], output=())
    wrong = L.Function(lambda u: np.zeros(3), [()], (2,), name="w")
    num, _, _ = contexts(wrong, u={"u": 1.0})
    with pytest.raises(DeclarationError, match=r"'w': fn returned shape \(3,\), the declared shape is \(2,\)"):
        wrong.output_ports["y"].calc(num)


def test_function_without_inputs():
    f = L.Function(lambda t, xp: xp.cos(t), [], (), time=True)
    assert f.input_ports == {}
    assert output(f, t=0.3) == pytest.approx(math.cos(0.3), abs=1e-16)
