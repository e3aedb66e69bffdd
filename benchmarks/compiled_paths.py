"""Benchmark: compile latency and warm start of the compiled (fused) paths, each in a fresh process.

The compile-latency targets, measured in new Python processes so that nothing is cached in memory:

* **cold compile**: the first ``blocks.simulate(..., fused=True)`` with ``BFNN_CACHE`` pointed at a new,
  empty folder (fusion, C generation and the C compiler), for the paper loop of Section IV (target
  <= 3 s) and for ``arm_wall_pd`` (target <= 0.3 s);
* **warm start**: a new process with that folder filled, from ``import blocks`` to the end of the first
  step of the cached fused paper loop (target <= 0.3 s; building the diagram included).

The baseline, measured in the same run, is the cold compile of the smallest loop (one integrator and a
gain): what any compile costs on this machine at this moment (interpreter start-up excluded, compiler
start-up included). Wall times on a shared machine follow its load, so each figure also gives the CPU
time of the process and of the compiler it started.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

# Runs in a fresh interpreter: times from before ``import blocks``; prints one JSON line.
_CHILD = r"""
import json, resource, sys, time
w0, c0 = time.perf_counter(), time.process_time()
import blocks
which = sys.argv[1]
if which == "paper":
    from bfnn_blocks import paper_diagram
    d, rec, t_final = paper_diagram(), ["arm.q", "arm.x", "est_D.nodes", "est_C.nodes", "est_G.nodes"], 1e-3
elif which == "arm_wall_pd":
    sys.path.insert(0, sys.argv[2])
    import arm_wall_pd
    d, rec, t_final = arm_wall_pd.diagram(), ["arm.q"], 1e-3
else:
    from blocks import library as L
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i")); b.add(L.Gain(-2.0, name="k"))
    b.connect("i.y", "k.u"); b.connect("k.y", "i.u")
    d, rec, t_final = b.build(), ["i.y"], 1e-3
w1 = time.perf_counter()
res = blocks.simulate(d, t_final, solver="rk4", dt=1e-3, record=rec, fused=True)
w2, c2 = time.perf_counter(), time.process_time()
cc = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"total_s": w2 - w0, "import_and_build_s": w1 - w0, "simulate_s": w2 - w1, "cpu_s": c2 - c0,
                  "cc_cpu_s": cc.ru_utime + cc.ru_stime, "compile_s": res.stats["compile_s"],
                  "cached": bool(res.stats["cached"])}))
"""


def fresh(which: str, cache: Path) -> dict:
    """One fresh process: the first fused run of ``which`` with ``BFNN_CACHE=cache``."""
    env = dict(os.environ, BFNN_CACHE=str(cache))
    out = subprocess.run([sys.executable, "-c", _CHILD, which, str(HERE)], capture_output=True, text=True, env=env,
                         timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"compiled_paths child '{which}' failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(repeat: int = 3) -> dict:
    """Cold compiles (each in a new empty cache) and warm starts (best of ``repeat``); print and return."""
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bfnn-bench-cache-") as tmp:
        root = Path(tmp)
        base = fresh("minimal", root / "minimal")
        arm = fresh("arm_wall_pd", root / "arm")
        paper = fresh("paper", root / "paper")
        warm = min((fresh("paper", root / "paper") for _ in range(repeat)), key=lambda r: r["total_s"])
        warm_arm = min((fresh("arm_wall_pd", root / "arm") for _ in range(repeat)), key=lambda r: r["total_s"])
    load1 = os.getloadavg()
    figures = {"loadavg_before": list(load0), "loadavg_after": list(load1), "cpus": os.cpu_count(),
               "baseline_minimal_cold": base, "arm_wall_pd_cold": arm, "paper_cold": paper,
               "paper_warm": warm, "arm_wall_pd_warm": warm_arm,
               "target_paper_cold_s": 3.0, "target_arm_cold_s": 0.3, "target_warm_s": 0.3}
    figures["paper_cold_met"] = paper["simulate_s"] <= 3.0
    figures["arm_wall_pd_cold_met"] = arm["simulate_s"] <= 0.3
    figures["paper_warm_met"] = warm["total_s"] <= 0.3

    def yes(ok: bool) -> str:
        return "met" if ok else "NOT met"

    def line(label: str, r: dict, target: str, ok: bool, key: str = "simulate_s") -> str:
        return (f"  {label:<34}: {r[key]:7.2f} s wall [{r['cpu_s']:6.2f} s CPU + {r['cc_cpu_s']:6.2f} s compiler]"
                f"   {r[key] / base['simulate_s']:6.1f} x baseline   target {target}: {yes(ok)}")

    print(f"compiled_paths: fresh processes, BFNN_CACHE in new folders; {os.cpu_count()} CPUs, load average "
          f"{load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"  {'baseline: cold compile, 1 state':<34}: {base['simulate_s']:7.2f} s wall [{base['cpu_s']:6.2f} s CPU + "
          f"{base['cc_cpu_s']:6.2f} s compiler]")
    print(line("arm_wall_pd cold compile", arm, "<= 0.3 s", figures["arm_wall_pd_cold_met"]))
    print(line("paper loop cold compile", paper, "<= 3 s", figures["paper_cold_met"]))
    for label, r, target in (("paper loop warm start", warm, f"   target <= 0.3 s: {yes(figures['paper_warm_met'])}"),
                             ("arm_wall_pd warm start", warm_arm, "")):
        print(f"  {label:<34}: {r['total_s']:7.3f} s wall [{r['cpu_s']:6.3f} s CPU] from import blocks to the first "
              f"step (import and build {r['import_and_build_s']:.3f} s, load and step {r['simulate_s']:.3f} s; "
              f"cached: {r['cached']}){target}")
    return figures


def targets(figures: dict) -> list:
    """The warm start (<= 0.3 s), measured in a fresh process, against the cold compile of a
    one-state loop in the same run (the paper loop's cold compile is ``paper_scenario``'s row)."""
    import targets as T
    base = figures["baseline_minimal_cold"]["simulate_s"]
    warm = figures["paper_warm"]
    return [T.Target(T.WARM_START, warm["total_s"], 0.3, "s", baseline=base,
                     baseline_label="cold compile of a 1-state loop",
                     note=f"paper loop, fresh process, {warm['cpu_s']:.2f} s CPU; cached: {warm['cached']}")]


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
