"""The differential test of the execution paths: random diagrams, every pair of paths agrees to 1e-9.

Fifty random diagrams of :mod:`diagrams` (sources switching on and off the step grid, saturations,
dead zones, discrete integrators and delays, transport delays, loops broken by states), built ten to a
diagram so that each path compiles once per ten: interpreted, fused and the compiled batch with three
parameter sets. Half the groups let a switching source drive the continuous part directly, half
only through a hold. The exported co-simulation FMU (run by FMPy, and re-imported as a block) is checked
on three diagrams of smooth sources without transport delays: its doStep does not yet land on known
switch times (a source's edges, a delay's ``t = delay``) nor hold the modes within its internal steps.
``make fuzz`` runs thousands (``tests/differential/fuzz.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

import diagrams as D

GROUPS = [(list(range(10 * g, 10 * g + 10)), g % 2 == 1) for g in range(5)]


@pytest.mark.parametrize("seeds, direct", GROUPS, ids=[f"seeds{s[0]}-{s[-1]}{'-direct' if d else ''}"
                                                        for s, d in GROUPS])
def test_interpreted_fused_and_batch_agree_on_random_diagrams(seeds, direct):
    drawn = D.packed(seeds, switch_into_continuous=direct)
    runs = D.run_paths(drawn)
    assert D.disagreements(runs) == []
    # the diagrams did something: most outputs moved (a dead zone may swallow a small input), and the
    # batch's parameter sets differ
    assert np.mean(np.ptp(runs["interpreted"], axis=0) > 0) >= 0.8
    assert np.max(np.abs(runs["batch1"] - runs["batch0"])) > 1e-3


@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_the_exported_fmu_and_its_reimport_agree_with_the_engine(seed, tmp_path):
    drawn = D.random_diagram(seed, smooth_only=True)
    runs = D.run_paths(drawn, fmu_dir=tmp_path)
    assert {"fmpy", "reimported"} <= set(runs)
    assert D.disagreements(runs) == []


def test_a_disagreement_is_found_and_written_as_a_reproducer(tmp_path):
    # the comparison is not blind: a perturbed run is reported, and its reproducer script runs
    drawn = D.random_diagram(3)
    runs = D.run_paths(drawn)
    runs["fused"] = runs["fused"] * (1 + 1e-8)
    bad = D.disagreements(runs)
    assert bad and all(("fused" in pair[:2]) for pair in bad)
    script = tmp_path / "repro.py"
    script.write_text(D.reproducer(drawn, bad))
    import subprocess
    import sys
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "fused - interpreted" in out.stdout
