"""Benchmark: the (Gamma, delta) study of ``bfnn study``, 256 paper-scenario runs (20 s, RK4 h = 1 ms) in one batch.

A 16 x 16 grid over the adaptation gain Gamma and the sigma-modification scale of all three networks
(:func:`bfnn_blocks.scenario.study.study_points`) through ``blocks.sweep(..., executor="batch")``, the
compiled kernel's one-time compile reported apart (it is made before the timing). The baseline, measured
in the same run: serial ``simulate(..., fused=True)`` runs of a few grid points (the same kernel, one
run at a time in this process), extrapolated to the whole grid. Their metrics are compared with the
batch's (equal to 1e-9 relative). Target: the 256 runs in <= 8 s on this 2-core machine.
"""

from __future__ import annotations

import os
import time

import numpy as np

import blocks
from blocks.compiled.kernel import batch_kernel
from blocks.sweeps.executors import sweep, sweep_diagram
from bfnn_blocks.cli.sweep import paper_factory
from bfnn_blocks.scenario.study import DELTA_SCALE_GRID, GAMMA_GRID, STUDY_RECORD, study_metrics, study_points

T_FINAL, H = 20.0, 1e-3
TARGET_S = 8.0


def _cpu_timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    value = fn()
    return time.perf_counter() - t0, time.process_time() - c0, value


def main(n_subset: int = 3, repeats: int = 2) -> dict:
    points = study_points(GAMMA_GRID, DELTA_SCALE_GRID)
    n = len(points)
    d = sweep_diagram(paper_factory, {})
    sim = {"solver": "rk4", "dt": H, "record": STUDY_RECORD}
    t0 = time.perf_counter()
    kernel = batch_kernel(d, "rk4", STUDY_RECORD)  # compiled (or loaded) once, before any timing
    prepare_s = time.perf_counter() - t0
    batch = [_cpu_timed(lambda: sweep(paper_factory, points, metrics=study_metrics, t_final=T_FINAL,
                                      executor="batch", progress=False, simulate_kwargs=sim))
             for _ in range(repeats)]
    best = min(batch, key=lambda b: b[0])
    batch_s, batch_cpu, table = best
    failed = [r for r in table.rows if r["status"] != "ok"]
    # the baseline: serial fused runs of grid points spread over the grid (the paper's point among them)
    paper = GAMMA_GRID.index(1.0) * len(DELTA_SCALE_GRID) + DELTA_SCALE_GRID.index(1.0)
    idx = sorted(set(np.linspace(0, n - 1, n_subset).astype(int).tolist()) | {paper})
    serial_s, worst, serial_times, serial_cpu = 0.0, 0.0, [], []
    for i in idx:
        t1, c1 = time.perf_counter(), time.process_time()
        try:
            res = blocks.simulate(d, T_FINAL, params=points[i], fused=True, **sim)
            m = study_metrics(res)
        except blocks.errors.BlocksError:
            m = None
        serial_times.append(time.perf_counter() - t1)
        serial_cpu.append(time.process_time() - c1)
        row = table.rows[i]
        if m is not None and row["status"] == "ok":
            for k, v in m.items():
                if np.isfinite(v):
                    worst = max(worst, abs(row[k] - v) / max(abs(v), 1e-300))
    serial_s = float(np.mean(serial_times)) * n
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cores = os.cpu_count() or 1
    # on a shared machine the wall time waits for other work; CPU time / cores is what an idle one would take
    idle_s = batch_cpu / cores
    figures = {"runs": n, "batch_total_s": batch_s, "batch_cpu_s": batch_cpu,
               "batch_all_s": [b[0] for b in batch], "batch_runs_per_s": n / batch_s,
               "kernel_prepare_s": prepare_s, "kernel_compile_s": kernel.compile_s, "kernel_cached": kernel.cached,
               "lanes": kernel.lanes, "failed_runs": len(failed),
               "serial_fused_per_run_s": float(np.mean(serial_times)), "serial_fused_extrapolated_s": serial_s,
               "serial_points": idx, "batch_speedup_vs_serial": serial_s / batch_s,
               "serial_fused_cpu_per_run_s": float(np.mean(serial_cpu)),
               "batch_idle_estimate_s": idle_s, "batch_speedup_vs_serial_cpu": float(np.mean(serial_cpu)) * n / batch_cpu,
               "batch_vs_serial_max_rel_diff": worst, "target_s": TARGET_S, "load_average_1min": load}
    print(f"paper_study: {n} paper-scenario runs (16 Gamma x 16 delta scales), {T_FINAL:g} s each, RK4 h = {H:g} s, "
          f"{os.cpu_count()} cores")
    print(f"  batch path (one kernel)       : {batch_s:7.2f} s total  ({n / batch_s:6.1f} runs/s; CPU {batch_cpu:.1f} s"
          f" over all threads; load average {load:.1f}); target {TARGET_S:g} s: "
          f"{'met' if batch_s <= TARGET_S else 'not met'}")
    print(f"    CPU time / {cores} cores        : {idle_s:7.2f} s  (what an idle machine would take); target "
          f"{TARGET_S:g} s: {'met' if idle_s <= TARGET_S else 'not met'}")
    print(f"    kernel ready in             : {prepare_s:7.2f} s  (compile {kernel.compile_s:.1f} s, cached: "
          f"{kernel.cached}; {kernel.lanes} run(s) per SIMD lane block)")
    print(f"  baseline, serial fused runs   : {float(np.mean(serial_times)):7.3f} s per run ({len(idx)} points) -> "
          f"{serial_s:.1f} s for {n}: batch {serial_s / batch_s:.2f} x faster (CPU {float(np.mean(serial_cpu)):.3f} s "
          f"per run: {float(np.mean(serial_cpu)) * n / batch_cpu:.2f} x)")
    print(f"  batch vs serial metrics       : max relative difference {worst:.1e}; {len(failed)} run(s) ended with "
          f"an error (rows, not lost)")
    return figures


def targets(figures: dict) -> list:
    """The batch target: the 256 runs in <= 8 s (wall) on this machine, against serial fused runs of
    grid points extrapolated to the grid in the same run; the note gives the agreement of their metrics."""
    import targets as T
    return [T.Target(T.PAPER_BATCH, figures["batch_total_s"], TARGET_S, "s",
                     baseline=figures["serial_fused_extrapolated_s"],
                     baseline_label=f"serial fused runs, {len(figures['serial_points'])} points extrapolated",
                     note=(f"{figures['batch_cpu_s']:.1f} s CPU; metrics vs serial "
                           f"{figures['batch_vs_serial_max_rel_diff']:.1e} relative; "
                           f"{figures['failed_runs']} run(s) ended with an error"))]


if __name__ == "__main__":
    main()
