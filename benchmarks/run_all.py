"""Run the benchmarks of the project (``make bench``) and save their figures to out/benchmarks.json.

Every module of this folder that defines ``main() -> dict`` is a benchmark (no list to edit: a new
module takes part by existing). A module that also defines ``targets(figures) -> list[Target]``
(``targets.py``) reports on the performance targets: it runs once per repetition (two by default), each
repetition in a new, empty compile cache (``BFNN_CACHE``), so a compile figure is a cold one, and its
rows are printed after it and in the summary table at the end. The other modules run once.

``python benchmarks/run_all.py [NAME ...] [--repeat N]`` runs only the named modules
(``make bench BENCH="imports arm_wall_pd"``). A benchmark that fails is reported and the others still
run; the exit status is then 1.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from targets import TARGETS, Target, summary  # noqa: E402

NOT_BENCHMARKS = {"run_all", "targets"}


def discover() -> list[str]:
    """Names of the benchmark modules of this folder (those defining ``main``), alphabetically."""
    names = []
    for path in sorted(HERE.glob("*.py")):
        if path.stem in NOT_BENCHMARKS or path.stem.startswith("_"):
            continue
        if "def main(" in path.read_text():
            names.append(path.stem)
    return names


def _run(name: str, repetition: int) -> tuple[dict, list[Target]]:
    mod = importlib.import_module(name)
    print(f"\n=== {name} (repetition {repetition}) ===", flush=True)
    t0 = time.perf_counter()
    figures = mod.main()
    rows = list(mod.targets(figures)) if hasattr(mod, "targets") else []
    for row in rows:
        print(row.line())
    print(f"  ({name}: {time.perf_counter() - t0:.1f} s)", flush=True)
    return figures, rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="benchmark modules to run (default: all)")
    ap.add_argument("--repeat", type=int, default=2, help="repetitions of the modules with targets (default 2)")
    args = ap.parse_args(argv)
    available = discover()
    unknown = [n for n in args.names if n not in available]
    if unknown:
        ap.error(f"no benchmark module {unknown}; there are: {', '.join(available)}")
    names = args.names or available
    with_targets = [n for n in names if hasattr(importlib.import_module(n), "targets")]
    figures: dict[str, list] = {n: [] for n in names}
    rows: list[list[Target]] = []
    failed: list[str] = []
    saved_cache = os.environ.get("BFNN_CACHE")
    for rep in range(1, max(args.repeat, 1) + 1):
        cache = tempfile.mkdtemp(prefix="bfnn-bench-cache-")
        os.environ["BFNN_CACHE"] = cache   # an empty compile cache per repetition: compiles are cold ones
        rep_rows: list[Target] = []
        try:
            for name in names if rep == 1 else with_targets:
                try:
                    f, r = _run(name, rep)
                except Exception:  # a broken benchmark must not hide the others' figures
                    traceback.print_exc()
                    failed.append(f"{name} (repetition {rep})")
                    continue
                figures[name].append(f)
                rep_rows.extend(r)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
            if saved_cache is None:
                os.environ.pop("BFNN_CACHE", None)
            else:
                os.environ["BFNN_CACHE"] = saved_cache
        rows.append(rep_rows)
    measured = {r.name for rep_rows in rows for r in rep_rows}
    missing = [t for t in TARGETS if t not in measured] if not args.names else []
    print(f"\n=== targets ({len(rows)} repetitions; [baseline of the same run]) ===")
    print(summary(rows))
    for name in missing:
        print(f"  (no benchmark reports '{name}' yet)")
    out = Path(os.environ.get("OUT", "out")) / "benchmarks.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"targets": [[r.as_dict() for r in rep_rows] for rep_rows in rows],
                               "figures": figures, "failed": failed}, indent=2, default=str))
    print(f"\nfigures written to {out}")
    if failed:
        print(f"FAILED: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
