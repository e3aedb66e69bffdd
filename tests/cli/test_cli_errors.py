"""``bfnn`` in subprocesses: bad options, bad output paths, read-only and full disks end in one line and an
exit code (2 usage, 1 failure), never a traceback."""

from __future__ import annotations

from importlib.metadata import version

import pytest

from bfnn_blocks.cli.main import build_parser, main
from cli_run import assert_one_line_error, bfnn, fill_disk, readonly

FAST = ("--t-final", "0.01", "--interpreted", "--no-progress")


def test_version():
    proc = bfnn("--version", cwd=".")
    assert proc.returncode == 0 and proc.stdout.strip() == f"bfnn (bfnn-cosim) {version('bfnn-cosim')}"


@pytest.mark.parametrize("command", ["paper", "sweep", "check", "export-fmu", "study"])
def test_unknown_flag_prints_the_subcommand_usage(tmp_path, command):
    args = ("arm", "x.fmu") if command == "export-fmu" else ("--out", "x")
    proc = bfnn(command, *args, "--no-such-flag", cwd=tmp_path)
    assert_one_line_error(proc, 2, "unrecognized arguments: --no-such-flag", f"bfnn {command}: error")
    assert f"usage: bfnn {command} " in proc.stderr and "COMMAND ..." not in proc.stderr


def test_negative_values_are_values_and_errors_print_plain_numbers(tmp_path):
    # -5 reaches the wall's check, whose message shows the number as typed, not array(-5.)
    for kw in ("-5", "-5e3", "--kw=-5"):
        args = ("--kw", kw) if not kw.startswith("--") else (kw,)
        proc = bfnn("paper", *args, "--out", "o", *FAST, cwd=tmp_path)
        last = assert_one_line_error(proc, 2, "parameter 'k_w' must be >= 0, got -5", "bfnn paper --help")
        assert "array(" not in last
    # a range that starts below zero is a value of --kw, not an unknown flag
    args = build_parser().parse_args(["sweep", "--kw", "-5:5:lin:3", "--gamma", "-1e-3", "--out", "o"])
    assert args.kw == [-5.0, 0.0, 5.0] and args.gamma == [-1e-3]


def test_workers_must_be_positive(tmp_path):
    for bad in ("0", "-2", "two"):
        proc = bfnn("sweep", "--kw", "100", "--workers", bad, "--out", "o", cwd=tmp_path)
        assert_one_line_error(proc, 2, "--workers")
        assert "usage: bfnn sweep" in proc.stderr
    assert build_parser().parse_args(["sweep", "--kw", "1", "--workers", "3", "--out", "o"]).workers == 3


def test_out_naming_an_existing_file(tmp_path):
    (tmp_path / "taken").write_text("keep me\n")
    proc = bfnn("paper", "--out", "taken", *FAST, cwd=tmp_path)
    assert_one_line_error(proc, 1, "OutputFileError", "'taken'", "is a file, not a folder")
    proc = bfnn("paper", "--out", "taken/sub", *FAST, cwd=tmp_path)
    assert_one_line_error(proc, 1, "'taken/sub'", "a part of the path is a file")
    proc = bfnn("export-fmu", "arm", "taken/arm.fmu", cwd=tmp_path)
    assert_one_line_error(proc, 1, "'taken'", "is a file, not a folder")
    (tmp_path / "folder").mkdir()
    proc = bfnn("export-fmu", "arm", "folder", cwd=tmp_path)
    assert_one_line_error(proc, 1, "'folder'", "is a folder", "folder/arm.fmu")
    assert (tmp_path / "taken").read_text() == "keep me\n" and not list((tmp_path / "folder").iterdir())


def test_read_only_file_system(tmp_path):
    ro = tmp_path / "ro"
    prefix = readonly(ro)
    proc = bfnn("paper", "--out", str(ro / "sub"), *FAST, cwd=tmp_path, prefix=prefix)
    assert_one_line_error(proc, 1, "cannot create output folder", str(ro / "sub"))
    # the folder exists but cannot be written: said before the run, not after it
    proc = bfnn("paper", "--out", str(ro), *FAST, cwd=tmp_path, prefix=prefix)
    last = assert_one_line_error(proc, 1, str(ro))
    assert "read-only" in last or "permission denied" in last or "not writable" in last
    proc = bfnn("export-fmu", "arm", str(ro / "arm.fmu"), cwd=tmp_path, prefix=prefix)
    assert_one_line_error(proc, 1, str(ro))


def test_full_disk_in_process(tmp_path, monkeypatch, capsys):
    """ENOSPC in the middle of a result file: exit 1, one line, no temporary and no partial file."""
    fill_disk(monkeypatch, room=1000)
    out = tmp_path / "o"
    assert main(["paper", "--out", str(out), "--t-final", "0.2", "--interpreted", "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("bfnn paper: OutputFileError: cannot write file") and "no space is left" in err[-1]
    assert "signals.csv" in err[-1] and sorted(p.name for p in out.iterdir()) == []


FULL_DISK = r"""
import errno, os, sys
import blocks.files as files
real = os.fdopen

class Full:
    def __init__(self, fh):
        self.fh, self.room = fh, 1000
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

files.os.fdopen = lambda fd, mode: Full(real(fd, mode))  # every result file runs out of space after 1000 bytes
from bfnn_blocks.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_full_disk_in_a_subprocess(tmp_path):
    """ENOSPC while `bfnn paper` writes its results, as a user sees it: exit 1, one line, nothing left."""
    import subprocess
    import sys
    from cli_run import env
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-c", FULL_DISK, "paper", "--out", str(out), *FAST], cwd=tmp_path,
                          env=env(), capture_output=True, text=True, timeout=120)
    last = assert_one_line_error(proc, 1, "bfnn paper: OutputFileError: cannot write file", "no space is left")
    assert "signals.csv" in last and sorted(p.name for p in out.iterdir()) == []
