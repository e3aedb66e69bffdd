"""The README's first example runs as printed and gives the analytic answer its comment states; the layout
page of the guide names every module where it is."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).parents[2] / "README.md"
LAYOUT = README.parent / "docs" / "guide" / "layout.md"


def _block_after(heading: str) -> str:
    text = README.read_text()
    section = text[text.index(heading):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_short_example_runs_and_matches_the_exact_solution(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # it writes run.csv
    ns: dict = {}
    exec(compile(_block_after("## A short example"), "README.md", "exec"), ns)
    # x1(10) = 2 e^-10 - e^-20, as the example's comment says
    assert abs(ns["x_final"][0] - (2 * np.exp(-10) - np.exp(-20))) < 1e-9
    assert (tmp_path / "run.csv").is_file() and (tmp_path / "run.csv.json").is_file()
    assert ns["sys"].nstates == 2
    assert abs(ns["fast"]["plant.y"][-1][0] - ns["x_final"][0]) < 1e-8


def _layout_entries() -> dict[str, str]:
    """The layout page's block as ``{folder: its text}``: a line that starts with ``name/`` opens an entry
    (indented: a subfolder of the last top-level one), the more indented lines below continue it."""
    text = LAYOUT.read_text()
    block = re.search(r"# Layout\n\n```\n(.*?)```", text, re.S).group(1)
    entries: dict[str, str] = {}
    top = current = None
    for line in block.splitlines():
        m = re.match(r"^( *)([a-z_]+)/(\s|$)", line)
        if m and len(m.group(1)) <= 2:
            name = m.group(2)
            if not m.group(1):
                top = current = name
            else:
                current = f"{top}/{name}"
            entries[current] = line[m.end(2) + 1:]
        elif current is not None:
            entries[current] += " " + line.strip()
    return entries


def test_the_layout_section_names_every_module_in_its_folder():
    """Every module (and C file) of the packages is named in its folder's entry, and every folder named exists."""
    root = README.parent
    entries = _layout_entries()
    for folder in entries:
        assert (root / folder).is_dir(), f"the layout page names '{folder}/', which does not exist"
    missing = []
    for pkg in ("blocks", "fmu", "bfnn_blocks"):
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix not in (".py", ".c", ".h") or f.name.startswith("_") or "vendor" in f.parts:
                continue
            folder = f.parent.relative_to(root).as_posix()
            words = re.findall(r"[A-Za-z_][A-Za-z0-9_]*", entries.get(folder, ""))
            if f.stem not in words:
                missing.append(f"{f.relative_to(root).as_posix()} (in the entry of {folder}/)")
    assert not missing, f"docs/guide/layout.md does not name: {missing}"
