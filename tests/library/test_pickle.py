"""Every class of ``blocks.library`` pickles (no local lambdas), and a diagram of each runs the same after
unpickling in a fresh process: bit for bit, since the same code does the same IEEE operations."""

from __future__ import annotations

import inspect
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np

import blocks
from blocks import library as L

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _pickle_cases import CASES, case_diagram  # noqa: E402

T_FINAL, DT = 0.3, 1e-2


def library_classes() -> list[str]:
    """Every public block class of the library (what a new class must be added to CASES for)."""
    return sorted(n for n, c in vars(L).items() if inspect.isclass(c) and issubclass(c, blocks.Block)
                  and not n.startswith("_"))


def test_every_library_class_has_a_case():
    assert sorted(CASES) == library_classes()


RUN = textwrap.dedent('''
    import pickle, sys
    import blocks
    diagrams = pickle.load(open(sys.argv[1], "rb"))   # the cases module is imported by the unpickling itself
    out = {n: blocks.simulate(d, {t}, dt={dt}).signals for n, d in diagrams.items()}
    pickle.dump(out, open(sys.argv[2], "wb"))
''').replace("{t}", repr(T_FINAL)).replace("{dt}", repr(DT))


def test_every_library_block_pickles_and_runs_the_same_in_a_fresh_process(tmp_path):
    diagrams = {n: case_diagram(n) for n in CASES}
    here = {n: blocks.simulate(d, T_FINAL, dt=DT).signals for n, d in diagrams.items()}
    blobs = {}
    for n, d in diagrams.items():
        blobs[n] = pickle.dumps(d)  # fails with the name of the class whose instance holds a local lambda
    with open(tmp_path / "d.pkl", "wb") as fh:
        pickle.dump({n: pickle.loads(b) for n, b in blobs.items()}, fh)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(os.path.abspath(__file__)),
                                                        os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", RUN, str(tmp_path / "d.pkl"), str(tmp_path / "r.pkl")], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    there = pickle.loads((tmp_path / "r.pkl").read_bytes())
    for n in CASES:
        assert set(there[n]) == set(here[n]), n
        for sig in here[n]:
            np.testing.assert_array_equal(there[n][sig], here[n][sig], err_msg=f"{n}: {sig}")
        moved = any(np.ptp(np.asarray(v, dtype=float)) > 0 for k, v in here[n].items() if not k.startswith("src"))
        assert moved or n in ("Constant", "Terminator"), n  # the block's own outputs are not trivially equal
