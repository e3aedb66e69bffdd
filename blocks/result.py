"""Simulation results: named signals by port path, with the settings that produced them."""

from __future__ import annotations

import csv
import html
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import ResultFileError, UnknownNameError, suggest
from .files import atomic_write

__all__ = ["Result", "EventRecord", "component_names"]


def component_names(name: str, shape: Sequence[int]) -> list[str]:
    """The names of the components of a signal of port ``shape``, one naming everywhere (CSV, legend).

    ``name`` for a scalar, ``name[i]`` for a vector, ``name[i,j]`` for a matrix (row-major), the
    indexing of ``result[name][:, i, j]``.

    Parameters
    ----------
    name : str
        The signal (``"plant.y"``).
    shape : sequence of int
        Its port shape (without the sample axis).

    Returns
    -------
    list of str
    """
    if len(shape) == 0:
        return [name]
    return [f"{name}[{','.join(map(str, i))}]" for i in np.ndindex(*shape)]


@dataclass(frozen=True)
class EventRecord:
    """One event that fired.

    Attributes
    ----------
    time : float
        When the guard crossed zero [s] (located to the run's ``event_tol``).
    block : str
        Path of the leaf block that declares the event (``"sub.plant"``).
    name : str
        The event's declared name.
    direction : int
        ``+1`` for a rising crossing, ``-1`` for a falling one.
    """

    time: float
    block: str
    name: str
    direction: int

    def to_dict(self) -> dict[str, Any]:
        return {"time": self.time, "block": self.block, "name": self.name, "direction": self.direction}


