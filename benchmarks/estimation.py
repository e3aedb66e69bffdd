"""Benchmark: exact gradients through a run, and parameter estimation (blocks.optim).

* **gradient at 64 parameters**: ``J = sum y^2`` of an 8-state StateSpace driven by a sine (10 s,
  RK4 at 1 ms, 10 000 steps), its gradient w.r.t. the 64 entries of ``A`` by the compiled adjoint
  (:func:`blocks.optim.gradient.fused_gradient`: the fused run, then the backward sweep), against
  its baseline, one ``simulate(..., fused=True)`` of the same run (target: <= 3 x); central finite
  differences would take 128 such runs.
* **estimation after compile**: m, k, c of a mass-spring-damper from 201 noisy samples
  (``blocks.estimate``, Levenberg-Marquardt on the compiled residual Jacobian, the fitted run
  included), once the residuals are compiled (target: <= 0.5 s).
* **warm start**: the same estimation in a new process with the compile cache filled: no
  compilation (``stats["compile_s"] == 0``), against the first, cold process.

The gradient and the fused run are timed by the CPU time of this process (``time.process_time``: on
a shared machine a wall time also counts the other processes), the minimum over interleaved
repetitions; the estimation and the processes by wall time. The load average is printed with them.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

EXAMPLES = HERE.parent / "examples"

# the model of examples/estimation.py (its mass-spring-damper driven by a sine), and its data: noisy samples
_MSD = f"""
import importlib.util
import numpy as np, blocks
_spec = importlib.util.spec_from_file_location("estimation_example", {str(EXAMPLES / "estimation.py")!r})
_example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_example)
diagram = _example.msd

def data(d, seed):
    y = blocks.simulate(d, 10.0, dt=0.01, record=["msd.y"])["msd.y"][::5]
    return np.linspace(0.0, 10.0, 201), y + 0.01 * np.random.default_rng(seed).standard_normal(201)
"""

_CHILD = _MSD + r"""
import json, time
d = diagram()
t, y = data(d, 0)
t0 = time.perf_counter()
est = blocks.estimate(d, {"msd.y": (t, y)}, {"msd.m": 2.0, "msd.k": 2.0, "msd.c": 1.0}, noise=0.01)
print(json.dumps({"estimate_s": time.perf_counter() - t0, "compile_s": est.stats["compile_s"],
                  "m": est.values["msd.m"]}))
"""


def _child(cache: str) -> dict:
    env = dict(os.environ, BFNN_CACHE=cache)
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _state_space(n: int = 8, seed: int = 1):
    import blocks
    from blocks import library as L
    rng = np.random.default_rng(seed)
    A = -2.0 * np.eye(n) + 0.4 * rng.standard_normal((n, n))
    b = blocks.DiagramBuilder()
    b.add(L.StateSpace((A, rng.standard_normal((n, 1)), rng.standard_normal((1, n)), np.zeros((1, 1))),
                       x0=rng.standard_normal(n), name="plant"))
    b.add(L.Sine(amplitude=1.0, frequency=0.5, name="u"))
    b.connect("u.y", "plant.u")
    return b.build()


def main(repeat: int = 15) -> dict:
    import tempfile

    import blocks
    from blocks.optim.gradient import fused_gradient
    d = _state_space()
    T, dt = 10.0, 1e-3
    grad = fused_gradient(d, ["plant.A"], t_final=T, record=["plant.y"], dt=dt)
    theta = np.asarray(blocks.Context.default(d).get_parameter("plant.A"), dtype=float).ravel()

    def cost(sig, t):
        y = sig["plant.y"]
        return float(np.sum(y * y)), {"plant.y": 2.0 * y}

    blocks.simulate(d, T, dt=dt, fused=True, record=["plant.y"])
    grad(theta, cost)
    g_s, f_s = [], []
    for _ in range(repeat):  # interleaved: both see the same machine
        t0 = time.process_time()
        grad(theta, cost)
        g_s.append(time.process_time() - t0)
        t0 = time.process_time()
        blocks.simulate(d, T, dt=dt, fused=True, record=["plant.y"])
        f_s.append(time.process_time() - t0)
    ns: dict = {}
    exec(_MSD, ns)
    md = ns["diagram"]()
    t, y = ns["data"](md, 0)
    guess = {"msd.m": 2.0, "msd.k": 2.0, "msd.c": 1.0}
    first = blocks.estimate(md, {"msd.y": (t, y)}, guess, noise=0.01)
    est_s = []
    for seed in range(1, repeat + 1):
        t, y = ns["data"](md, seed)
        t0 = time.perf_counter()
        blocks.estimate(md, {"msd.y": (t, y)}, guess, noise=0.01)
        est_s.append(time.perf_counter() - t0)
    cache = tempfile.mkdtemp(prefix="bfnn-bench-estimate-")
    cold = _child(cache)
    warm = _child(cache)
    figures = {"gradient_64_s": min(g_s), "fused_run_s": min(f_s), "estimate_s": min(est_s),
               "estimate_first_compile_s": first.stats["compile_s"], "cold": cold, "warm": warm,
               "load": os.getloadavg()[0], "machine": f"{platform.machine()}, {os.cpu_count()} cores",
               "date": time.strftime("%Y-%m-%d")}
    print(f"estimation: {figures['machine']}, load {figures['load']:.1f}, {figures['date']}")
    print(f"  gradient, 64 parameters (adjoint)  : {min(g_s) * 1e3:7.2f} ms   fused run (baseline): "
          f"{min(f_s) * 1e3:.2f} ms   ratio {min(g_s) / min(f_s):.2f} x")
    print(f"  estimation m, k, c after compile   : {min(est_s) * 1e3:7.1f} ms   (first call compiled "
          f"{first.stats['compile_s']:.2f} s)")
    print(f"  new process, cold cache            : {cold['estimate_s']:7.2f} s   (compile {cold['compile_s']:.2f} s)")
    print(f"  new process, warm cache            : {warm['estimate_s']:7.2f} s   (compile {warm['compile_s']:.2f} s)")
    return figures


def targets(figures: dict) -> list:
    """One gradient at 64 parameters <= 3 fused runs; estimation <= 0.5 s after compile; a warm start compiles nothing."""
    import targets as T
    f = figures
    return [T.Target("gradient at 64 parameters (CPU time)", f["gradient_64_s"] * 1e3, 3 * f["fused_run_s"] * 1e3,
                     "ms", baseline=f["fused_run_s"] * 1e3, baseline_label="one fused run"),
            T.Target("estimation of m, k, c after compile", f["estimate_s"], 0.5, "s"),
            T.Target("estimation in a new process, warm cache: compile time", f["warm"]["compile_s"], 0.0, "s",
                     baseline=f["cold"]["compile_s"], baseline_label="cold cache",
                     note=f"cold {f['cold']['estimate_s']:.2f} s, warm {f['warm']['estimate_s']:.2f} s")]
