"""Diagram.plot (matplotlib, no Graphviz), its SVG/HTML reprs, to_dot, and the builder/result reprs."""

import control as ct
import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

import blocks  # noqa: E402
import blocks.library as L  # noqa: E402
from blocks.errors import DeclarationError  # noqa: E402
from blocks.plot import diagram_svg  # noqa: E402


def nested():
    pb = blocks.DiagramBuilder("plant")
    pb.add(L.TransportDelay(0.5, name="dead"))
    pb.add(L.TransferFunction(ct.tf([1.0], [1.0, 1.0]), name="lag"))
    pb.connect("dead.y", "lag.u")
    pb.export_input("dead.u", "u"); pb.export_output("lag.y", "y")
    plant = pb.build()
    b = blocks.DiagramBuilder("loop")
    b.add(L.Step(0.0, name="ref")); b.add(L.PID(1.0, 0.5, name="pid")); b.add(plant)
    b.connect("ref.y", "pid.r"); b.connect("plant.y", "pid.y"); b.connect("pid.u", "plant.u")
    return b.build()


def texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_plot_of_a_nested_diagram_expanded_and_collapsed(tmp_path):
    d = nested()
    fig = d.plot()
    labels = texts(fig)
    for name in ("ref", "pid", "dead", "lag", "plant  (diagram)"):
        assert name in labels
    boxes = [p for ax in fig.axes for p in ax.patches if isinstance(p, FancyBboxPatch)]
    assert len(boxes) == 4 + 1            # the four leaves (ShapeCasts included) and the plant frame
    fig.savefig(tmp_path / "nested.png")
    col = d.plot(expand=False)
    assert "plant" in texts(col) and "dead" not in texts(col) and "diagram (collapsed)" in texts(col)
    assert (tmp_path / "nested.png").stat().st_size > 10_000


def test_plot_of_the_paper_diagram_has_every_block_and_wire():
    from bfnn_blocks import paper_diagram
    d = paper_diagram()
    fig = d.plot()
    labels = texts(fig)
    assert all(name in labels for name in d.children)
    lines = [ln for ax in fig.axes for ln in ax.lines]
    assert len(lines) == len(d.connections)


def test_svg_html_and_dot():
    d = nested()
    svg = diagram_svg(d, engine="matplotlib")
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert "<svg" in d._repr_html_() and "blocks" in d._repr_html_()
    dot = d.to_dot()
    assert dot.startswith('digraph "loop"') and '"plant.dead"' in dot and "cluster_plant" in dot
    with pytest.raises(DeclarationError, match="engine must be"):
        diagram_svg(d, engine="png")


def test_builder_and_result_reprs():
    b = blocks.DiagramBuilder("demo")
    b.add(L.Constant(1.0, name="c")); b.add(L.Integrator(name="i")); b.connect("c.y", "i.u")
    assert repr(b) == ("<DiagramBuilder 'demo' (open): 2 blocks [c: Constant, i: Integrator], 1 wires, "
                       "inputs none, outputs none>")
    res = blocks.simulate(b.build(), 1.0, dt=0.1)
    assert "built" in repr(b)
    r = repr(res)
    assert r.startswith("Result(status='ok', 11 samples over t = [0, 1] s, solver=rk4") and "i.y ()" in r
