"""Benchmark: cost against the number of blocks, on a chain of Gain and Integrator blocks (250 to 2000).

The diagram is a constant source feeding ``n / 2`` stages ``Integrator -> Gain(0.5)`` in series (``n``
blocks besides the source, ``n / 2`` states), RK4 at h = 1 ms. Measured in one run:

1. **interpreted step**: CPU time per RK4 step of ``blocks.simulate`` (four evaluations), as the
   difference between a 110-step and a 10-step run (the set-up, which plans and generates the
   evaluator once per run, is reported apart); best of 3, the sizes interleaved;
2. **neighbours of 500 blocks** (496 ... 504), each also run from 20 and 60 extra Python frames deep: a
   size slower than its neighbours, or a depth slower than another, is the anomaly this benchmark
   guards against (see below);
3. **fused cold compile**: the first ``simulate(..., fused=True)`` of each size in a fresh process with
   an empty ``BFNN_CACHE`` (fusion, C generation, the C compiler, one short run): wall time, and CPU
   time of the process and its compilers (what the growth target uses: it does not follow the load);
4. **instructions per step** (when valgrind is installed): the interpreted step of 250 and 2000 blocks
   under callgrind (:mod:`instructions`), the figure a shared machine does not disturb.

Targets: from 250 to 2000 blocks (8 x), the step time (instructions when counted, else CPU time) and the
cold compile (CPU) each grow at most 9 x, and no size near 500 blocks is 5 x slower than its neighbours.

The anomaly. The interpreted evaluator is straight-line Python generated per diagram; its names (a
context, an output function and an input dict per block) were the closure cells of a factory, and
CPython 3.11 copies every free variable into the frame at each call. For a chain of 500 blocks that
frame is about 2,500 slots (20 kB), more than a chunk of the interpreter's frame stack (16 kB): where
the frame ends near the end of its chunk (which depends on how deep the caller's stack is, so it
changed between processes, call paths and sizes), every block function called from it found no room,
and the interpreter mapped a new chunk for that call and unmapped it on return (``mmap``/``munmap``
and page faults, found with ``perf``: 5-25 x slower evaluations for the same diagram). The names are
now the generated function's globals, so its frame is a few slots at any size.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import blocks
from blocks import library as L

SIZES = (250, 500, 1000, 2000)
NEIGHBOURS = (496, 498, 500, 502, 504)
DEPTHS = (0, 20, 60)
H = 1e-3

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, sys.argv[2])
from block_chain import chain
import blocks
n = int(sys.argv[1])
d = chain(n)
w0, c0 = time.perf_counter(), time.process_time()
res = blocks.simulate(d, 2e-3, solver="rk4", dt=1e-3, record=[f"g{n // 2 - 1}.y"], fused=True)
cc = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"first_call_s": time.perf_counter() - w0, "compile_s": res.stats["compile_s"],
                  "cpu_s": time.process_time() - c0 + cc.ru_utime + cc.ru_stime, "cached": bool(res.stats["cached"])}))
"""


