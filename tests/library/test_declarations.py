"""Declared blocks: the feedthrough base, checks with generated messages, keywords checked by the Block base,
shapes inferred by constructing the block of the resolved shape."""

import pickle

import numpy as np
import pytest

import blocks
import blocks.library as L
from blocks.checks import at_least, in_range, integer, ordered
from blocks.errors import DeclarationError, ParameterError
from blocks.library.feedthrough import FeedthroughBlock, Param


class Affine(FeedthroughBlock):
    """``y = a u + b``.

    Parameters
    ----------
    a, b : array_like
        Slope and offset.
    shape, name
        As for every shaped block.
    """

    def __init__(self, a=1.0, b=0.0, *, shape=None, name=None):
        super().__init__(shape=shape, name=name, _parameters={"a": Param(a, "slope", at_least(0.5)),
                                                              "b": Param(b, "offset")})

    def calc(self, ctx):
        return ctx.p["a"] * ctx.u["u"] + ctx.p["b"]


def test_a_feedthrough_subclass_takes_its_shape_from_the_wiring_and_runs_on_every_path():
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 2.0, bias=[0.0, 1.0, 2.0], name="s"))
    added = b.add(Affine(3.0, -1.0, name="f"))
    b.connect("s.y", "f.u")
    d = b.build()
    assert d.children["f"].output_ports["y"].shape == (3,) and d.children["f"].parameters["a"].shape == (3,)
    assert added.output_ports["y"].shape == () and d.children["f"] is not added   # the added block is unchanged
    assert d.children["f"].sample_time.kind == "inherited"      # resolved on the port graph (continuous here)
    a = blocks.simulate(d, 1.0, solver="rk4", dt=0.01)
    f = blocks.simulate(d, 1.0, solver="rk4", dt=0.01, fused=True)
    truth = 3.0 * (np.sin(2.0 * a.t)[:, None] + [0.0, 1.0, 2.0]) - 1.0
    np.testing.assert_allclose(a["f.y"], truth, atol=1e-13)
    np.testing.assert_allclose(f["f.y"], truth, atol=1e-12)
    pickle.loads(pickle.dumps(d))


def test_unknown_keywords_are_refused_by_the_base_with_a_suggestion():
    with pytest.raises(DeclarationError, match=r"Abs 'a': unknown keyword argument 'shap'\. Did you mean 'shape'"):
        L.Abs(shap=2, name="a")
    with pytest.raises(DeclarationError, match=r"Affine 'f': unknown keyword argument 'c'.*Accepted keywords: a, b, "
                                               r"shape, name"):
        Affine(c=1.0, name="f")

    class Forwarding(Affine):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)

    with pytest.raises(DeclarationError, match="Forwarding 'g': unknown keyword argument 'aa'"):
        Forwarding(aa=2.0, name="g")


def test_checks_write_their_messages():
    with pytest.raises(ParameterError, match=r"parameter 'a' must be >= 0\.5, got 0\.1"):
        Affine(0.1)
    assert in_range(0, 1, high_open=True)(np.array(1.0)) == "must be in [0, 1)"
    assert integer(np.array([1.0, 2.0])) is None
    rel = ordered("lo", "mid", "hi", strict=True)
    assert rel({"lo": np.array(0.0), "mid": np.array([1.0, 2.0]), "hi": np.array([3.0, 2.0])}) == \
        "mid must be < hi element-wise, but mid[1] = 2 >= hi[1] = 2"
    sat = L.Saturation(-1.0, 1.0, name="s")
    d = blocks.DiagramBuilder()
    d.add(sat); d.add(L.Constant(0.0, name="c")); d.connect("c.y", "s.u")
    ctx = d.build().create_context()
    with pytest.raises(ParameterError, match="lower must be <= upper") as e:
        ctx.set_parameter("s.lower", 2.0)
    assert e.value.parameter == "lower"


def test_a_block_that_infers_its_shape_needs_a_shape_keyword():
    class Fixed(L.Gain):
        def __init__(self, *, name=None):
            super().__init__(2.0, name=name)

    with pytest.raises(DeclarationError, match="constructor takes no shape="):
        Fixed(name="k")
