"""Result files: modes follow the umask, writes are atomic and clean up, bad paths give typed errors naming
them; the compile cache survives a read-only folder and a full disk."""

from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

import blocks
from blocks.errors import BlocksError, OutputFileError, ResultFileError
from blocks.files import atomic_write
from blocks.result import Result
from cli_run import env, fill_disk, readonly


@pytest.fixture
def umask():
    """Set a umask for the test (restored after it)."""
    saved = os.umask(0o022)
    os.umask(saved)

    def set_(mask):
        os.umask(mask)
    yield set_
    os.umask(saved)


def _modes(folder: Path) -> dict[str, int]:
    return {p.name: stat.S_IMODE(p.stat().st_mode) for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640)])
def test_every_result_file_follows_the_umask(tmp_path, umask, mask, mode):
    from bfnn_blocks.cli.main import main
    from bfnn_blocks.scenario.paper_run import run_paper
    from bfnn_blocks.stability.report import StabilityReport
    umask(mask)
    paper = tmp_path / "paper"
    run_paper(paper, t_final=0.05, fused=False, progress=False)
    r = Result(np.linspace(0, 1, 3), {"a": np.ones(3)})
    r.to_csv(tmp_path / "misc" / "run.csv")
    r.to_npz(tmp_path / "misc" / "run.npz")
    StabilityReport([], [], []).write_json(tmp_path / "misc" / "stability.json")
    assert main(["sweep", "--kw", "500,800", "--t-final", "0.01", "--executor", "serial", "--no-progress",
                 "--out", str(tmp_path / "sweep")]) == 0
    found = {**_modes(paper), **_modes(tmp_path / "misc"), **_modes(tmp_path / "sweep")}
    assert set(found) == {"signals.csv", "metrics.json", "fig5_path.png", "fig6_tracking.png", "fig7_nodes.png",
                          "contact_force.png", "run.csv", "run.csv.json", "run.npz", "stability.json", "sweep.csv",
                          "sweep.png"}
    assert found == dict.fromkeys(found, mode)


def test_atomic_write_cleans_up_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "t.csv"
    target.write_text("old\n")

    def fails(fh):
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, fails)
    assert os.listdir(tmp_path) == ["t.csv"] and target.read_text() == "old\n"
    seen = []
    atomic_write(target, lambda fh: seen.append(os.path.basename(os.readlink(f"/proc/self/fd/{fh.fileno()}"))))
    assert seen[0].startswith(".t.csv.") and seen[0].endswith(".part")  # matches no *.csv pattern
    # a symbolic link keeps pointing at the (replaced) file
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    atomic_write(link, lambda fh: fh.write(b"new\n"))
    assert link.is_symlink() and target.read_text() == "new\n"


def test_a_pipe_is_written_in_place(tmp_path):
    """A device or pipe (``/dev/null``, a FIFO) is written into, never replaced by a regular file."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    atomic_write(fifo, lambda fh: fh.write(b"through the pipe"))
    reader.join(10)
    assert got == [b"through the pipe"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_full_disk_is_a_typed_error_and_leaves_nothing(tmp_path, monkeypatch):
    target = tmp_path / "run.csv"
    target.write_text("previous run\n")
    fill_disk(monkeypatch, room=10)
    r = Result(np.arange(5.0), {"a": np.ones(5)})
    with pytest.raises(OutputFileError, match=f"cannot write file '{target}': no space is left") as e:
        r.to_csv(target)
    assert e.value.errno == errno.ENOSPC and e.value.path == str(target) and isinstance(e.value, OSError)
    assert os.listdir(tmp_path) == ["run.csv"] and target.read_text() == "previous run\n"


def test_to_csv_onto_a_folder(tmp_path):
    r = Result(np.arange(3.0), {"a": np.ones(3)})
    with pytest.raises(OutputFileError, match=f"cannot write file '{tmp_path}': it is a folder; give a file name"):
        r.to_csv(tmp_path)
    assert os.listdir(tmp_path) == []


def test_from_npz_on_files_that_are_not_results(tmp_path):
    good = Result(np.arange(3.0), {"a": np.arange(3.0) * 2}, params={"b.k": 1.0}).to_npz(tmp_path / "r.npz")
    back = Result.from_npz(good)
    np.testing.assert_array_equal(back["a"], [0.0, 2.0, 4.0])
    assert back.params == {"b.k": 1.0}
    (tmp_path / "text.npz").write_text("not a zip")
    np.savez(tmp_path / "other.npz", x=np.ones(2))
    (tmp_path / "cut.npz").write_bytes(Path(good).read_bytes()[:200])
    with zipfile.ZipFile(tmp_path / "junk.npz", "w") as z:
        z.writestr("t.npy", b"garbage")
        z.writestr("__metadata__.npy", b"garbage")
    cases = {"text.npz": "is not a zip archive|an .npz file is a zip archive", "other.npz": "has no 't' and",
             "cut.npz": "an .npz file is a zip archive", "junk.npz": "damaged", ".": "it is a folder",
             "missing.npz": "does not exist"}
    for name, words in cases.items():
        with pytest.raises(ResultFileError, match=words) as e:
            Result.from_npz(tmp_path / name)
        assert str(tmp_path / name) in str(e.value) and isinstance(e.value, BlocksError)


def test_fmu_path_that_is_a_folder(tmp_path):
    fmu = pytest.importorskip("fmu")
    from fmu.importer.errors import NotAnFMUError
    with pytest.raises(NotAnFMUError, match="is a folder; expected an .fmu file"):
        fmu.FMUBlock(tmp_path)


# -- the compile cache ------------------------------------------------------------------------------------

FUSED_RUN = r"""
import numpy as np, blocks
from blocks import library as L
b = blocks.DiagramBuilder()
b.add(L.Integrator(x0=[1.0], name="i")); b.add(L.Gain(np.array([[-2.0 - %r]]), name="k"))
b.connect("i.y", "k.u"); b.connect("k.y", "i.u")
d = b.build()
res = blocks.simulate(d, 1.0, solver="rk4", dt=1e-3, fused=True)
print(repr(float(res["i.y"][-1, 0])))
"""


def test_read_only_cache_falls_back_with_one_warning(tmp_path):
    cache = tmp_path / "ro-cache"
    prefix = readonly(cache)
    seed = np.random.default_rng().random()  # a source no cache holds
    proc = subprocess.run([*prefix, sys.executable, "-c", FUSED_RUN % seed], env=env(BFNN_CACHE=str(cache)),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rate = 2.0 + seed  # RK4 on x' = -a x: (1 - h a + (h a)^2/2 - (h a)^3/6 + (h a)^4/24)^1000
    h = 1e-3 * rate
    assert float(proc.stdout) == pytest.approx((1 - h + h ** 2 / 2 - h ** 3 / 6 + h ** 4 / 24) ** 1000, rel=1e-12)
    warnings = [ln for ln in proc.stderr.splitlines() if "cannot be used" in ln]
    assert len(warnings) == 1 and str(cache) in warnings[0] and "private temporary cache" in warnings[0]
    assert "Traceback" not in proc.stderr


def test_full_disk_leaves_no_temporary_in_the_cache(tmp_path, monkeypatch):
    from blocks.compiled import compile as comp
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    fill_disk(monkeypatch)
    with pytest.raises(BlocksError, match="cannot be stored in the cache.*no space is left"):
        comp.compile_source(f"double f(double x) {{ return x * {np.random.default_rng().random()!r}; }}\n",
                            ("-O0",), stem="batch")
    assert os.listdir(tmp_path) == []
