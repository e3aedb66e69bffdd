"""An imported FMU block pickles: a diagram with one runs the same after unpickling in a fresh process (also
where the file is gone); one block shared by two threads is refused up front with FMUThreadError."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory):
    def lag():
        b = blocks.DiagramBuilder("lag")
        b.add(L.FirstOrderLowPass(0.25, name="f"))
        b.export_input("f.u", "u")
        b.export_output("f.y", "y")
        return b.build()
    root = tmp_path_factory.mktemp("lagfmu")
    return {kind: fmu.export_fmu(lag(), root / f"lag_{kind}.fmu", fmi_version=2, kind=kind, step=1e-3,
                                 default_experiment=(0.0, 1.0, 0.01)) for kind in ("cs", "me")}


def loop(path, kind="cs", release=None) -> blocks.Diagram:
    """A sine into the FMU; with ``release``, the source waits for it at its first call (a run in progress)."""
    b = blocks.DiagramBuilder("loop")
    b.add(fmu.load_fmu(path, name="plant", kind=kind, **({"step": 0.01} if kind == "cs" else {})))
    if release is None:
        b.add(L.Sine(1.0, 6.0, name="src"))
    else:
        started, go = release
        def wave(t):
            started.set()
            go.wait(60)
            return np.sin(6.0 * t)
        b.add(L.FromFunction(wave, name="src"))
    b.connect("src.y", "plant.u")
    return b.build()


RUN = textwrap.dedent('''
    import os, pickle, sys
    import blocks
    if len(sys.argv) > 3:
        os.remove(sys.argv[3])          # the FMU file is not here (another machine): rebuilt from the pickled bytes
    d = pickle.loads(open(sys.argv[1], "rb").read())
    res = blocks.simulate(d, 1.0, dt=1e-2)
    pickle.dump(res["plant.y"], open(sys.argv[2], "wb"))
''')


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_a_diagram_with_an_fmu_block_runs_the_same_after_unpickling(lag_fmu, tmp_path, kind):
    lag_fmu = lag_fmu[kind]
    d = loop(lag_fmu, kind)
    here = blocks.simulate(d, 1.0, dt=1e-2)["plant.y"]
    assert np.ptp(here) > 0.1
    copy = pickle.loads(pickle.dumps(d))  # in this process too: a new block with its own FMU instance
    np.testing.assert_array_equal(blocks.simulate(copy, 1.0, dt=1e-2)["plant.y"], here)
    moved = tmp_path / "moved.fmu"
    moved.write_bytes(lag_fmu.read_bytes())
    blob = pickle.dumps(loop(moved, kind))
    (tmp_path / "d.pkl").write_bytes(blob)
    for extra in ([], [str(moved)]):
        proc = subprocess.run([sys.executable, "-c", RUN, str(tmp_path / "d.pkl"), str(tmp_path / "y.pkl"), *extra],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        np.testing.assert_array_equal(pickle.loads((tmp_path / "y.pkl").read_bytes()), here)
    assert not moved.exists()


def test_one_fmu_block_in_two_threads_is_refused_up_front(lag_fmu):
    lag_fmu = lag_fmu["cs"]
    started, go = threading.Event(), threading.Event()
    d = loop(lag_fmu, release=(started, go))
    out: dict = {}

    def first():
        out["first"] = blocks.simulate(d, 1.0, dt=1e-2)["plant.y"]
    a = threading.Thread(target=first, name="runner-a")
    a.start()
    try:
        assert started.wait(60)  # thread a is inside its run, holding the FMU instance
        with pytest.raises(fmu.FMUThreadError, match=r"block 'plant'.*thread 'runner-a'.*its own block") as err:
            blocks.simulate(d, 1.0, dt=1e-2)
        assert err.value.block == "plant"
    finally:
        go.set()
        a.join(120)
    # nothing was disturbed: thread a's run equals a run alone, and the block is free again afterwards
    np.testing.assert_array_equal(out["first"], blocks.simulate(loop(lag_fmu), 1.0, dt=1e-2)["plant.y"])
    np.testing.assert_array_equal(blocks.simulate(d, 1.0, dt=1e-2)["plant.y"], out["first"])
