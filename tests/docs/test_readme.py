"""The README's first example runs as printed and gives the analytic answer its comment states."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).parents[2] / "README.md"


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
