"""Benchmark: import time of ``blocks`` and ``blocks.library`` in fresh processes.

Each statement runs in a new interpreter (``python -c``) that times only the import itself (wall and
CPU time around it, the interpreter's own start excluded), with bytecode caches as a user's machine
has them (written by one untimed round first), best of ``repeat`` interleaved rounds. The baseline
is ``import numpy`` timed the same way in the same rounds, the least any numpy-based package costs.
The target rows use CPU time (the wall time on the shared machine also counts other processes).
Each process also reports which heavy packages the import loaded: ``from blocks import library``
must not load python-control, scipy or matplotlib (``tests/library/test_imports.py`` checks that as
behaviour).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import targets as T

HEAVY = ("control", "scipy", "matplotlib", "casadi", "pandas", "dask", "sympy")
STATEMENTS = {"numpy": "import numpy", "blocks": "import blocks", "library": "from blocks import library"}

PROBE = ("import sys, time, json\nt0, c0 = time.perf_counter(), time.process_time()\n{stmt}\n"
         "t, c = time.perf_counter() - t0, time.process_time() - c0\n"
         "print(json.dumps([t, c, [m for m in {heavy!r} if m in sys.modules]]))")


def _env() -> dict[str, str]:
    """This environment with bytecode caching on, as a user's interpreter has it (a machine that sets
    PYTHONDONTWRITEBYTECODE compiles every module's source at every import)."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def time_import(stmt: str) -> tuple[float, float, list[str]]:
    """Wall and CPU seconds ``stmt`` takes in a new interpreter, and the heavy packages it loaded."""
    out = subprocess.run([sys.executable, "-c", PROBE.format(stmt=stmt, heavy=HEAVY)], capture_output=True,
                         text=True, check=True, env=_env()).stdout
    t, c, loaded = json.loads(out.strip().splitlines()[-1])
    return float(t), float(c), loaded


def main(repeat: int = 7) -> dict:
    best = {k: math.inf for k in STATEMENTS}
    cpu = {k: math.inf for k in STATEMENTS}
    loaded: dict[str, list[str]] = {}
    for stmt in STATEMENTS.values():  # untimed: writes the bytecode caches a first import leaves behind
        time_import(stmt)
    for _ in range(repeat):  # interleaved: a burst of load on the shared machine hits all alike
        for key, stmt in STATEMENTS.items():
            t, c, loaded[key] = time_import(stmt)
            best[key], cpu[key] = min(best[key], t), min(cpu[key], c)
    figures = {f"{k}_s": v for k, v in best.items()}
    figures.update({f"{k}_cpu_s": v for k, v in cpu.items()})
    figures.update({f"{k}_loads": v for k, v in loaded.items()})
    figures["repeat"] = repeat
    print(f"imports: fresh interpreter per import, best of {repeat} interleaved, wall [CPU] "
          f"(load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    for key, stmt in STATEMENTS.items():
        extra = "(baseline)" if key == "numpy" else f"ratio {best[key] / best['numpy']:5.2f} x baseline"
        print(f"  {stmt:28s}: {best[key] * 1e3:7.1f} ms [{cpu[key] * 1e3:6.1f}]   {extra}   loads: {', '.join(loaded[key]) or 'none of'} "
              f"{'' if loaded[key] else ' '.join(HEAVY)}")
    return figures


def targets(figures: dict) -> list[T.Target]:
    """The import rows: ``from blocks import library`` <= 0.5 s; ``import blocks`` beside it.

    The figure is the import's CPU time (as the other benchmarks, best CPU time: on the shared machine
    the wall time also counts the other processes); the wall time is in the note.
    """
    base = dict(baseline=figures["numpy_cpu_s"], baseline_label="import numpy, CPU")
    lib_loads = ", ".join(figures["library_loads"]) or "nothing heavy"
    return [T.Target(T.IMPORT_LIBRARY, figures["library_cpu_s"], 0.5, "s",
                     note=f"CPU; wall {figures['library_s']:.3f} s; loads {lib_loads}", **base),
            T.Target(T.IMPORT_BLOCKS, figures["blocks_cpu_s"], 0.5, "s",
                     note=f"CPU; wall {figures['blocks_s']:.3f} s", **base)]


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
