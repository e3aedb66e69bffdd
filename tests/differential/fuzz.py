"""``make fuzz``: the differential test of the execution paths on thousands of random diagrams.

Every diagram of :mod:`diagrams` (seeds ``--start`` to ``--start + --n - 1``, ``--pack`` to a build) runs
interpreted, fused and in a SIMD batch of three parameter sets; every ``--fmu-every``-th seed also runs as
an exported co-simulation FMU (FMPy) and re-imported. Each disagreement beyond 1e-9 relative, and each
path that fails where another runs, is written to ``--out`` as a script that rebuilds the diagram and
shows it. Half the seeds let switching sources drive the continuous part directly, half through holds;
the FMU runs take smooth sources (its doStep does not land on the sources' known switch times).

    python tests/differential/fuzz.py --n 2000 --out out/fuzz
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import diagrams as D  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="number of random diagrams")
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--pack", type=int, default=20, help="diagrams built (and compiled) together")
    ap.add_argument("--fmu-every", type=int, default=50, help="every k-th seed also as an FMU (0: none)")
    ap.add_argument("--out", default="out/fuzz", help="folder of the reproducers")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    counts = {"diagrams": 0, "disagreeing": 0, "failed": 0, "fmu": 0}
    seeds = list(range(args.start, args.start + args.n))
    for g in range(0, len(seeds), args.pack):
        group = seeds[g:g + args.pack]
        direct = (g // args.pack) % 2 == 1
        jobs = [(group, direct, False, None)]
        jobs += [([s], False, True, "fmu") for s in group if args.fmu_every and s % args.fmu_every == 0]
        for seeds_, direct_, smooth, fmu in jobs:
            drawn = D.packed(seeds_, direct_, smooth)
            try:
                with tempfile.TemporaryDirectory() as tmp:
                    runs = D.run_paths(drawn, fmu_dir=tmp if fmu else None, simd=True)
                bad, error = D.disagreements(runs), None
            except Exception:  # noqa: BLE001 - a path that fails is a finding too
                bad, error = [], traceback.format_exc(limit=3)
            counts["diagrams" if not fmu else "fmu"] += len(seeds_)
            if bad or error:
                counts["disagreeing" if bad else "failed"] += 1
                name = out / f"disagree_seed{seeds_[0]}{'_fmu' if fmu else ''}.py"
                name.write_text(D.reproducer(drawn, bad, error, with_fmu=bool(fmu)))
                print(f"seeds {seeds_[0]}..{seeds_[-1]}: {len(bad)} disagreements, error={error is not None} "
                      f"-> {name}", flush=True)
        print(f"{counts['diagrams']} diagrams, {counts['fmu']} as FMUs, {counts['disagreeing']} builds "
              f"disagreeing, {counts['failed']} failed ({time.perf_counter() - started:.0f} s)", flush=True)
    return 1 if counts["disagreeing"] or counts["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
