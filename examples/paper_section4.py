"""
Section IV of the paper
=======================

Section IV of the paper: the BFNN impedance controller on the two-link arm against a wall.

Run: python examples/paper_section4.py [OUT_DIR]   (same as `bfnn paper --out OUT_DIR`)
"""

import json
import sys

from bfnn_blocks.scenario.paper_run import run_paper

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "out/paper"
    metrics = run_paper(out, t_final=20.0)
    print(json.dumps({k: metrics[k] for k in ("free_rms_mm", "contact_rms_xr_mm", "contact_force_peak_N",
                                               "nodes_final", "runtime_s")}, indent=2))
