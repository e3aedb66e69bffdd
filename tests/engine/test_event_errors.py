"""A terminal event that stands for a typed failure raises that type on every path; Result states are fields."""

import dataclasses

import numpy as np
import pytest

import blocks
from blocks import errors as E
from blocks import library as L


class TankFull(E.BlocksError):
    """A failure with a type of its own (as a library would define it)."""


class Tank(blocks.Block):
    """dh/dt = q: the level h(t) = q t reaches the rim at t = rim / q."""

    def __init__(self, q=2.0, rim=1.0, *, error_type=TankFull, name="tank"):
        super().__init__(name)
        self.declare_state((), initial=0.0)
        self.declare_parameter("q", q)
        self.declare_parameter("rim", rim)
        self.declare_output("h", (), lambda c: c.x, feedthrough=())
        self.declare_event("full", lambda c: c.p["rim"] - c.x, direction=-1, error="the tank overflows",
                           error_type=error_type)

    def derivatives(self, ctx):
        return ctx.p["q"]


def tank(**kw):
    b = blocks.DiagramBuilder()
    b.add(Tank(**kw))
    return b.build()


@pytest.mark.parametrize("path", ["interpreted", "fused", "batch"])
def test_a_terminal_event_raises_the_error_type_it_declares(path):
    d = tank()
    run = {"interpreted": lambda: blocks.simulate(d, 1.0, dt=1e-2),
           "fused": lambda: blocks.simulate(d, 1.0, dt=1e-2, fused=True)}
    if path == "batch":
        (err,) = blocks.batch_simulate(d, [{}], 1.0, dt=1e-2, simd=False)
    else:
        with pytest.raises(TankFull) as ei:
            run[path]()
        err = ei.value
    assert type(err) is TankFull and err.block == "tank" and "the tank overflows" in str(err)
    assert abs(err.time - 0.5) <= 1e-2 and err.result.status == "error"   # rim / q = 0.5 s


def test_the_default_type_is_terminal_event_error_and_bad_types_are_refused():
    with pytest.raises(E.TerminalEventError):
        blocks.simulate(tank(error_type=None), 1.0, dt=1e-2, fused=True)
    with pytest.raises(E.DeclarationError, match="error_type must be a subclass of blocks.errors.BlocksError"):
        Tank(error_type=ValueError)


def test_recorded_states_are_declared_fields_saved_and_loaded(tmp_path):
    assert {"x", "z"} <= {f.name for f in dataclasses.fields(blocks.Result)}
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Gain(-1.0, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    d = b.build()
    plain = blocks.simulate(d, 0.1, dt=1e-2)
    assert plain.x is None and plain.z is None
    for fused in (False, True):
        res = blocks.simulate(d, 0.1, dt=1e-2, record_states=True, fused=fused)
        np.testing.assert_allclose(res.x[:, 0], np.exp(-res.t), rtol=1e-8)
        back = blocks.Result.from_npz(res.to_npz(tmp_path / f"run{fused}.npz"))
        np.testing.assert_array_equal(back.x, res.x)
        np.testing.assert_array_equal(back.z, res.z)
        assert back.z.shape == (len(res.t), 0)
    assert blocks.Result.from_npz(plain.to_npz(tmp_path / "plain.npz")).x is None
