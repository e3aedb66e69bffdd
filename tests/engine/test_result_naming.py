"""Result files and views of matrix signals: a CSV any reader parses (quoted ``c.y[0,1]``), one naming of
components in the CSV and the plot legend, and a notebook view with signals, shapes, status and settings."""

from __future__ import annotations

import csv

import numpy as np

import blocks
from blocks import library as L


def matrix_run():
    b = blocks.DiagramBuilder()
    b.add(L.Constant(np.arange(6.0).reshape(2, 3), name="c"))
    b.add(L.Integrator(shape=(2, 3), name="m"))
    b.add(L.Sine(1.0, 2.0, name="s"))
    b.connect("c.y", "m.u")
    return blocks.simulate(b.build(), 0.5, dt=0.05)


def test_matrix_signals_round_trip_through_a_csv_reader(tmp_path):
    res = matrix_run()
    res.to_csv(tmp_path / "run.csv")
    with open(tmp_path / "run.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert {len(r) for r in rows} == {1 + 6 + 6 + 1}  # t, c.y (2x3), m.y (2x3), s.y: as many names as values
    assert header[:4] == ["t", "c.y[0,0]", "c.y[0,1]", "c.y[0,2]"] and header[-1] == "s.y"
    data = np.array(body, dtype=float)
    np.testing.assert_array_equal(data[:, 0], res.t)
    col = header.index("m.y[1,0]")
    np.testing.assert_array_equal(data[:, col], res["m.y"][:, 1, 0])  # exactly the value the name says
    np.testing.assert_allclose(data[-1, col], 3.0 * 0.5, rtol=1e-12)  # m.y[1,0] integrates c[1,0] = 3


def test_the_plot_legend_names_components_as_the_csv_does():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = matrix_run()
    ax = res.plot(["m.y", "s.y"])
    labels = [line.get_label() for line in ax.lines]
    names, _ = res.columns()
    assert labels == [n for n in names if n.startswith(("m.y", "s.y"))]
    assert "m.y[1,0]" in labels and "m.y[3]" not in labels
    line = ax.lines[labels.index("m.y[1,0]")]
    np.testing.assert_array_equal(line.get_ydata(), res["m.y"][:, 1, 0])
    plt.close(ax.figure)


def test_result_views_show_signals_shapes_status_and_settings():
    res = matrix_run()
    text = repr(res)
    assert "status='ok'" in text and "m.y (2, 3)" in text and "s.y ()" in text and "dt=0.05" in text
    page = res._repr_html_()
    for piece in ("ok", "rk4", "dt = 0.05", "<code>m.y</code>", "(2, 3)", "steps = 10"):
        assert piece in page, piece
