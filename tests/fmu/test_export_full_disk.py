"""``export_fmu`` onto a full disk: a typed error naming the file and the reason, and no file at the target
(a 16 kB tmpfs where this machine lets a test mount one in its own namespace, and an injected ENOSPC)."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

import blocks
import fmu
from blocks import library as L


def lag_diagram() -> blocks.Diagram:
    b = blocks.DiagramBuilder("lag")
    b.add(L.FirstOrderLowPass(0.5, name="f"))
    b.export_input("f.u", "u")
    b.export_output("f.y", "y")
    return b.build()


EXPORT = textwrap.dedent('''
    import sys
    sys.path.insert(0, sys.argv[2])
    import fmu
    from test_export_full_disk import lag_diagram
    try:
        fmu.export_fmu(lag_diagram(), sys.argv[1])
    except fmu.FMUWriteError as e:
        print("FMUWriteError", e.errno, e.path, e, sep="|")
''')


def test_export_onto_a_full_tmpfs_leaves_nothing(tmp_path):
    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1) to mount a private tmpfs")
    mnt = tmp_path / "small"
    mnt.mkdir()
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=16k tmpfs '{mnt}'"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs in a private namespace here: {probe.stderr.strip()}")
    target = mnt / "lag.fmu"
    here = os.path.dirname(os.path.abspath(__file__))
    # the mount lives in the namespace of this one command: nothing is left mounted afterwards
    script = (f"mount -t tmpfs -o size=16k tmpfs '{mnt}' && '{sys.executable}' -c \"$0\" '{target}' '{here}' "
              f"&& ls -A '{mnt}'")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script, EXPORT], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    kind, code, path, message = lines[0].split("|", 3)
    assert kind == "FMUWriteError" and int(code) == errno.ENOSPC and path == str(target)
    assert "no space is left on the device" in message and "'lag'" in message
    assert lines[1:] == []  # the folder is empty: no truncated .fmu, no temporary


class _Full:
    """A file object that takes ``room`` bytes and then fails as a full disk does."""

    def __init__(self, fh, room: int) -> None:
        self.fh, self.room = fh, room

    def write(self, data) -> int:
        if len(data) > self.room:
            self.fh.write(bytes(data[: self.room]))
            self.fh.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return self.fh.write(data)

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()


def test_export_with_an_injected_enospc_leaves_nothing(tmp_path, monkeypatch):
    import blocks.files as files
    real_fdopen, real_copyfile = os.fdopen, shutil.copyfile
    target = tmp_path / "out" / "lag.fmu"
    target.parent.mkdir()

    def fdopen(fd, mode="r", *a, **k):  # every file the package writes atomically
        return _Full(real_fdopen(fd, mode, *a, **k), 4096)

    def copyfile(src, dst, *a, **k):  # a plain copy onto the target would fill the disk the same way
        if os.path.dirname(os.path.abspath(dst)) != str(target.parent):
            return real_copyfile(src, dst, *a, **k)
        with open(src, "rb") as s, _Full(open(dst, "wb"), 4096) as d:
            shutil.copyfileobj(s, d)
        return dst
    monkeypatch.setattr(files.os, "fdopen", fdopen)
    monkeypatch.setattr(shutil, "copyfile", copyfile)
    with pytest.raises(fmu.FMUWriteError, match="no space is left on the device") as err:
        fmu.export_fmu(lag_diagram(), target)
    assert isinstance(err.value, fmu.FMUExportError) and isinstance(err.value, OSError)
    assert err.value.errno == errno.ENOSPC and err.value.path == str(target)
    assert os.listdir(target.parent) == []
    monkeypatch.undo()
    fmu.export_fmu(lag_diagram(), target)  # with room, the same call writes a whole FMU
    import zipfile
    with zipfile.ZipFile(target) as zf:
        assert "modelDescription.xml" in zf.namelist() and zf.testzip() is None
