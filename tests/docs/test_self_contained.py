"""The product stands alone: no source, test, document or build file points at a machine's folders or at
notes outside the repository (a user of the package has neither)."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).parents[2]
SUFFIXES = {".py", ".md", ".c", ".h", ".toml", ".cfg", ".txt", ".json", ".yml", ".yaml"}
SKIP_DIRS = {"vendor", "out", "build", "dist", "node_modules", "_build", "auto_examples"}   # vendor/: the FMI standard's headers, verbatim
# spelt in pieces so that this file does not match itself
FORBIDDEN = re.compile("|".join([r"/wo" + r"rk/", r"/tm" + r"p/", r"/ho" + r"me/", r"/Us" + r"ers/",
                                 r"(?<![\w-])sha" + r"red/", r"desi" + r"gn note"]), re.I)


def _files():
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = sorted(d for d in dirs if not (d.startswith(".") or d in SKIP_DIRS or d.endswith(".egg-info")
                                                 or d == "__pycache__"))
        for name in sorted(files):
            path = Path(folder) / name
            if path.suffix in SUFFIXES or name == "Makefile":
                yield path.relative_to(ROOT), path


def test_no_file_points_at_machine_paths_or_outside_notes():
    hits = []
    for rel, path in _files():
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{rel}:{n}: {line.strip()[:120]}")
    assert not hits, "paths of a machine or notes outside the repository:\n" + "\n".join(hits)


def test_the_scan_sees_the_files_it_must():
    seen = {rel.as_posix() for rel, _ in _files()}
    assert {"README.md", "Makefile", "pyproject.toml", "blocks/simulator.py", "fmu/c/core.c",
            "tests/docs/test_self_contained.py"} <= seen
    assert not any(s.startswith("fmu/c/vendor/") for s in seen)
    assert FORBIDDEN.search("see " + "/tm" + "p/x") and not FORBIDDEN.search("a tempfile.mkdtemp() folder")


def test_user_documents_carry_no_development_history():
    """README, the guide, the packages, examples and benchmarks speak to users: no issue numbers or rounds of work."""
    history = re.compile(r"\b[Ii]ssue[- ]?#?\d+|\bround \d+\b|#\d{1,4}\b(?![0-9a-fA-F])")
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")),
             *(f for d in ("blocks", "fmu", "bfnn_blocks", "benchmarks", "examples") for f in sorted((ROOT / d).rglob("*.py")))]
    hits = [f"{p.relative_to(ROOT)}:{n}: {line.strip()[:100]}"
            for p in pages if "_build" not in p.parts
            for n, line in enumerate(p.read_text().splitlines(), 1) if history.search(line)]
    assert not hits, "development history in user documents:\n" + "\n".join(hits)
    assert history.search("as issue 15 asks") and not history.search("RK4, order 4")
