"""blocks.sweep: grids, analytic values, failed runs as rows, executors agreeing, the CSV table."""

from __future__ import annotations

import math

import numpy as np
import pytest

import blocks
from blocks.errors import ParameterError, SolverConfigError, SymbolicUnsupportedError
from blocks.sweeps.executors import SweepTable, expand_grid, sweep

import sweep_models as M

LAG_KW = dict(metrics=M.lag_metrics, t_final=2.0, simulate_kwargs={"dt": 1e-2, "record": ["lag.y"]},
              progress=False)
# a = -1 breaks the declared check (ParameterError); a = 1e5 makes RK4 with h = 10 ms diverge (NonFiniteError)
LAG_GRID = {"lag.a": [0.5, 2.0, -1.0, 1e5], "lag.b": [1.0, 3.0]}


def test_grid_cartesian_product_last_name_fastest():
    pts = expand_grid({"a": [1, 2], "b": [10, 20, 30]})
    assert pts == [{"a": a, "b": b} for a in (1, 2) for b in (10, 20, 30)]
    assert expand_grid([{"x": 1}, {"x": 2}]) == [{"x": 1}, {"x": 2}]


@pytest.mark.parametrize("grid, word", [({"a": []}, "no values"), ({"a": 3.0}, "must be a list"),
                                        ([{"a": 1}, {"b": 2}], "same names"), (42, "dict of lists")])
def test_grid_errors_are_typed(grid, word):
    with pytest.raises(ParameterError, match=word):
        expand_grid(grid)


def test_serial_sweep_matches_analytic_solution_and_keeps_failed_runs():
    table = sweep(M.lag_diagram, LAG_GRID, **LAG_KW)
    assert len(table) == 8 and [r["run"] for r in table.rows] == list(range(8))
    by = {(r["lag.a"], r["lag.b"]): r for r in table.rows}
    for a in (0.5, 2.0):
        for b in (1.0, 3.0):
            row = by[(a, b)]
            assert row["status"] == "ok" and row["error"] == ""
            # RK4 with h = 10 ms: global error ~ (a h)^4, below 1e-8 here
            assert row["y_final"] == pytest.approx(M.lag_exact(a, b, 2.0), rel=1e-8)
            assert row["runtime_s"] > 0
    for b in (1.0, 3.0):
        bad = by[(-1.0, b)]
        assert bad["status"] == "error" and bad["error"].startswith("ParameterError")
        assert "'a'" in bad["error"] and "y_final" not in bad
        div = by[(1e5, b)]
        assert div["status"] == "error" and div["error"].startswith("NonFiniteError")
    assert len(table.ok) == 4 and len(table.failed) == 4
    col = table.column("y_final")
    assert np.isnan(col[[4, 5, 6, 7]]).all() and np.isfinite(col[:4]).all()


def test_batch_path_failed_runs_are_rows_too():
    table = sweep(M.lag_diagram, LAG_GRID, executor="batch", **LAG_KW)
    status = [(r["status"], r["error"].split(":")[0]) for r in table.rows]
    assert status == [("ok", "")] * 4 + [("error", "ParameterError")] * 2 + [("error", "NonFiniteError")] * 2
    for r in table.ok:
        assert r["y_final"] == pytest.approx(M.lag_exact(r["lag.a"], r["lag.b"], 2.0), rel=1e-8)


def test_factory_builds_once_per_process_and_factory_arguments_are_passed():
    before = M.BUILDS["count"]
    table = sweep(M.lag_diagram, {"lag.a": [1.0, 2.0, 3.0]}, metrics=M.build_count, t_final=0.1,
                  simulate_kwargs={"dt": 1e-2}, progress=False)
    assert M.BUILDS["count"] - before <= 1  # none if an earlier test already built this diagram here
    assert len(set(table.column("builds"))) == 1
    # a name without a dot is a factory argument: one diagram per distinct value
    t2 = sweep(M.lag_diagram, {"name": ["p", "q"]}, metrics=lambda r: {"n": float(len(r.params))}, t_final=0.1,
               simulate_kwargs={"dt": 1e-2}, progress=False)
    assert [r["status"] for r in t2.rows] == ["ok", "ok"]
    assert sorted(t2.rows[0]) == sorted(["run", "name", "status", "error", "runtime_s", "n"])


def test_processes_build_once_per_worker():
    table = sweep(M.lag_diagram, {"lag.a": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}, metrics=M.build_count, t_final=0.1,
                  simulate_kwargs={"dt": 1e-2}, progress=False, executor="processes", workers=2)
    assert all(r["status"] == "ok" for r in table.rows)
    assert set(table.column("builds")) == {1.0}  # every worker built the diagram exactly once
    assert len(set(table.column("pid"))) <= 2


