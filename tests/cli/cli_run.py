"""Run ``bfnn`` in a subprocess, as a user would, and look at what it left in a folder."""

from __future__ import annotations

import errno
import fnmatch
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BIN = Path(sys.executable).parent / "bfnn"
ENTRY = [str(BIN)] if BIN.exists() else [sys.executable, "-c", "import sys; from bfnn_blocks.cli import main; "
                                                               "sys.exit(main())"]
RESULT_PATTERNS = ("*.png", "*.csv", "*.json")
PNG_END = b"IEND\xaeB`\x82"


def env(**extra: str) -> dict[str, str]:
    """The test environment plus headless plotting and ``extra``."""
    return {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1", **extra}


def bfnn(*args: str, cwd: Path, prefix: list[str] | None = None, timeout: float = 120,
         **popen) -> subprocess.CompletedProcess:
    """``bfnn ARGS`` in ``cwd``; ``prefix`` runs it under another command (a read-only mount)."""
    return subprocess.run([*(prefix or []), *ENTRY, *args], cwd=cwd, env=env(), capture_output=True, text=True,
                          timeout=timeout, **popen)


def assert_one_line_error(proc: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """Exit ``code``, no traceback, and a last stderr line that contains every one of ``words``."""
    text = proc.stdout + proc.stderr
    assert "Traceback" not in text, text
    assert proc.returncode == code, (proc.returncode, text)
    last = proc.stderr.strip().splitlines()[-1]
    for w in words:
        assert w in last, (w, last)
    return last


def readonly(folder: Path) -> list[str]:
    """A command prefix under which ``folder`` is on a read-only file system (``EROFS``).

    As root, permission bits do not stop writes, so an empty read-only tmpfs is mounted over it in a
    private mount namespace; as another user, removing the write bits is enough.
    """
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        folder.chmod(0o555)
        return []
    if shutil.which("unshare") is None:
        pytest.skip("needs unshare(1) to mount a read-only file system as root")
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o ro tmpfs '{folder}'"],
                           capture_output=True)
    if probe.returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here (no CAP_SYS_ADMIN)")
    return ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o ro tmpfs '{folder}' && exec \"$0\" \"$@\""]


def result_files(folder: Path) -> list[str]:
    """Names in ``folder`` matching ``*.png``, ``*.csv`` or ``*.json`` (hidden names included)."""
    return sorted(n for n in os.listdir(folder) if any(fnmatch.fnmatch(n, p) for p in RESULT_PATTERNS))


def assert_complete(path: Path) -> None:
    """A PNG that ends with its IEND chunk, a CSV whose rows all have the header's columns, valid JSON."""
    data = path.read_bytes()
    if path.suffix == ".png":
        assert data.startswith(b"\x89PNG") and data.endswith(PNG_END), f"{path.name} is partial"
    elif path.suffix == ".csv":
        header, *rows = data.decode().splitlines()
        assert rows, f"{path.name} has no rows"
        table = np.loadtxt(rows, delimiter=",", ndmin=2)
        assert table.shape[1] == len(header.split(",")), f"{path.name} is partial"
        assert data.endswith(b"\n")
    elif path.suffix == ".json":
        json.loads(data)


class FullDisk:
    """A file object that raises ``ENOSPC`` once ``room`` bytes are written (wraps ``os.fdopen``'s)."""

    def __init__(self, fh, room: int = 0):
        self.fh, self.room = fh, room

    def write(self, data):
        if len(data) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(data)
        return self.fh.write(data)

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()


def fill_disk(monkeypatch, room: int = 0) -> None:
    """Make every file :func:`blocks.files.atomic_write` opens run out of space after ``room`` bytes."""
    import blocks.files as files
    real = os.fdopen
    monkeypatch.setattr(files.os, "fdopen", lambda fd, mode: FullDisk(real(fd, mode), room))
