"""Benchmark: ``make demo`` on a fresh clone (venv included) and ``make test``.

The repository's committed HEAD is cloned into a temporary folder (uncommitted changes are not in it)
and, there, with an empty compile cache (``BFNN_CACHE``):

1. ``make demo``: the venv (uv, or pip without it), the install, the paper scenario and its figures;
   the baseline is the same ``bfnn paper`` run again in that venv (the install and the compile done),
   so the ratio is what the set-up and the first compile add to the scenario itself;
2. ``make test`` in the same clone (its venv made, the test extras added by it); the baseline is
   ``pytest --collect-only`` there (importing and collecting every test).

Wall times (what a user waits for), with the load average beside them: on the shared machine they
count the other processes too. The package caches of the machine (uv's, pip's) are as they are.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import targets as T

ROOT = Path(__file__).resolve().parents[1]


def _timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    return time.perf_counter() - t0, proc


def _check(proc: subprocess.CompletedProcess, what: str) -> None:
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


def main(run_tests: bool = True) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="bfnn-setup-"))
    try:
        clone, cache = tmp / "clone", tmp / "cache"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "MAKEFLAGS", "MAKELEVEL", "MFLAGS")}
        env["BFNN_CACHE"] = str(cache)
        load0 = os.getloadavg()[0]
        demo_s, proc = _timed(["make", "demo", "OUT=out"], clone, env)
        _check(proc, "make demo")
        paper_s, proc = _timed([str(clone / ".venv" / "bin" / "bfnn"), "paper", "--out", "out/again"], clone,
                               {**env, "MPLBACKEND": "Agg"})
        _check(proc, "bfnn paper")
        figures = {"make_demo_s": demo_s, "bfnn_paper_warm_s": paper_s, "load_before": load0,
                   "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True,
                                            text=True).stdout.strip()}
        if run_tests:
            test_s, proc = _timed(["make", "test"], clone, env)
            tail = proc.stdout.strip().splitlines()[-1:] or [""]
            figures.update({"make_test_s": test_s, "make_test_status": proc.returncode, "make_test_last": tail[0]})
            collect_s, proc = _timed([str(clone / ".venv" / "bin" / "python"), "-m", "pytest", "--collect-only",
                                      "-q"], clone, {**env, "MPLBACKEND": "Agg"})
            _check(proc, "pytest --collect-only")
            figures["collect_only_s"] = collect_s
        figures["load_after"] = os.getloadavg()[0]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"setup_times: fresh clone of {figures['commit']}, empty compile cache, {os.cpu_count()} cores, "
          f"load {figures['load_before']:.1f} before, {figures['load_after']:.1f} after")
    print(f"  make demo (venv, install, paper)  : {demo_s:7.1f} s   (bfnn paper again, baseline: {paper_s:.1f} s)")
    if run_tests:
        print(f"  make test                         : {figures['make_test_s']:7.1f} s   "
              f"(pytest --collect-only, baseline: {figures['collect_only_s']:.1f} s)   {figures['make_test_last']}")
    return figures


def targets(figures: dict) -> list[T.Target]:
    """``make demo`` on a fresh clone <= 30 s, ``make test`` <= 3 min, wall times."""
    rows = [T.Target(T.MAKE_DEMO, figures["make_demo_s"], 30.0, "s", baseline=figures["bfnn_paper_warm_s"],
                     baseline_label="bfnn paper again, installed and compiled",
                     note=f"wall, load {figures['load_before']:.1f}; commit {figures['commit']}")]
    if "make_test_s" in figures:
        ok = figures["make_test_status"] == 0
        rows.append(T.Target(T.MAKE_TEST, figures["make_test_s"] if ok else float("nan"), 180.0, "s",
                             baseline=figures["collect_only_s"], baseline_label="pytest --collect-only",
                             note=f"wall, load {figures['load_after']:.1f}; {figures['make_test_last']}"))
    return rows


if __name__ == "__main__":
    main(run_tests="--no-test" not in sys.argv)