def test_links_set_several_parameters():
    table = sweep(M.lag_diagram, {"both": [2.0]}, links={"both": ["lag.a", "lag.b"]}, **LAG_KW)
    assert table.rows[0]["y_final"] == pytest.approx(M.lag_exact(2.0, 2.0, 2.0), rel=1e-8)


def test_misuse_is_a_typed_error():
    with pytest.raises(SolverConfigError, match="unknown keyword 'dtt'.*Did you mean 'dt'"):
        sweep(M.lag_diagram, {"lag.a": [1.0]}, metrics=M.lag_metrics, t_final=1.0, simulate_kwargs={"dtt": 1e-3})
    with pytest.raises(ParameterError, match="module-level function"):
        sweep(lambda: M.lag_diagram(), {"lag.a": [1.0]}, metrics=M.lag_metrics, t_final=1.0, executor="processes")
    with pytest.raises(ParameterError, match="unknown sweep executor 'threads'"):
        sweep(M.lag_diagram, {"lag.a": [1.0]}, metrics=M.lag_metrics, t_final=1.0, executor="threads")
    with pytest.raises(SolverConfigError, match="batch executor does not take simulate keyword 'rtol'"):
        sweep(M.lag_diagram, {"lag.a": [1.0]}, metrics=M.lag_metrics, t_final=1.0, executor="batch",
              simulate_kwargs={"rtol": 1e-3}, progress=False)


def test_batch_refuses_numeric_only_blocks():
    def numeric_diagram():
        b = blocks.DiagramBuilder("num")
        lag = M.Lag()
        lag.symbolic = False
        b.add(lag)
        return b.build()
    with pytest.raises(SymbolicUnsupportedError, match="numeric-only"):
        sweep(numeric_diagram, {"lag.a": [1.0]}, metrics=M.lag_metrics, t_final=0.1, executor="batch",
              progress=False)


def test_metric_failure_is_a_row():
    def metrics(res):
        if res.params["lag.a"] > 1.5:
            raise RuntimeError("metric exploded")
        return {"m": 1.0}
    table = sweep(M.lag_diagram, {"lag.a": [1.0, 2.0]}, metrics=metrics, t_final=0.1,
                  simulate_kwargs={"dt": 1e-2}, progress=False)
    assert table.rows[0]["status"] == "ok" and table.rows[0]["m"] == 1.0
    assert table.rows[1]["status"] == "error" and "RuntimeError: metric exploded" in table.rows[1]["error"]


def test_csv_round_trip_is_exact(tmp_path):
    table = sweep(M.lag_diagram, LAG_GRID, out=tmp_path / "t.csv", **LAG_KW)
    back = SweepTable.from_csv(tmp_path / "t.csv")
    assert back.param_names == ["lag.a", "lag.b"] and back.metric_names == ["y_final", "y_mean"]
    assert back.rows == table.rows  # floats written with 17 digits read back bit for bit
    assert back.to_dicts() == table.to_dicts()
    # awkward cells: commas, quotes and newlines in error text, vector parameter values
    t = SweepTable(["p.v"], ["m"], [{"run": 0, "p.v": [1.0, 2.5], "status": "error",
                                     "error": 'Bad "x", then\nmore', "runtime_s": 0.1},
                                    {"run": 1, "p.v": [0.1, 1e-300], "status": "ok", "error": "",
                                     "runtime_s": 0.2, "m": math.pi}])
    t.to_csv(tmp_path / "u.csv")
    assert SweepTable.from_csv(tmp_path / "u.csv").rows == t.rows
    assert not list(tmp_path.glob("*.tmp"))  # the atomic writer left no temporary behind


def test_out_is_written_even_when_interrupted(tmp_path):
    calls = {"n": 0}

    def metrics(res):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return {"m": float(res.params["lag.a"])}
    with pytest.raises(KeyboardInterrupt):
        sweep(M.lag_diagram, {"lag.a": [1.0, 2.0, 3.0]}, metrics=metrics, t_final=0.1,
              simulate_kwargs={"dt": 1e-2}, progress=False, out=tmp_path / "part.csv")
    part = SweepTable.from_csv(tmp_path / "part.csv")
    assert [(r["run"], r["m"]) for r in part.rows] == [(0, 1.0)]


def test_plot_has_one_panel_per_metric(tmp_path):
    table = sweep(M.lag_diagram, {"lag.a": [0.5, 1.0, 2.0, -1.0]}, **LAG_KW)
    fig = table.plot("lag.a")
    assert len(fig.axes) == 2 and [ax.get_ylabel() for ax in fig.axes] == ["y_final", "y_mean"]
    line = fig.axes[0].lines[0]
    np.testing.assert_array_equal(line.get_xdata(), np.sort(table.column("lag.a")))
    assert fig.axes[0].lines[1].get_label() == "failed run"  # the a = -1 run is marked
