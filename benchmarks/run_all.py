"""Run every benchmark of the project and save their figures to out/benchmarks.json."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> None:
    figures = {}
    import arm_wall_pd
    figures["arm_wall_pd"] = arm_wall_pd.main()
    for name in ("double_integrator", "paper_scenario", "sweep_kw", "fmu_step", "paper_study"):
        if (HERE / f"{name}.py").exists():
            mod = __import__(name)
            print()
            figures[name] = mod.main()
    out = Path(os.environ.get("OUT", "out")) / "benchmarks.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(figures, indent=2))
    print(f"\nfigures written to {out}")


if __name__ == "__main__":
    main()
