"""A damaged library in the compile cache (truncated, zeroed, garbled) is found by its recorded size and
SHA-256, compiled again with a warning, and the run that needed it succeeds (fused and batch paths)."""

from __future__ import annotations

import ctypes
import logging
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from blocks.compiled import compile as comp


def truncate(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def zero(p: Path) -> None:
    p.write_bytes(bytes(p.stat().st_size))


def garble(p: Path) -> None:  # the same size, 64 bytes in the middle flipped: only the hash sees it
    data = bytearray(p.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(b ^ 0xFF for b in data[mid:mid + 64])
    p.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [truncate, zero, garble])
def test_a_damaged_cached_library_is_compiled_again(tmp_path, monkeypatch, caplog, damage):
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    k = float(np.random.default_rng().integers(2, 10**9))  # a source no other test compiled
    src = f"double f(double x) {{ return x * {k!r}; }}\n"
    lib, _, cached = comp.compile_source(src, ("-O0",), stem="damage")
    assert not cached and comp.library_intact(lib)
    good = Path(lib).read_bytes()
    damage(Path(lib))
    assert Path(lib).read_bytes() != good and not comp.library_intact(lib)
    with caplog.at_level(logging.WARNING, logger="blocks"):
        again, _, cached = comp.compile_source(src, ("-O0",), stem="damage")
    assert again == lib and not cached and comp.library_intact(lib)
    assert any("damaged" in r.getMessage() and Path(lib).name in r.getMessage() for r in caplog.records)
    f = ctypes.CDLL(lib).f  # the rebuilt library loads and computes (never loaded before in this process)
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    assert f(3.0) == 3.0 * k
    assert comp.compile_source(src, ("-O0",), stem="damage")[2]  # and is a cache hit from then on


RUN = textwrap.dedent('''
    import json, logging, sys
    import blocks
    from blocks import library as L
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    b = blocks.DiagramBuilder()
    b.add(L.Sine(1.0, 1.5, name="s"))
    b.add(L.FirstOrderLowPass(0.37, name="f"))
    b.connect("s.y", "f.u")
    d = b.build()
    fused = blocks.simulate(d, 1.0, dt=1e-2, fused=True)["f.y"]
    batch = blocks.batch_simulate(d, [{"f.tau": 0.37}, {"f.tau": 0.5}], 1.0, dt=1e-2)[0]["f.y"]
    print(json.dumps([float(fused[-1]), float(batch[-1])]))
''')


@pytest.mark.parametrize("damage", [truncate, garble])
def test_runs_heal_a_damaged_cache(tmp_path, damage):
    env = {**__import__("os").environ, "BFNN_CACHE": str(tmp_path / "cache")}

    def run() -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=300)
    first = run()
    assert first.returncode == 0, first.stderr
    libs = sorted((tmp_path / "cache").glob("*.so"))
    assert libs
    for lib in libs:  # every library of the diagram: the warm-start entry and the compile path both meet it
        damage(lib)
    second = run()
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout
    assert second.stderr.count("is damaged") >= len(libs), second.stderr
    third = run()  # healed: no warning any more
    assert third.returncode == 0 and "damaged" not in third.stderr and third.stdout == first.stdout
