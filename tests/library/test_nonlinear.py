"""Saturation: clipping, one-sided limits, the corner witness events and their guard values, errors."""

import numpy as np
import pytest

from blocks import ALL
from blocks.errors import DeclarationError, ParameterError
import blocks.library as L

from .harness import evaluate, output


def test_scalar_saturation_clips():
    s = L.Saturation(-1.0, 2.0, name="sat")
    assert s.output_ports["y"].feedthrough == ALL
    for u, y in [(-3.0, -1.0), (-1.0, -1.0), (0.5, 0.5), (2.0, 2.0), (7.0, 2.0)]:
        assert output(s, u={"u": u}) == y


def test_vector_limits_per_element():
    s = L.Saturation([-1.0, 0.0, -5.0], [1.0, 0.5, 5.0])
    np.testing.assert_array_equal(output(s, u={"u": [3.0, -2.0, 1.0]}), [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(output(s, u={"u": [3.0, -2.0, 1.0]}, p={"upper": [2.0, 2.0, 0.5]}),
                                  [2.0, 0.0, 0.5])


def test_corner_events_are_witnesses_with_the_right_guards():
    s = L.Saturation([-1.0, -2.0], 3.0, name="sat")
    names = [e.name for e in s.events]
    assert names == ["lower[0]", "upper[0]", "lower[1]", "upper[1]"]
    assert all(e.direction == 0 and e.reset is None and not e.terminal for e in s.events)
    u = np.array([0.25, 2.5])
    guards = {e.name: float(evaluate(s, e.guard, (), u={"u": u})) for e in s.events}
    assert guards == {"lower[0]": 0.25 + 1.0, "upper[0]": 0.25 - 3.0, "lower[1]": 2.5 + 2.0, "upper[1]": 2.5 - 3.0}
    # each guard is zero exactly at its corner
    at_corner = np.array([-1.0, 3.0])
    assert float(evaluate(s, s.events[0].guard, (), u={"u": at_corner})) == 0.0
    assert float(evaluate(s, s.events[3].guard, (), u={"u": at_corner})) == 0.0


def test_scalar_event_names_and_matrix_shape():
    assert [e.name for e in L.Saturation(0.0, 1.0).events] == ["lower", "upper"]
    m = L.Saturation(-1.0, 1.0, shape=(2, 2))
    assert m.events[2].name == "lower[0,1]"
    u = np.array([[0.0, 4.0], [-4.0, 0.5]])
    np.testing.assert_array_equal(output(m, u={"u": u}), [[0.0, 1.0], [-1.0, 0.5]])
    assert float(evaluate(m, m.events[3].guard, (), u={"u": u})) == 4.0 - 1.0


def test_one_sided_saturation():
    hi = L.Saturation(None, 1.0)
    assert list(hi.parameters) == ["upper"] and [e.name for e in hi.events] == ["upper"]
    assert output(hi, u={"u": -100.0}) == -100.0 and output(hi, u={"u": 3.0}) == 1.0
    lo = L.Saturation(0.0, None, shape=2)
    np.testing.assert_array_equal(output(lo, u={"u": [-1.0, 9.0]}), [0.0, 9.0])


def test_saturation_errors():
    with pytest.raises(ParameterError, match=r"'sat': lower must be <= upper element-wise, but lower\[1\] = 3 > upper\[1\] = 2") as e:
        L.Saturation([0.0, 3.0], 2.0, name="sat")
    assert (e.value.block, e.value.parameter) == ("sat", "lower")
    s = L.Saturation(-1.0, 1.0, name="s")
    with pytest.raises(ParameterError, match="lower must be <= upper"):
        s.check_parameters({"lower": np.array(2.0), "upper": np.array(1.0)})
    with pytest.raises(DeclarationError, match="both None"):
        L.Saturation(None, None)
    with pytest.raises(ParameterError, match="upper must be finite"):
        L.Saturation(0.0, np.inf)
    with pytest.raises(ParameterError, match="does not fit"):
        L.Saturation([0.0, 1.0], 2.0, shape=3)
    with pytest.raises(DeclarationError, match="unknown keyword argument 'upper_limit'"):
        L.Saturation(0.0, upper_limit=1.0)


def test_saturation_propagates_nan_on_numpy_so_the_simulator_can_report_it():
    from .harness import contexts
    for s in (L.Saturation(-1.0, 1.0), L.Saturation([-1.0, -1.0], 1.0)):
        num, _, _ = contexts(s, u={"u": np.full(s.input_ports["u"].shape, np.nan)})
        assert np.all(np.isnan(s.output_ports["y"].calc(num)))
