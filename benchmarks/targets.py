"""The rows of the target table: what a benchmark module contributes to ``make bench``.

A benchmark module takes part in ``make bench`` by defining ``main() -> dict`` (it measures, prints its
own report and returns its figures, saved in ``out/benchmarks.json``). To report on a target it also
defines ``targets(figures) -> list[Target]``, which turns those figures into rows; a module with targets
runs once per repetition (``run_all.py`` makes two), so each target is measured twice in one
``make bench``. A row compares the figure with its limit and with a baseline measured in the same run:

>>> row = Target("from blocks import library", 0.31, 0.5, "s", baseline=0.12, baseline_label="import numpy")
>>> row.met, round(row.ratio, 2)
(True, 2.58)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# The targets, by the names their rows carry (a benchmark module uses these constants, so
# the summary can say which target no module reports yet).
COLD_COMPILE_PAPER = "cold compile, paper loop"
COLD_COMPILE_ARM_WALL_PD = "cold compile, arm-wall-pd"
WARM_START = "warm start, import blocks to the first step of a cached fused loop"
IMPORT_LIBRARY = "from blocks import library"
IMPORT_BLOCKS = "import blocks"
MAKE_DEMO = "make demo on a fresh clone, venv included"
MAKE_TEST = "make test"
PAPER_FUSED = "paper loop fused, 20 s simulated"
PAPER_BATCH = "256 paper-scenario runs in one batch"
ARM_WALL_PD_VS_NUMBA = "arm-wall-pd fused, 20 s simulated, within 1.2 x a numba loop"
PAPER_INTERPRETED = "paper loop interpreted, within 1.2 x the monolithic numpy loop"
CHAIN_STEP_GROWTH = "Gain/Integrator chain 250 -> 2000 blocks: interpreted step time grows <= 9 x"
CHAIN_COMPILE_GROWTH = "Gain/Integrator chain 250 -> 2000 blocks: fused cold compile grows <= 9 x"
CHAIN_NEIGHBOURS = "Gain/Integrator chain: no size near 500 blocks 5 x slower than its neighbours"
TARGETS = (COLD_COMPILE_PAPER, COLD_COMPILE_ARM_WALL_PD, WARM_START, IMPORT_LIBRARY, IMPORT_BLOCKS, MAKE_DEMO,
            MAKE_TEST, PAPER_FUSED, PAPER_BATCH, ARM_WALL_PD_VS_NUMBA, PAPER_INTERPRETED, CHAIN_STEP_GROWTH,
            CHAIN_COMPILE_GROWTH, CHAIN_NEIGHBOURS)


@dataclass(frozen=True)
class Target:
    """One target as measured in one repetition.

    Parameters
    ----------
    name : str
        The target, as it is worded (one line of the table).
    measured : float
        The figure measured, in ``unit``.
    limit : float
        The target value in ``unit``: met when ``measured <= limit``.
    unit : str
        Unit of ``measured``, ``limit`` and ``baseline`` ("s", "ms", "us").
    baseline : float
        The same run's baseline in ``unit`` (a monolithic loop, a bare interpreter start, ...); ``nan``
        when the target has none.
    baseline_label : str
        What the baseline is, in a few words.
    note : str
        Anything a reader needs to judge the figure (agreement with a reference, what was cached).
    """

    name: str
    measured: float
    limit: float
    unit: str
    baseline: float = math.nan
    baseline_label: str = ""
    note: str = ""

    @property
    def met(self) -> bool:
        """Whether the figure is within its limit (a non-finite figure is not)."""
        return math.isfinite(self.measured) and self.measured <= self.limit

    @property
    def ratio(self) -> float:
        """``measured / baseline`` (``nan`` without a baseline)."""
        if not (math.isfinite(self.baseline) and self.baseline > 0):
            return math.nan
        return self.measured / self.baseline

    def line(self) -> str:
        """One printed line: figure, limit, verdict, baseline and ratio."""
        base = ""
        if math.isfinite(self.baseline):
            base = f"   baseline {_fmt(self.baseline, self.unit)} ({self.baseline_label}), ratio {self.ratio:.3g} x"
        note = f"   [{self.note}]" if self.note else ""
        return (f"  TARGET {self.name}: {_fmt(self.measured, self.unit)} (<= {_fmt(self.limit, self.unit)}: "
                f"{'met' if self.met else 'NOT met'}){base}{note}")

    def as_dict(self) -> dict:
        """The row for ``out/benchmarks.json``."""
        return {"name": self.name, "measured": self.measured, "limit": self.limit, "unit": self.unit,
                "baseline": self.baseline, "baseline_label": self.baseline_label, "ratio": self.ratio,
                "met": self.met, "note": self.note}


def _fmt(value: float, unit: str) -> str:
    return f"{value:.3g} {unit}" if math.isfinite(value) else "n/a"


def summary(rows_per_repetition: list[list[Target]]) -> str:
    """The table of every target over the repetitions: figure [baseline] of each, limit, verdict.

    Parameters
    ----------
    rows_per_repetition : list of list of Target
        The rows of each repetition, in the order they were measured.

    Returns
    -------
    str
        A plain-text table, one line per target (a target missing from a repetition shows ``-``).
    """
    names: list[str] = []
    for rows in rows_per_repetition:
        for r in rows:
            if r.name not in names:
                names.append(r.name)
    n = len(rows_per_repetition)
    header = ["target", "limit"] + [f"run {i + 1} [baseline]" for i in range(n)] + ["met"]
    table = [header]
    for name in names:
        found = [next((r for r in rows if r.name == name), None) for rows in rows_per_repetition]
        first = next(r for r in found if r is not None)
        cells = [name, f"<= {_fmt(first.limit, first.unit)}"]
        for r in found:
            if r is None:
                cells.append("-")
            else:
                base = f" [{_fmt(r.baseline, r.unit)}]" if math.isfinite(r.baseline) else ""
                cells.append(_fmt(r.measured, r.unit) + base)
        verdicts = {r.met for r in found if r is not None}
        cells.append("yes" if verdicts == {True} else "no" if verdicts == {False} else "mixed")
        table.append(cells)
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
