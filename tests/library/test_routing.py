"""Mux and Demux: concatenation order, row-major flattening, and Demux after Mux is the identity."""

import numpy as np
import pytest

from blocks.errors import DeclarationError
import blocks.library as L

from .harness import output

SHAPES = [(), (2,), (2, 3), 1]


def _values():
    rng = np.random.default_rng(3)
    return [rng.normal(size=s if isinstance(s, tuple) else (s,)) for s in SHAPES]


def test_mux_concatenates_row_major():
    m = L.Mux(SHAPES, name="m")
    assert list(m.input_ports) == ["u0", "u1", "u2", "u3"] and m.output_ports["y"].shape == (10,)
    vals = _values()
    y = output(m, u={f"u{i}": v for i, v in enumerate(vals)})
    np.testing.assert_array_equal(y, np.concatenate([np.ravel(v) for v in vals]))


def test_demux_after_mux_is_identity_on_both_backends():
    m, d = L.Mux(SHAPES), L.Demux(SHAPES)
    vals = _values()
    y = output(m, u={f"u{i}": v for i, v in enumerate(vals)})
    assert list(d.output_ports) == ["y0", "y1", "y2", "y3"]
    for i, v in enumerate(vals):
        np.testing.assert_array_equal(output(d, f"y{i}", u={"u": y}), v)


def test_counts_mean_scalars_and_single_ports_are_u_y():
    m = L.Mux(3)
    assert [p.shape for p in m.input_ports.values()] == [(), (), ()]
    np.testing.assert_array_equal(output(m, u={"u0": 1.0, "u1": 2.0, "u2": 3.0}), [1.0, 2.0, 3.0])
    d = L.Demux(2)
    assert output(d, "y1", u={"u": [5.0, 6.0]}) == 6.0
    assert list(L.Mux([4]).input_ports) == ["u"] and list(L.Demux([4]).output_ports) == ["y"]


@pytest.mark.parametrize("arg", [0, [], "ab", [(2, 2, 2)], [(-1,)], 2.5])
def test_routing_shape_errors(arg):
    for cls in (L.Mux, L.Demux):
        with pytest.raises(DeclarationError) as e:
            cls(arg, name="r")
        assert e.value.block == "r"