def chain(n_blocks: int) -> blocks.Diagram:
    """A constant, then ``n_blocks / 2`` stages ``Integrator -> Gain(0.5)`` in series."""
    b = blocks.DiagramBuilder(f"chain{n_blocks}")
    b.add(L.Constant(1.0, name="src"))
    prev = "src.y"
    for i in range(n_blocks // 2):
        b.add(L.Integrator(x0=0.0, name=f"i{i}"))
        b.add(L.Gain(0.5, name=f"g{i}"))
        b.connect(prev, f"i{i}.u")
        b.connect(f"i{i}.y", f"g{i}.u")
        prev = f"g{i}.y"
    return b.build()


def _at_depth(depth: int, fn):
    """``fn()`` called from ``depth`` extra Python frames (the frame stack's fill changes with it)."""
    if depth == 0:
        return fn()
    return _at_depth(depth - 1, fn)


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def step_times(sizes, depths=(0,), repeat: int = 3) -> dict:
    """Per size and depth: (set-up + 10 steps [s], CPU per step [s]), best of ``repeat`` interleaved."""
    diagrams = {n: chain(n) for n in sizes}
    for n, d in diagrams.items():  # first runs: imports, checks of the first evaluation
        blocks.simulate(d, 2 * H, solver="rk4", dt=H, record=[f"g{n // 2 - 1}.y"])
    best: dict = {}
    for _ in range(repeat):
        for n, d in diagrams.items():
            rec = [f"g{n // 2 - 1}.y"]
            for depth in depths:
                short = _cpu(lambda: _at_depth(depth, lambda: blocks.simulate(d, 10 * H, solver="rk4", dt=H,
                                                                              record=rec)))
                long = _cpu(lambda: _at_depth(depth, lambda: blocks.simulate(d, 110 * H, solver="rk4", dt=H,
                                                                             record=rec)))
                a, s = best.get((n, depth), (float("inf"), float("inf")))
                best[(n, depth)] = (min(a, short), min(s, max(long - short, 0.0) / 100))
    return best


def cold_compile(n: int) -> dict:
    """The first fused call of the ``n``-block chain in a fresh process with an empty compile cache."""
    with tempfile.TemporaryDirectory(prefix="bfnn-chain-cache-") as cache:
        out = subprocess.run([sys.executable, "-c", _CHILD, str(n), str(Path(__file__).resolve().parent)],
                             capture_output=True, text=True, env=dict(os.environ, BFNN_CACHE=cache), timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"block_chain child for {n} blocks failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(repeat: int = 3, compile_sizes=SIZES, count_instructions: bool = True) -> dict:
    load0 = os.getloadavg()[0]
    steps = step_times(SIZES, repeat=repeat)
    near = step_times(NEIGHBOURS, DEPTHS, repeat=repeat)
    compiles = {n: cold_compile(n) for n in compile_sizes}
    step = {n: steps[(n, 0)][1] for n in SIZES}
    setup = {n: steps[(n, 0)][0] for n in SIZES}
    near_step = {f"{n}@{d}": near[(n, d)][1] for n in NEIGHBOURS for d in DEPTHS}
    figures = {
        "step_s": step, "setup_and_10_steps_s": setup, "neighbour_step_s": near_step,
        "step_growth": step[SIZES[-1]] / step[SIZES[0]],
        "neighbour_spread": max(near_step.values()) / min(near_step.values()),
        "cold_compile": compiles, "load_before": load0, "load_after": os.getloadavg()[0],
    }
    if SIZES[0] in compiles and SIZES[-1] in compiles:
        figures["compile_growth"] = compiles[SIZES[-1]]["cpu_s"] / compiles[SIZES[0]]["cpu_s"]
        figures["compile_growth_wall"] = compiles[SIZES[-1]]["first_call_s"] / compiles[SIZES[0]]["first_call_s"]
    ir = instructions_per_step((SIZES[0], SIZES[-1])) if count_instructions else None
    figures["instructions_per_step"] = ir
    if ir:
        figures["step_growth_instructions"] = ir[SIZES[-1]] / ir[SIZES[0]]
    print(f"block_chain: Constant -> (Integrator -> Gain) x n/2, RK4 h = 1 ms; CPU times, best of {repeat} "
          f"interleaved; load {load0:.1f}")
    print("  blocks   per step     per block-step   set-up + 10 steps   fused cold compile: first call wall [CPU]")
    for n in SIZES:
        c = compiles.get(n)
        cc = f"{c['first_call_s']:7.2f} s [{c['cpu_s']:.2f} s]" if c else "-"
        print(f"  {n:6d} {step[n] * 1e3:9.3f} ms {step[n] / n * 1e6:12.2f} us {setup[n] * 1e3:14.1f} ms      {cc}")
    if ir:
        print(f"  instructions per step (callgrind): {SIZES[0]} blocks {ir[SIZES[0]] / 1e6:.2f} M, {SIZES[-1]} blocks "
              f"{ir[SIZES[-1]] / 1e6:.2f} M: x {figures['step_growth_instructions']:.2f}")
    print(f"  250 -> 2000 blocks: step (CPU) x {figures['step_growth']:.2f}"
          + (f", cold compile CPU x {figures['compile_growth']:.2f} (wall x {figures['compile_growth_wall']:.2f})"
             if "compile_growth" in figures else "") + " (targets <= 9 x)")
    print("  near 500 blocks, per step [ms] at extra call depths " + ", ".join(str(d) for d in DEPTHS) + ":")
    for n in NEIGHBOURS:
        print(f"  {n:6d}   " + "   ".join(f"{near[(n, d)][1] * 1e3:7.3f}" for d in DEPTHS))
    print(f"  slowest / fastest of those: {figures['neighbour_spread']:.2f} x (target < 5 x)")
    return figures


def targets(figures: dict) -> list:
    """Growth 250 -> 2000 blocks of the step and of the cold compile (<= 9 x); no size near 500 5 x slower."""
    import targets as T
    s, ir = figures["step_s"], figures.get("instructions_per_step")
    if ir:
        step = T.Target(T.CHAIN_STEP_GROWTH, figures["step_growth_instructions"], 9.0, "x",
                        note=f"{ir[250] / 1e6:.2f} M -> {ir[2000] / 1e6:.2f} M instructions per RK4 step (callgrind); "
                             f"CPU time {s[250] * 1e3:.2f} -> {s[2000] * 1e3:.2f} ms, x {figures['step_growth']:.2f}")
    else:
        step = T.Target(T.CHAIN_STEP_GROWTH, figures["step_growth"], 9.0, "x",
                        note=f"{s[250] * 1e3:.2f} ms -> {s[2000] * 1e3:.2f} ms per RK4 step (CPU)")
    rows = [step,
            T.Target(T.CHAIN_NEIGHBOURS, figures["neighbour_spread"], 5.0, "x",
                     note="slowest / fastest per-step time of 496-504 blocks at 3 call depths")]
    if "compile_growth" in figures:
        c = figures["cold_compile"]
        rows.append(T.Target(T.CHAIN_COMPILE_GROWTH, figures["compile_growth"], 9.0, "x",
                             note=f"first fused call, CPU with the compilers {c[250]['cpu_s']:.2f} s -> "
                                  f"{c[2000]['cpu_s']:.2f} s (wall {c[250]['first_call_s']:.2f} -> "
                                  f"{c[2000]['first_call_s']:.2f} s)"))
    return rows


def _callgrind_child(sizes: list[int]) -> None:
    """Under callgrind: regions ``n:short`` and ``n:long`` (2 and 12 RK4 steps) of each size."""
    from instructions import region
    for n in sizes:
        d = chain(n)
        rec = [f"g{n // 2 - 1}.y"]
        blocks.simulate(d, 2 * H, solver="rk4", dt=H, record=rec)
        for label, steps in (("short", 2), ("long", 12)):
            with region(f"{n}:{label}"):
                blocks.simulate(d, steps * H, solver="rk4", dt=H, record=rec)


def instructions_per_step(sizes=(250, 2000)) -> dict[int, float] | None:
    """Instructions per interpreted RK4 step of each size (callgrind; 12-step minus 2-step run), or None."""
    import instructions
    if not instructions.available():
        return None
    c = instructions.count(__file__, ["--callgrind-child", *map(str, sizes)])
    return {n: (c[f"{n}:long"] - c[f"{n}:short"]) / 10 for n in sizes}


if __name__ == "__main__":
    if sys.argv[1:2] == ["--callgrind-child"]:
        _callgrind_child([int(a) for a in sys.argv[2:]])
    elif sys.argv[1:2] == ["--callgrind"]:
        print(instructions_per_step())
    else:
        main()
