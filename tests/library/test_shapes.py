"""Shapes that infer themselves (blocks.shapes): groups joined by wires, fixed shapes, scalar/(1,) casts, conflicts."""

import control as ct
import numpy as np
import pytest

import blocks
from blocks.errors import ShapeMismatchError
from blocks.shapes import ShapeCast
import blocks.library as L


def test_siso_loop_without_shape_arguments_matches_python_control():
    # r -> Sum(+-) -> Gain -> TF -> y, fed back: Sum and Gain take (1,) from the transfer function
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, name="r"))
    b.add(L.Sum("+-", name="e"))
    b.add(L.Gain(4.0, name="k"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 2.0, 1.0]), name="p"))
    b.connect("r.y", "e.u0"); b.connect("p.y", "e.u1"); b.connect("e.y", "k.u"); b.connect("k.y", "p.u")
    d = b.build()
    assert d.children["e"].input_ports["u0"].shape == (1,) and d.children["k"].output_ports["y"].shape == (1,)
    assert d.children["r"].output_ports["y"].shape == (1,)
    assert not any(isinstance(c, ShapeCast) for c in d.children.values())
    res = blocks.simulate(d, 5.0, solver="rk45", rtol=1e-10, atol=1e-12, record_dt=0.1)
    truth = ct.step_response(ct.feedback(4.0 * ct.tf([1.0], [1.0, 2.0, 1.0])), res.t).outputs
    np.testing.assert_allclose(res["p.y"][:, 0], truth, atol=1e-8)


def test_a_fixed_scalar_into_a_siso_port_gets_a_cast():
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 0.0]), name="p"))     # integrator of t: t^2/2
    b.add(L.Integrator(name="q"))                                         # integrator of p.y: t^3/6
    b.connect("c.y", "p.u"); b.connect("p.y", "q.u")
    d = b.build()
    assert isinstance(d.children["p_u_cast"], ShapeCast)
    assert d.children["q"].state_shape == (1,)
    res = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2)
    assert res["p.y"][-1, 0] == pytest.approx(2.0, rel=1e-9)
    assert res["q.y"][-1, 0] == pytest.approx(8 / 6, rel=1e-9)
    f = blocks.simulate(d, 2.0, solver="rk4", dt=1e-2, fused=True)
    np.testing.assert_allclose(f["q.y"], res["q.y"], rtol=0, atol=1e-12)


def test_vector_shape_flows_through_a_chain_and_unwired_groups_stay_scalar():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0, 2.0, 3.0], name="c"))
    b.add(L.Gain(2.0, name="g"))
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Sum("+", name="lonely_in"))
    b.add(L.Constant(5.0, name="five"))
    b.connect("c.y", "g.u"); b.connect("g.y", "i.u"); b.connect("five.y", "lonely_in.u")
    d = b.build()
    assert d.children["i"].state_shape == (3,) and d.children["lonely_in"].output_ports["y"].shape == ()
    res = blocks.simulate(d, 1.0, solver="rk4", dt=0.1)
    np.testing.assert_allclose(res["i.y"][-1], [3.0, 5.0, 7.0], atol=1e-12)


def test_conflicting_shapes_name_both_ports():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0, 2.0], name="two"))
    b.add(L.Constant(np.eye(2), name="mat"))
    b.add(L.Sum("++", name="s"))
    b.add(L.Gain(3.0, name="g"))
    b.connect("two.y", "s.u0"); b.connect("s.y", "g.u"); b.connect("mat.y", "s.u1")
    with pytest.raises(ShapeMismatchError) as e:
        b.build()
    msg = str(e.value)
    assert "two.y" in msg and "mat.y" in msg and "(2,)" in msg and "(2, 2)" in msg and e.value.block == "s"


def test_fixed_to_fixed_mismatch_is_still_the_builder_error():
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0, 2.0], name="two"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="p"))
    b.connect("two.y", "p.u")
    with pytest.raises(ShapeMismatchError, match=r"two\.y.*\(2,\).*p\.u.*\(1,\)"):
        b.build()


def test_explicit_shape_is_not_overridden():
    g = L.Gain(2.0, shape=(2,), name="g")
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0, 2.0, 3.0], name="c")); b.add(g)
    b.connect("c.y", "g.u")
    with pytest.raises(ShapeMismatchError, match="g.u"):
        b.build()


def test_inserted_casts_are_left_out_of_the_default_recording():
    b = blocks.DiagramBuilder()
    b.add(L.Clock(name="c"))
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 0.0]), name="p"))
    b.connect("c.y", "p.u")
    d = b.build()
    res = blocks.simulate(d, 0.5, solver="rk4", dt=0.1)
    assert "p_u_cast.y" not in res.signals and {"c.y", "p.y"} <= set(res.signals)
    np.testing.assert_allclose(blocks.simulate(d, 0.5, solver="rk4", dt=0.1, record=["p_u_cast.y"])["p_u_cast.y"][:, 0],
                               res["c.y"], atol=1e-15)
