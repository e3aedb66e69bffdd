"""Sources: Constant, Step, Sine, Clock, FromFunction on numpy and CasADi against direct formulas."""

import math

import numpy as np
import pytest

from blocks.errors import DeclarationError, ParameterError
import blocks.library as L

from .harness import evaluate, output


@pytest.mark.parametrize("value", [2.5, [1.0, -2.0, 3.0], [[1.0, 2.0], [3.0, 4.0]]])
def test_constant_outputs_its_value(value):
    c = L.Constant(value, name="c")
    assert c.input_ports == {} and c.output_ports["y"].feedthrough == ()
    np.testing.assert_array_equal(output(c), np.asarray(value))
    # an overridden parameter is what the output follows (values live in the context)
    np.testing.assert_array_equal(output(c, p={"value": np.asarray(value) * 0 + 7.0}), np.full(np.shape(value), 7.0))


def test_step_is_right_continuous_and_declares_its_witness():
    s = L.Step(step_time=0.5, initial=[1.0, -1.0], final=[3.0, 2.0], name="s")
    assert s.output_ports["y"].shape == (2,)
    np.testing.assert_array_equal(output(s, t=0.25), [1.0, -1.0])
    np.testing.assert_array_equal(output(s, t=0.5), [3.0, 2.0])
    np.testing.assert_array_equal(output(s, t=2.0), [3.0, 2.0])
    (ev,) = s.events
    assert (ev.name, ev.direction, ev.reset, ev.terminal) == ("step", 1, None, False)
    for t in (0.1, 0.5, 1.7):
        assert evaluate(s, ev.guard, (), t=t) == pytest.approx(t - 0.5, abs=1e-15)


def test_step_defaults_and_broadcast():
    s = L.Step(shape=3)
    np.testing.assert_array_equal(output(s, t=0.999), np.zeros(3))
    np.testing.assert_array_equal(output(s, t=1.0), np.ones(3))


def test_sine_matches_the_formula_in_rad_per_s():
    amp, w, ph, b = np.array([1.5, 2.0]), np.array([3.0, 0.5]), np.array([0.2, -1.0]), np.array([0.1, 4.0])
    s = L.Sine(amp, w, ph, b, name="s")
    for t in (0.0, 0.3, 2.9, 11.0):
        expected = [amp[i] * math.sin(w[i] * t + ph[i]) + b[i] for i in range(2)]
        np.testing.assert_allclose(output(s, t=t), expected, rtol=0, atol=1e-15)


def test_sine_period_is_two_pi_over_frequency():
    s = L.Sine(frequency=2 * math.pi)  # 1 Hz
    assert output(s, t=0.25) == pytest.approx(1.0, abs=1e-15)
    assert output(s, t=1.25) == pytest.approx(1.0, abs=1e-14)


def test_clock_is_time():
    c = L.Clock()
    assert output(c, t=3.25) == 3.25


def test_from_function_numeric_only_by_default():
    f = L.FromFunction(lambda t: [np.sin(t), t ** 2], shape=2, name="f")
    assert f.symbolic is False
    from .harness import contexts
    num, _, _ = contexts(f, t=0.7)
    np.testing.assert_allclose(f.output_ports["y"].calc(num), [math.sin(0.7), 0.49], rtol=0, atol=1e-16)


def test_from_function_with_xp_is_symbolic_and_gets_params():
    def fn(t, xp, gain):
        return xp.stack([gain * xp.sin(t), gain * t])
    f = L.FromFunction(fn, (2,), params={"gain": 3.0})
    assert f.symbolic is True and "gain" in f.parameters
    np.testing.assert_allclose(output(f, t=0.4), [3 * math.sin(0.4), 1.2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(output(f, t=0.4, p={"gain": -1.0}), [-math.sin(0.4), -0.4], rtol=0, atol=1e-15)


def test_from_function_symbolic_override_and_reshape():
    f = L.FromFunction(lambda t: 2.0 * t, symbolic=True)
    assert f.symbolic is True
    assert output(f, t=1.5) == 3.0
    g = L.FromFunction(lambda t: [[t, 2 * t]], shape=(2,))  # same size, reshaped
    from .harness import contexts
    num, _, _ = contexts(g, t=1.0)
    np.testing.assert_array_equal(g.output_ports["y"].calc(num), [1.0, 2.0])


def test_from_function_errors_name_the_block():
    from .harness import contexts
    bad = L.FromFunction(lambda t: [t, t, t], shape=2, name="bad")
    num, _, _ = contexts(bad, t=1.0)
    with pytest.raises(DeclarationError, match=r"'bad'.*returned shape \(3,\).*declared shape is \(2,\)"):
        bad.output_ports["y"].calc(num)
    with pytest.raises(DeclarationError, match="fn must be callable"):
        L.FromFunction(3.0, name="f")
    with pytest.raises(DeclarationError, match=r"'f2'.*cannot be called as fn\(t\)"):
        L.FromFunction(lambda: 1.0, name="f2")


def test_source_argument_errors():
    with pytest.raises(DeclarationError, match=r"Sine 's': unknown keyword argument 'amplitud'.*Did you mean 'amplitude'") as e:
        L.Sine(amplitud=2.0, name="s")
    assert e.value.block == "s"
    with pytest.raises(ParameterError, match="step_time must be a scalar") as e:
        L.Step(step_time=[1.0, 2.0], name="st")
    assert (e.value.block, e.value.parameter) == ("st", "step_time")
    with pytest.raises(ParameterError, match="do not broadcast"):
        L.Step(initial=[1.0, 2.0], final=[1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="frequency must be finite"):
        L.Sine(frequency=np.inf)
    with pytest.raises(ParameterError, match="value must be numeric"):
        L.Constant("one")
    with pytest.raises(DeclarationError, match="more than 2 dimensions"):
        L.Constant(np.zeros((2, 2, 2)))
