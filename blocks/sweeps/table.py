"""The table a parameter sweep returns: one row per run, CSV round trip, a column as an array, a plot."""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import ParameterError
from ..files import atomic_write

__all__ = ["SweepTable", "STATUS_COLUMNS"]

STATUS_COLUMNS = ("status", "error", "runtime_s")


@dataclass
class SweepTable:
    """Results of a sweep, one row per run in grid order.

    Attributes
    ----------
    param_names : list of str
        The swept names (grid keys), in grid order.
    metric_names : list of str
        Metric names, in the order the metrics function first returned them.
    rows : list of dict
        ``{"run": i, <param>: value, "status": "ok" | "error", "error": text, "runtime_s": s, <metric>: float}``;
        a failed run has no metric values (NaN in :meth:`column`, empty in the CSV).
    """

    param_names: list[str]
    metric_names: list[str]
    rows: list[dict[str, Any]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def columns(self) -> list[str]:
        return ["run", *self.param_names, *STATUS_COLUMNS, *self.metric_names]

    @property
    def ok(self) -> list[dict[str, Any]]:
        """Rows of runs that completed."""
        return [r for r in self.rows if r["status"] == "ok"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Rows of runs that raised."""
        return [r for r in self.rows if r["status"] != "ok"]

    def to_dicts(self) -> list[dict[str, Any]]:
        """The rows as plain dicts (copies), every column present (``None`` where a value is missing)."""
        return [{c: r.get(c) for c in self.columns} for r in self.rows]

    def column(self, name: str) -> np.ndarray:
        """One numeric column as floats (NaN where missing or not a number), shape (n_rows,).

        Parameters
        ----------
        name : str
            A column: a swept parameter (``"plant.k"``), a metric, ``"run"`` or ``"runtime_s"``.

        Raises
        ------
        UnknownNameError
            for a column the table does not have (with the nearest name).
        """
        if name not in self.columns:
            from ..errors import UnknownNameError, suggest
            raise UnknownNameError(f"sweep table has no column '{name}'" + suggest(name, self.columns)
                                   + f" (columns: {self.columns})", parameter=name)
        out = np.full(len(self.rows), np.nan)
        for i, r in enumerate(self.rows):
            v = r.get(name)
            if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
                out[i] = float(v)
        return out

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the table as CSV, atomically (a reader never sees a half-written file).

        Floats are written with 17 significant digits, so :meth:`from_csv` reads back the same values;
        non-scalar parameter values are JSON.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file: one row per run, the columns of :attr:`columns`.

        Returns
        -------
        Path
            The file written.

        Raises
        ------
        OutputFileError
            ``path`` is a folder, or the file cannot be written.
        """
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for r in self.rows:
            w.writerow([_cell(r.get(c)) for c in self.columns])
        data = buf.getvalue().encode()
        return atomic_write(path, lambda fh: fh.write(data))

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> "SweepTable":
        """Read a table written by :meth:`to_csv`."""
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = list(reader)
        try:
            i_status = header.index("status")
            i_metric = header.index("runtime_s") + 1
        except ValueError:
            raise ParameterError(f"{path} is not a sweep table (no status/runtime_s columns)") from None
        params, metrics = header[1:i_status], header[i_metric:]
        table = cls(params, metrics, [])
        for cells in rows:
            row: dict[str, Any] = {}
            for name, text in zip(header, cells):
                if name == "run":
                    row[name] = int(text)
                elif name in ("status", "error"):
                    row[name] = text
                elif text != "":
                    row[name] = _parse(text)
            table.rows.append(row)
        return table

    def plot(self, x: str, metrics: Sequence[str] | None = None, *, group: str | None = None,
             logx: bool | None = None, fig=None):
        """One panel per metric against parameter ``x``; one line per value of ``group``; returns the figure.

        Failed runs are marked with a red x at the bottom of each panel.

        Parameters
        ----------
        x : str
            The parameter column on the horizontal axis.
        metrics : sequence of str, optional
            Metric columns, one panel each; default every metric.
        group : str, optional
            A second parameter column: one line per value of it.
        logx : bool, optional
            Logarithmic horizontal axis; default when every ``x`` is positive and they span
            more than a factor of 50.
        fig : matplotlib.figure.Figure, optional
            Figure to draw in (it should be empty); default a new one.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt
        names = list(metrics or self.metric_names)
        xs = self.column(x)
        if fig is None:
            fig = plt.figure(figsize=(6.4, 2.2 * max(1, len(names)) + 0.6))
        axes = fig.subplots(max(1, len(names)), 1, sharex=True, squeeze=False)[:, 0]
        failed = np.array([r["status"] != "ok" for r in self.rows], dtype=bool)
        if logx is None:
            pos = xs[np.isfinite(xs)]
            logx = bool(pos.size and np.all(pos > 0) and pos.max() / pos.min() > 50)
        keys = [r.get(group) for r in self.rows] if group else [None] * len(self.rows)
        levels = list(dict.fromkeys(keys))
        for ax, name in zip(axes, names):
            ys = self.column(name)
            for level in levels:
                sel = np.array([k == level for k in keys])
                order = np.argsort(np.where(sel, xs, np.inf), kind="stable")[:int(sel.sum())]
                ax.plot(xs[order], ys[order], "o-", ms=3, lw=1,
                        label=None if group is None else f"{group} = {level:g}" if isinstance(level, float)
                        else f"{group} = {level}")
            if failed.any():
                ax.plot(xs[failed], np.full(failed.sum(), np.nanmin(ys) if np.isfinite(ys).any() else 0.0),
                        "rx", label="failed run")
            if failed.any() or group:
                ax.legend(loc="best", fontsize="small")
            ax.set_ylabel(name)
            ax.grid(True, alpha=0.3)
            if logx:
                ax.set_xscale("log")
        axes[-1].set_xlabel(x)
        fig.tight_layout()
        return fig


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return json.dumps(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, str):
        return v
    return json.dumps(np.asarray(v).tolist())


def _parse(text: str) -> Any:
    try:
        return float(text) if any(c in text for c in ".eEn") else int(text)
    except ValueError:
        pass
    try:
        return json.loads(text)
    except ValueError:
        return text
