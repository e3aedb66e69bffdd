"""ZeroOrderHold: sampling declaration, held output, no feedthrough, errors."""

import numpy as np
import pytest

from blocks.errors import DeclarationError, ParameterError
import blocks.library as L

from .harness import contexts, evaluate, output


def test_zoh_declares_its_sampling_and_holds():
    h = L.ZeroOrderHold(0.1, shape=2, name="h")
    (up,) = h.periodic_updates
    assert (up.period, up.offset) == (0.1, 0.0)
    assert h.output_ports["y"].feedthrough == () and h.discrete_state_shape == (2,)
    np.testing.assert_array_equal(h.initial_discrete_state({"initial": np.zeros(2)}), [0.0, 0.0])
    u, z = np.array([1.5, -2.0]), np.array([7.0, 8.0])
    np.testing.assert_array_equal(evaluate(h, up.update, (2,), z=z, u={"u": u}), u)  # sample: z <- u
    np.testing.assert_array_equal(output(h, z=z, u={"u": u}), z)  # output: the held value, not u


def test_zoh_update_returns_a_fresh_array():
    h = L.ZeroOrderHold(0.5, shape=3)
    num, _, _ = contexts(h, z=np.zeros(3), u={"u": [1.0, 2.0, 3.0]})
    new = h.periodic_updates[0].update(num)
    num.u["u"][:] = -1.0  # the simulator may overwrite its input buffer later
    np.testing.assert_array_equal(new, [1.0, 2.0, 3.0])


def test_zoh_offset_and_initial():
    h = L.ZeroOrderHold(0.2, offset=0.05, initial=[1.0, 2.0])
    assert h.periodic_updates[0].offset == 0.05
    np.testing.assert_array_equal(h.initial_discrete_state({"initial": np.array([1.0, 2.0])}), [1.0, 2.0])


@pytest.mark.parametrize("kwargs, match", [
    ({"period": -0.1}, "period must be > 0"),
    ({"period": 0.0}, "period must be > 0"),
    ({"period": np.inf}, "period must be > 0"),
    ({"period": "fast"}, "period must be a number of seconds"),
    ({"period": 0.1, "offset": -1.0}, "offset must be >= 0"),
])
def test_zoh_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match) as e:
        L.ZeroOrderHold(name="zoh", **kwargs)
    assert e.value.block == "zoh" and e.value.parameter in kwargs


def test_zoh_unknown_keyword():
    with pytest.raises(DeclarationError, match="unknown keyword argument 'ofset'. Did you mean 'offset'.*Accepted keywords: period"):
        L.ZeroOrderHold(0.1, ofset=0.0)
