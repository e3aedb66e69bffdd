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
    assert len(boxes) == 4 + 1            # the four leaves and the plant frame (no ShapeCast is drawn)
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
    casts = [n for n, c in d.children.items() if type(c).__name__ == "ShapeCast"]
    assert len(lines) == len(d.connections) - len(casts)  # a wire through a hidden ShapeCast is drawn once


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


import os  # noqa: E402
import sys  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _layout_diagrams import filter_bank, ten_block_loop  # noqa: E402


def leaf_boxes(fig):
    """(x, y, w, h) of every block's box (not the dashed frames of expanded subdiagrams)."""
    return [(p.get_x(), p.get_y(), p.get_width(), p.get_height()) for ax in fig.axes for p in ax.patches
            if isinstance(p, FancyBboxPatch) and p.get_zorder() >= 2]


def segments(fig):
    """Every straight piece of every drawn wire: ((x0, y0), (x1, y1))."""
    out = []
    for ax in fig.axes:
        for ln in ax.lines:
            xs, ys = ln.get_xdata(), ln.get_ydata()
            out += [((xs[i], ys[i]), (xs[i + 1], ys[i + 1])) for i in range(len(xs) - 1)]
    return out


def crosses(seg, box, eps=0.02) -> bool:
    """Whether an axis-parallel segment enters a box's interior (touching its edge at a port does not count)."""
    (x0, y0), (x1, y1) = seg
    bx, by, w, h = box
    lo_x, hi_x, lo_y, hi_y = bx + eps, bx + w - eps, by + eps, by + h - eps
    if abs(y0 - y1) < 1e-12:   # horizontal
        return lo_y < y0 < hi_y and min(x0, x1) < hi_x and max(x0, x1) > lo_x
    assert abs(x0 - x1) < 1e-12, "wires are drawn of horizontal and vertical pieces"
    return lo_x < x0 < hi_x and min(y0, y1) < hi_y and max(y0, y1) > lo_y


def make(name):
    from bfnn_blocks import paper_diagram
    return {"paper": paper_diagram, "nested": nested, "ten": ten_block_loop, "thirty": filter_bank,
            "forty": lambda: filter_bank(40), "three": three_blocks}[name]()


def three_blocks():
    b = blocks.DiagramBuilder("three")
    b.add(L.Step(0.0, name="ref")); b.add(L.Gain(2.0, name="k")); b.add(L.Integrator(name="plant"))
    b.connect("ref.y", "k.u"); b.connect("k.y", "plant.u")
    return b.build()


@pytest.mark.parametrize("name", ["three", "ten", "thirty", "forty", "paper", "nested"])
def test_no_wire_passes_behind_a_block(name):
    import matplotlib.pyplot as plt
    d = make(name)
    fig = d.plot()
    boxes, segs = leaf_boxes(fig), segments(fig)
    assert segs and boxes
    bad = [(s, b) for s in segs for b in boxes if crosses(s, b)]
    assert not bad, bad[:3]
    # readable from 3 to 40 blocks: the same scale for all, bands of at most six columns, nothing gigantic
    w, h = fig.get_size_inches()
    assert w <= 26 and h <= 30, (w, h)
    plt.close(fig)


def test_the_crossing_check_sees_a_wire_behind_a_block():
    """The check itself: a horizontal through a box is caught, one that ends at its edge (a port) is not."""
    box = (1.0, 1.0, 2.0, 1.0)
    assert crosses(((0.0, 1.5), (4.0, 1.5)), box) and crosses(((2.0, 0.0), (2.0, 3.0)), box)
    assert not crosses(((0.0, 1.5), (1.0, 1.5)), box) and not crosses(((0.0, 2.5), (4.0, 2.5)), box)


def test_a_ten_block_loop_folds_into_bands_and_hides_shape_casts():
    import matplotlib.pyplot as plt
    d = ten_block_loop()
    fig = d.plot()
    w, h = fig.get_size_inches()
    assert w < 18 and h > 3.5  # two bands of five columns, not one row 36 inches wide
    plt.close(fig)
    b = blocks.DiagramBuilder("cast")
    b.add(L.Constant(1.0, name="c")); b.add(L.Mux([(), ()], name="m")); b.add(L.Demux([1, 1], name="s"))
    b.add(L.Gain(2.0, shape=(), name="g"))
    b.connect("c.y", "m.u0"); b.connect("c.y", "m.u1"); b.connect("m.y", "s.u"); b.connect("s.y0", "g.u")
    d = b.build()
    casts = [n for n, c in d.children.items() if type(c).__name__ == "ShapeCast"]
    assert casts  # build() put one between Demux's (1,) output and the Gain's scalar input
    fig = d.plot()
    assert not set(casts) & set(texts(fig)) and fig.axes[0].get_title() == "diagram 'cast': 4 blocks"
    plt.close(fig)
