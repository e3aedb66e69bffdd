"""Ctrl-C and kill -9 during ``bfnn paper``: exit 130 with one line; never a partial ``*.png``/``*.csv``/``*.json``,
and after Ctrl-C no temporary file at all."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from cli_run import ENTRY, assert_complete, env, result_files

FINAL = {"signals.csv", "metrics.json", "fig5_path.png", "fig6_tracking.png", "fig7_nodes.png", "contact_force.png"}
ARGS = ("--t-final", "0.3", "--interpreted", "--no-progress")

# bfnn paper, stopped by signal SIG from inside the writer of TARGET, after part of it is written
KILL_MID_WRITE = r"""
import io, os, signal, sys
import numpy as np
import matplotlib.figure
target, sig = sys.argv[1], getattr(signal, sys.argv[2])
real_savetxt, real_savefig = np.savetxt, matplotlib.figure.Figure.savefig

def name(f):  # the file's path, also for a file object opened from a descriptor
    try:
        return os.readlink(f"/proc/self/fd/{f.fileno()}")
    except (AttributeError, OSError):
        return str(getattr(f, "name", f))

def savetxt(fh, data, *a, **k):
    real_savetxt(fh, data[: len(data) // 2], *a, **k)
    fh.flush()
    os.kill(os.getpid(), sig)
    real_savetxt(fh, data[len(data) // 2:], *a, **k)

def savefig(self, f, *a, **k):
    if target not in name(f):
        return real_savefig(self, f, *a, **k)
    buf = io.BytesIO()
    real_savefig(self, buf, *a, **{**k, "format": "png"})
    data = buf.getvalue()
    if hasattr(f, "write"):
        f.write(data[: len(data) // 2]); f.flush()
    else:
        open(f, "wb").write(data[: len(data) // 2])
    os.kill(os.getpid(), sig)
    f.write(data[len(data) // 2:]) if hasattr(f, "write") else open(f, "ab").write(data[len(data) // 2:])

if target == "signals.csv":
    np.savetxt = savetxt
else:
    matplotlib.figure.Figure.savefig = savefig
from bfnn_blocks.cli import main
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGKILL"])
@pytest.mark.parametrize("target", ["signals.csv", "fig6_tracking.png"])
def test_signal_in_the_middle_of_a_write(tmp_path, sig, target):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", KILL_MID_WRITE, target, sig, "paper", "--out", str(out), *ARGS],
                          env=env(), capture_output=True, text=True, timeout=120)
    names = os.listdir(out)
    for n in result_files(out):  # what has a final pattern is whole
        assert n in FINAL, names
        assert_complete(out / n)
    assert target not in names  # the file being written when the signal came is not there
    if sig == "SIGINT":
        assert proc.returncode == 130, proc.stderr
        assert "Traceback" not in proc.stdout + proc.stderr
        assert proc.stderr.strip().splitlines()[-1].startswith("bfnn paper: interrupted")
        assert set(names) < FINAL, names  # no temporary left
    else:
        assert proc.returncode == -signal.SIGKILL
        leftovers = set(names) - FINAL  # the temporary of the killed write, hidden and not a result pattern
        assert all(n.startswith(".") and n.endswith(".part") for n in leftovers), names


def test_ctrl_c_while_simulating(tmp_path):
    """A real Ctrl-C from the terminal, at some time during the run: 130, one line, nothing partial or temporary."""
    out = tmp_path / "out"
    err = tmp_path / "stderr"
    with open(err, "w") as fh:
        p = subprocess.Popen([*ENTRY, "paper", "--out", str(out), "--t-final", "20", "--interpreted"],
                             env=env(), stdout=subprocess.DEVNULL, stderr=fh, text=True)
        deadline = time.monotonic() + 60
        while "run/s" not in err.read_text() and "s/run" not in err.read_text() and "%|" not in err.read_text():
            assert p.poll() is None and time.monotonic() < deadline, err.read_text()
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        code = p.wait(timeout=60)
    text = err.read_text()
    assert code == 130 and "Traceback" not in text, text
    assert text.strip().splitlines()[-1] == ("bfnn paper: interrupted; files already written are complete, "
                                             "nothing else was written")
    assert os.listdir(out) == []
