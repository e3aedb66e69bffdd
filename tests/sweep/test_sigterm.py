"""SIGTERM (what ``timeout``, SLURM, ``docker stop`` and Kubernetes send) during ``blocks.sweep`` and ``bfnn sweep``
keeps the rows done so far as a valid CSV, as Ctrl-C does; the CLI exits 143 with one line."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import textwrap

import pytest

from blocks.sweeps.table import SweepTable

# a module the subprocess imports: a lag named "wall" (so bfnn sweep --kw applies), and metrics that send
# SIGTERM to their own process while the third run's metrics are taken
MODEL = textwrap.dedent('''
    import os, signal
    import blocks

    class Lag(blocks.Block):
        """x' = -k_w x + 1: x(t) = (1 - exp(-k_w t)) / k_w."""
        def __init__(self, name="wall"):
            super().__init__(name)
            self.declare_parameter("k_w", 1.0)
            self.declare_state((), 0.0)
            self.declare_output("y", (), self.calc_y, feedthrough=())

        def calc_y(self, ctx):
            return ctx.x

        def derivatives(self, ctx):
            return 1.0 - ctx.p["k_w"] * ctx.x

    def factory():
        b = blocks.DiagramBuilder()
        b.add(Lag())
        return b.build()

    CALLS = [0]

    def metrics(res):
        CALLS[0] += 1
        if CALLS[0] == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return {"y_final": float(res["wall.y"][-1])}
''')

SWEEP = textwrap.dedent('''
    import sys
    import blocks
    from blocks.errors import Terminated
    import termmodel as M
    try:
        blocks.sweep(M.factory, {"wall.k_w": [1.0, 2.0, 3.0, 4.0, 5.0]}, metrics=M.metrics, t_final=0.5,
                     simulate_kwargs={"dt": 1e-2}, progress=False, out=sys.argv[1], executor=sys.argv[2],
                     batch_size=1)
    except Terminated as e:
        print(e)
        sys.exit(143)
''')


def _exact(k: float, t: float = 0.5) -> float:
    return (1 - math.exp(-k * t)) / k


def _check_two_rows(path) -> None:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert len({len(r) for r in rows}) == 1  # a header and rows of the same width: a valid CSV
    table = SweepTable.from_csv(path)
    assert [r["run"] for r in table.rows] == [0, 1] and all(r["status"] == "ok" for r in table.rows)
    for r in table.rows:
        assert r["y_final"] == pytest.approx(_exact(r.get("wall.k_w", r.get("k_w"))), rel=1e-6)


@pytest.mark.parametrize("executor", ["serial", "batch"])
def test_blocks_sweep_keeps_its_rows_on_sigterm(tmp_path, executor):
    (tmp_path / "termmodel.py").write_text(MODEL)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "part.csv"
    proc = subprocess.run([sys.executable, "-c", SWEEP, str(out), executor], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 143, (proc.returncode, proc.stderr)
    assert "SIGTERM" in proc.stdout
    _check_two_rows(out)
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".part")]  # no temporary left


def test_bfnn_sweep_keeps_its_rows_on_sigterm(tmp_path):
    (tmp_path / "termmodel.py").write_text(MODEL)
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", "import sys; from bfnn_blocks.cli import main; sys.exit(main())",
                           "sweep", "--diagram", "termmodel:factory", "--metrics", "termmodel:metrics",
                           "--record", "wall.y", "--kw", "1,2,3,4,5", "--t-final", "0.5", "--dt", "0.01",
                           "--executor", "serial", "--no-progress", "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 143, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("bfnn sweep: terminated (SIGTERM)")
    assert os.listdir(out) == ["sweep.csv"]  # no plot of a cut sweep, no temporary
    _check_two_rows(out / "sweep.csv")
