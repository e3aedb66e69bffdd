"""Serial, local processes, Dask (a LocalCluster on loopback) and the batch path give the same metrics.

Serial, processes and Dask run the same interpreted code on the same inputs: their tables are equal
exactly. The batch path runs the fused-path arithmetic compiled to C, which differs from the interpreted
path by rounding only; "identical" there means equal to 1e-9 relative (observed: about 1e-13).
"""

from __future__ import annotations

import numpy as np
import pytest

from blocks.sweeps.executors import sweep

import sweep_models as M

ARM_GRID = {"wall.k_w": [200.0, 1000.0, 5000.0, 1e4]}
ARM_KW = dict(metrics=M.arm_metrics, t_final=2.0, simulate_kwargs={"dt": 1e-3, "record": ["arm.x", "wall.f"]},
              progress=False)
LAG_GRID = {"lag.a": [0.5, 2.0, -1.0, 1e5]}
LAG_KW = dict(metrics=M.lag_metrics, t_final=2.0, simulate_kwargs={"dt": 1e-2, "record": ["lag.y"]},
              progress=False)


def _strip(table):
    """Rows without the run times (the only column that may differ between executors)."""
    return [{k: v for k, v in r.items() if k != "runtime_s"} for r in table.rows]


@pytest.fixture(scope="module")
def serial():
    return sweep(M.arm_factory, ARM_GRID, **ARM_KW)


def test_serial_metrics_are_physical(serial):
    assert [r["status"] for r in serial.rows] == ["ok"] * 4
    force, pen = serial.column("peak_force_N"), serial.column("max_penetration_m")
    # a stiffer wall: the arm enters less and pushes harder; force = k_w * penetration at the peak
    assert np.all(np.diff(force) > 0) and np.all(np.diff(pen) < 0)
    np.testing.assert_allclose(force, np.array(ARM_GRID["wall.k_w"]) * pen, rtol=1e-12)


def test_processes_equal_serial_exactly(serial):
    table = sweep(M.arm_factory, ARM_GRID, executor="processes", workers=2, **ARM_KW)
    assert _strip(table) == _strip(serial)


def test_dask_equals_serial_exactly(serial, dask_client):
    table = sweep(M.arm_factory, ARM_GRID, executor=dask_client, **ARM_KW)
    assert _strip(table) == _strip(serial)
    # failures inside Dask workers come back as rows too
    lag = sweep(M.lag_diagram, LAG_GRID, executor=dask_client, **LAG_KW)
    assert _strip(lag) == _strip(sweep(M.lag_diagram, LAG_GRID, **LAG_KW))
    assert [r["status"] for r in lag.rows] == ["ok", "ok", "error", "error"]


def test_batch_equals_serial_to_1e9_relative(serial):
    table = sweep(M.arm_factory, ARM_GRID, executor="batch", **ARM_KW)
    assert [r["status"] for r in table.rows] == ["ok"] * 4
    worst = 0.0
    for name in serial.metric_names:
        a, b = serial.column(name), table.column(name)
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=0)
        worst = max(worst, float(np.max(np.abs(b - a) / np.abs(a))))
    print(f"batch vs serial: largest relative metric difference {worst:.1e}")


def test_batch_in_blocks_of_runs_equals_one_block_row_for_row():
    """Blocks of runs overlap (the next block's kernel runs while this one's metrics are taken): same rows."""
    whole = sweep(M.arm_factory, ARM_GRID, executor="batch", **ARM_KW)
    for size in (1, 3):
        assert _strip(sweep(M.arm_factory, ARM_GRID, executor="batch", batch_size=size, **ARM_KW)) == _strip(whole)
    lag_whole = sweep(M.lag_diagram, LAG_GRID, executor="batch", **LAG_KW)
    lag = sweep(M.lag_diagram, LAG_GRID, executor="batch", batch_size=3, **LAG_KW)
    assert [r["status"] for r in lag.rows] == ["ok", "ok", "error", "error"]
    assert _strip(lag) == _strip(lag_whole)


def test_noise_seed_is_a_parameter_and_every_executor_draws_the_same_samples():
    grid = {"w.seed": [1.0, 2.0, 3.0]}
    kw = dict(metrics=M.noise_metrics, t_final=1.0, simulate_kwargs={"dt": 1e-2, "record": ["w.y", "acc.y"]},
              progress=False)
    serial = sweep(M.noise_diagram, grid, **kw)
    assert [r["status"] for r in serial.rows] == ["ok"] * 3
    assert len({r["y1"] for r in serial.rows}) == 3                    # different seeds, different draws
    assert _strip(sweep(M.noise_diagram, grid, executor="processes", workers=2, **kw)) == _strip(serial)
    batch = sweep(M.noise_diagram, grid, executor="batch", **kw)
    for name in ("y1", "y7", "y_last", "sum_sq", "acc_end"):     # the same samples (C's log/cos: to rounding)
        np.testing.assert_allclose(batch.column(name), serial.column(name), rtol=1e-14, atol=0)
    # and one run with that seed gives the same samples again
    import blocks
    one = blocks.simulate(M.noise_diagram(), 1.0, dt=1e-2, params={"w.seed": 2.0})
    assert float(one["w.y"][7]) == serial.rows[1]["y7"]