@dataclass
class Result:
    """What a run produced.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    signals : dict of str to ndarray
        Recorded signals by path (``"plant.y"``), time first: shape ``(n, *port_shape)``.
    events : list of EventRecord
        Events that fired, in time order.
    params : dict
        Every parameter value used (``"leaf.name" -> value``).
    solver : dict
        The :class:`~blocks.SolverConfig` as a dict.
    context : Context
        The context at the final time (continue a run from it).
    status : str
        ``"ok"``, ``"terminated"`` (a terminal event ended the run) or ``"error"``.
    message : str
        Why the run ended early, if it did.
    stats : dict
        Counters (steps, function evaluations, wall time [s]).
    x : ndarray, shape (n, nx), or None
        The flat continuous state at every sample (with ``record_states=True``; else None).
    z : ndarray, shape (n, nz), or None
        The flat discrete state at every sample (with ``record_states=True``; else None).
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    events: list[EventRecord] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    solver: dict[str, Any] = field(default_factory=dict)
    context: Any = None
    status: str = "ok"
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict)
    x: np.ndarray | None = None
    z: np.ndarray | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        if name in ("t", "time"):
            return self.t
        try:
            return self.signals[name]
        except KeyError:
            raise UnknownNameError(f"no recorded signal '{name}'" + suggest(name, self.signals)
                                   + f" (recorded: {sorted(self.signals)}; pass record=[...] to simulate)",
                                   port=name) from None

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    @property
    def names(self) -> list[str]:
        return list(self.signals)

    def events_named(self, name: str) -> list[EventRecord]:
        """Events called ``name`` (or ``"block.name"``), in time order.

        Parameters
        ----------
        name : str
            An event's declared name (every block's event of that name) or ``"block.name"``
            (one block's).
        """
        return [e for e in self.events if e.name == name or f"{e.block}.{e.name}" == name]

    def metadata(self) -> dict[str, Any]:
        """Parameters, solver settings, status and events (JSON-ready)."""
        return {"params": self.params, "solver": self.solver, "status": self.status, "message": self.message,
                "events": [e.to_dict() for e in self.events], "stats": self.stats}

    # -- export ------------------------------------------------------------------
    def columns(self) -> tuple[list[str], np.ndarray]:
        """Column names (``plant.y[0]``...) and a 2-D array with time first."""
        names = ["t"]
        cols = [self.t.reshape(-1, 1)]
        for key, arr in self.signals.items():
            names += component_names(key, arr.shape[1:])
            cols.append(arr.reshape(arr.shape[0], -1))
        return names, np.hstack(cols) if cols else np.zeros((0, 0))

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write all signals as CSV (atomically); the metadata goes to ``<path>.json`` beside it.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file: a header ``t,plant.y[0],...`` (see :meth:`columns`; a matrix component's
            name, ``"c.y[0,1]"``, is quoted as the ``csv`` module quotes a field with a comma), then one
            row per sample at 17 significant digits.

        Returns
        -------
        Path
            The file written.

        Raises
        ------
        OutputFileError
            ``path`` is a folder, or the file cannot be written (see :func:`blocks.files.atomic_write`).
        """
        names, data = self.columns()

        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(names)  # "c.y[0,1]" has a comma: quoted

        def write(fh):
            fh.write(header.getvalue().encode())
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")

        out = atomic_write(path, write)
        atomic_write(str(path) + ".json", lambda fh: fh.write(json.dumps(self.metadata(), indent=2).encode()))
        return out

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write signals, time, recorded states and metadata to a compressed ``.npz`` (atomically).

        :meth:`from_npz` reads it back (everything but the context).

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file (numpy appends ``.npz`` to a name without it).

        Returns
        -------
        Path
            The file written.

        Raises
        ------
        OutputFileError
            ``path`` is a folder, or the file cannot be written.
        """
        arrays = {"t": self.t, **{f"signal:{k}": v for k, v in self.signals.items()}}
        arrays.update({f"state:{k}": v for k, v in (("x", self.x), ("z", self.z)) if v is not None})
        meta = json.dumps(self.metadata())
        return atomic_write(path, lambda fh: np.savez_compressed(fh, __metadata__=np.array(meta), **arrays))

    @classmethod
    def from_npz(cls, path: str | os.PathLike) -> "Result":
        """Read a result written by :meth:`to_npz` (no context; states if they were recorded).

        Raises
        ------
        ResultFileError
            ``path`` does not exist, is a folder, or is not an ``.npz`` written by :meth:`to_npz`.
        """
        p = os.fspath(path)
        if not os.path.exists(p):
            raise ResultFileError(f"cannot read a result from '{p}': the file does not exist; check the path.",
                                  path=p)
        if os.path.isdir(p):
            raise ResultFileError(f"cannot read a result from '{p}': it is a folder; give the .npz file written "
                                  f"by Result.to_npz.", path=p)
        try:
            if not zipfile.is_zipfile(p):  # numpy would try to unpickle it, and say so
                raise ResultFileError(f"'{p}' is not a result saved by Result.to_npz: an .npz file is a zip "
                                      f"archive, and this one is not (damaged, or another kind of file).", path=p)
            z = np.load(p, allow_pickle=False)
            with z:
                if "__metadata__" not in z.files or "t" not in z.files:
                    raise ResultFileError(f"'{p}' is an .npz archive but not a result saved by Result.to_npz (it "
                                          f"has no 't' and '__metadata__' arrays).", path=p)
                meta = json.loads(str(z["__metadata__"]))
                signals = {k[len("signal:"):]: z[k] for k in z.files if k.startswith("signal:")}
                states = {k: z[f"state:{k}"] if f"state:{k}" in z.files else None for k in ("x", "z")}
                return cls(z["t"], signals, [EventRecord(**e) for e in meta["events"]], meta["params"],
                           meta["solver"], None, meta["status"], meta["message"], meta.get("stats", {}), **states)
        except ResultFileError:
            raise
        except (zipfile.BadZipFile, EOFError, ValueError, KeyError, TypeError, OSError) as exc:
            raise ResultFileError(f"'{p}' is not a result saved by Result.to_npz, or it is damaged "
                                  f"({type(exc).__name__}: {exc}); save it again with Result.to_npz.",
                                  path=p) from None

    def plot(self, names: Sequence[str] | None = None, ax=None, **kwargs):
        """Plot signals against time on one axes (returns it); event times are thin vertical lines.

        Parameters
        ----------
        names : sequence of str, optional
            Signals to plot (every component of each); default every recorded signal.
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; default a new figure's.
        **kwargs
            Passed to ``ax.plot`` for every line (``lw=``, ``ls=``...).

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt
        if ax is None:
            _, ax = plt.subplots()
        for name in names or self.names:
            values = self[name]
            arr = values.reshape(len(self.t), -1)
            for j, label in enumerate(component_names(name, values.shape[1:])):  # the CSV's column names
                ax.plot(self.t, arr[:, j], label=label, **kwargs)
        for e in self.events:
            ax.axvline(e.time, color="0.8", lw=0.8, zorder=0)
        ax.set_xlabel("t [s]")
        ax.legend(loc="best", fontsize="small")
        return ax

    def __repr__(self) -> str:
        shown = [f"{n} {tuple(v.shape[1:])}" for n, v in list(self.signals.items())[:8]]
        if len(self.signals) > 8:
            shown.append(f"... {len(self.signals) - 8} more")
        span = f"[{self.t[0]:g}, {self.t[-1]:g}] s" if len(self.t) else "[]"
        solver = self.solver.get("solver", "?") + (" fused" if self.solver.get("fused") else "")
        settings = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self._settings())
        return (f"Result(status={self.status!r}, {len(self.t)} samples over t = {span}, solver={solver}"
                f"{' (' + settings + ')' if settings else ''}, signals=[{', '.join(shown)}], "
                f"events={len(self.events)})")

    def _settings(self) -> list[tuple[str, Any]]:
        keys = ("dt", "rtol", "atol", "record_dt", "max_step")
        return [(k, self.solver[k]) for k in keys if self.solver.get(k) is not None]

    def _repr_html_(self) -> str:
        """A notebook's view: status, solver settings, run statistics, and each signal with its shape."""
        e = html.escape
        span = f"{self.t[0]:g} to {self.t[-1]:g} s" if len(self.t) else "no samples"
        solver = str(self.solver.get("solver", "?")) + (" (fused)" if self.solver.get("fused") else "")
        settings = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in self._settings())
        stats = ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in self.stats.items() if isinstance(v, (int, float)) and not isinstance(v, bool))
        status = e(self.status) + (f": {e(self.message)}" if self.message else "")
        rows = "".join(f"<tr><td><code>{e(n)}</code></td><td>{e(str(tuple(v.shape[1:])))}</td>"
                       f"<td>{float(np.min(v)) if v.size else float('nan'):.4g}</td>"
                       f"<td>{float(np.max(v)) if v.size else float('nan'):.4g}</td></tr>"
                       for n, v in self.signals.items())
        return (f"<div><b>Result</b>: {status}; {len(self.t)} samples, t = {e(span)}; solver {e(solver)}"
                f"{' (' + e(settings) + ')' if settings else ''}; {len(self.events)} events"
                f"{'<br>' + e(stats) if stats else ''}"
                f"<table><tr><th>signal</th><th>shape</th><th>min</th><th>max</th></tr>{rows}</table></div>")
