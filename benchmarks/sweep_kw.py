"""Benchmark: a k_w sweep of the arm-wall-pd benchmark (20 s, RK4 h = 1 ms) on every sweep executor.

256 wall stiffnesses k_w from 100 to 10,000 N/m (log-spaced) through the batch path
(``blocks.sweep(..., executor="batch")``: one compiled kernel, runs split over the
cores), its one-time compile reported apart. Beside it, measured in the same run on
a subset of the grid: the interpreted engine serially, the fused path serially,
local processes and a Dask LocalCluster (2 worker processes on loopback), as runs/s.
The subset's metrics are compared with the batch path's (equal to 1e-9 relative).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import arm_wall_pd  # noqa: E402

import blocks  # noqa: E402
from blocks.compiled.kernel import batch_kernel  # noqa: E402
from blocks.sweeps.executors import sweep  # noqa: E402

T_FINAL, H = arm_wall_pd.T_FINAL, arm_wall_pd.H
RECORD = ["arm.x", "wall.f"]
X_W = 1.1


def factory() -> blocks.Diagram:
    """The arm-wall-pd diagram (one per worker; k_w is a parameter override)."""
    return arm_wall_pd.diagram()


_REF: dict[tuple, np.ndarray] = {}


def _reference(t: np.ndarray) -> np.ndarray:
    """x_d(t) on the sample grid, computed once per grid (every run of a sweep shares it)."""
    key = (t.size, float(t[0]), float(t[1]) if t.size > 1 else 0.0, float(t[-1]))
    if key not in _REF:
        _REF.clear()
        _REF[key] = np.stack([1.0 - 0.3 * np.cos(t), 1.0 + 0.3 * np.sin(t)], axis=1)
    return _REF[key]


def metrics(res: blocks.Result) -> dict[str, float]:
    """Peak wall force [N], deepest penetration [m], RMS Cartesian tracking error [m] against x_d(t)."""
    x = res["arm.x"]
    f = res["wall.f"][:, 0]
    xd = _reference(res.t)
    return {"peak_force_N": float(f.max()), "max_penetration_m": float(max(0.0, (x[:, 0] - X_W).max())),
            "rms_error_m": float(np.sqrt(np.mean(np.sum((x - xd) ** 2, axis=1))))}


def _timed(fn):
    t0 = time.perf_counter()
    value = fn()
    return time.perf_counter() - t0, value


def _timed_cpu(fn):
    """Wall and CPU time (all threads of this process) of ``fn()``: on a busy machine CPU / cores bounds
    what an idle one would take."""
    t0, c0 = time.perf_counter(), time.process_time()
    value = fn()
    return time.perf_counter() - t0, time.process_time() - c0, value


def main(n_runs: int = 256, n_subset: int = 4, dask: bool = True) -> dict:
    kw = np.geomspace(100.0, 10000.0, n_runs)
    grid = {"wall.k_w": kw.tolist()}
    sim = {"dt": H, "record": RECORD}
    common = dict(metrics=metrics, t_final=T_FINAL, progress=False)
    d = factory()
    # the one-time compile, measured into an empty cache folder (the sweep below loads the usual cache)
    import tempfile
    saved = os.environ.get("BFNN_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["BFNN_CACHE"] = tmp
        try:
            compile_s, k = _timed(lambda: batch_kernel(d, "rk4", RECORD))
        finally:
            if saved is None:
                os.environ.pop("BFNN_CACHE", None)
            else:
                os.environ["BFNN_CACHE"] = saved
    batch_s, batch_cpu, table = _timed_cpu(lambda: sweep(factory, grid, executor="batch", simulate_kwargs=sim,
                                                         **common))
    assert all(r["status"] == "ok" for r in table.rows), table.failed[:1]
    batch_s2, batch_cpu2, _ = _timed_cpu(lambda: sweep(factory, grid, executor="batch", simulate_kwargs=sim,
                                                       **common))
    batch_best, batch_cpu = min(batch_s, batch_s2), min(batch_cpu, batch_cpu2)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")

    sub = {"wall.k_w": kw[np.linspace(0, n_runs - 1, n_subset).astype(int)].tolist()}
    idx = np.linspace(0, n_runs - 1, n_subset).astype(int)
    serial_s, serial = _timed(lambda: sweep(factory, sub, simulate_kwargs=sim, **common))
    fused_s, _ = _timed(lambda: sweep(factory, sub, simulate_kwargs={**sim, "fused": True}, **common))
    proc_s, proc = _timed(lambda: sweep(factory, sub, executor="processes", workers=2, simulate_kwargs=sim,
                                        **common))
    figures_dask = {}
    if dask:
        import distributed
        start_s, cluster = _timed(lambda: distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                                                   processes=True, host="127.0.0.1",
                                                                   dashboard_address=None))
        with distributed.Client(cluster) as client:
            dask_s, dsk = _timed(lambda: sweep(factory, sub, executor=client, simulate_kwargs=sim, **common))
        cluster.close()
        same = [{k: v for k, v in r.items() if k != "runtime_s"} for r in dsk.rows] == \
               [{k: v for k, v in r.items() if k != "runtime_s"} for r in serial.rows]
        figures_dask = {"dask_runs_per_s": n_subset / dask_s, "dask_cluster_start_s": start_s,
                        "dask_equals_serial_exactly": same}
    worst = 0.0
    for name in table.metric_names:
        a, b = serial.column(name), table.column(name)[idx]
        worst = max(worst, float(np.max(np.abs(a - b) / np.abs(a))))
    same_proc = [{k: v for k, v in r.items() if k != "runtime_s"} for r in proc.rows] == \
                [{k: v for k, v in r.items() if k != "runtime_s"} for r in serial.rows]
    figures = {
        "runs": n_runs, "batch_total_s": batch_best, "batch_first_s": batch_s, "batch_runs_per_s": n_runs / batch_best,
        "batch_cpu_s": batch_cpu, "load_average_1min": load,
        "batch_compile_s": compile_s, "batch_kernel_compile_s": k.compile_s, "batch_lanes": k.lanes,
        "subset_runs": n_subset,
        "serial_interpreted_runs_per_s": n_subset / serial_s, "serial_fused_runs_per_s": n_subset / fused_s,
        "processes_runs_per_s": n_subset / proc_s, "processes_equal_serial_exactly": same_proc,
        **figures_dask,
        "batch_vs_serial_max_rel_diff": worst,
        "peak_force_N_at_k_w_100_1e4": [table.rows[0]["peak_force_N"], table.rows[-1]["peak_force_N"]],
    }
    print(f"sweep_kw: {n_runs} k_w values of arm_wall_pd, 20 s, RK4 h = 1 ms, {os.cpu_count()} cores")
    print(f"  batch path (compiled kernel) : {batch_best:7.3f} s total   {n_runs / batch_best:8.1f} runs/s"
          f"   (first call {batch_s:.3f} s; CPU {batch_cpu:.3f} s over all threads, load average {load:.1f})")
    print(f"    one-time compile           : {compile_s:7.3f} s         (fusion + C generation + gcc "
          f"{k.compile_s:.2f} s; {k.lanes} runs per SIMD lane block)")
    print(f"  serial, interpreted          : {n_subset / serial_s:8.2f} runs/s   ({n_subset} runs in {serial_s:.2f} s)")
    print(f"  serial, fused path           : {n_subset / fused_s:8.2f} runs/s   ({n_subset} runs in {fused_s:.2f} s)")
    print(f"  processes (2), interpreted   : {n_subset / proc_s:8.2f} runs/s   ({n_subset} runs in {proc_s:.2f} s,"
          f" incl. worker start; equal to serial: {same_proc})")
    if figures_dask:
        print(f"  Dask LocalCluster (2 procs)  : {figures_dask['dask_runs_per_s']:8.2f} runs/s   (cluster start "
              f"{figures_dask['dask_cluster_start_s']:.2f} s apart; equal to serial: "
              f"{figures_dask['dask_equals_serial_exactly']})")
    print(f"  batch vs serial metrics      : max relative difference {worst:.1e}")
    return figures


if __name__ == "__main__":
    main()
