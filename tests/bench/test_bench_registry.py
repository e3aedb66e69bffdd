"""``make bench``'s registry: which modules are benchmarks, and the target table of two repetitions."""

from __future__ import annotations

import math
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))

import run_all  # noqa: E402
from targets import TARGETS, Target, summary  # noqa: E402


def test_every_module_with_a_main_is_a_benchmark_and_the_support_modules_are_not():
    names = run_all.discover()
    on_disk = {p.stem for p in BENCH.glob("*.py") if "def main(" in p.read_text()} - {"run_all"}
    assert set(names) == on_disk
    assert {"imports", "arm_wall_pd", "paper_scenario"} <= set(names)
    assert "targets" not in names and "run_all" not in names
    assert names == sorted(names)


def test_a_target_is_met_at_or_below_its_limit_and_a_missing_figure_is_not_met():
    assert Target("t", 0.5, 0.5, "s").met
    assert not Target("t", 0.51, 0.5, "s").met
    assert not Target("t", math.nan, 0.5, "s").met
    assert math.isnan(Target("t", 0.4, 0.5, "s").ratio)           # no baseline, no ratio
    assert Target("t", 0.3, 0.5, "s", baseline=0.1).ratio == 0.3 / 0.1


def test_the_summary_has_one_line_per_target_with_both_repetitions_and_the_verdict():
    first = [Target("a", 0.2, 0.5, "s", baseline=0.1), Target("b", 2.0, 1.0, "s")]
    second = [Target("a", 0.6, 0.5, "s", baseline=0.1)]
    lines = summary([first, second]).splitlines()
    assert lines[0].split() == ["target", "limit", "run", "1", "[baseline]", "run", "2", "[baseline]", "met"]
    a = next(line for line in lines if line.startswith("a "))
    b = next(line for line in lines if line.startswith("b "))
    assert "0.2 s [0.1 s]" in a and "0.6 s [0.1 s]" in a and a.split()[-1] == "mixed"
    assert b.split()[-2:] == ["-", "no"]                              # not measured in run 2, missed in run 1


def test_the_issue_targets_have_distinct_names():
    assert len(set(TARGETS)) == len(TARGETS)
