"""Which signals a run records, and the buffers that hold them."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..errors import BlockRuntimeError, UnknownNameError, suggest
from ..shapes import ShapeCast

__all__ = ["resolve_signals", "Recorder"]


def _exported_aliases(diagram: Any, prefix: str = "") -> dict[str, tuple[str, str]]:
    """Every diagram-level output path (at any level) and the leaf output behind it."""
    from ..flatten import _resolve_out
    from ..diagram import Diagram
    out: dict[str, tuple[str, str]] = {}
    for name, ref in diagram.exported_outputs.items():
        out[prefix + name] = _resolve_out(diagram, ref, prefix)
    for cname, child in diagram.children.items():
        if isinstance(child, Diagram):
            out.update(_exported_aliases(child, prefix + cname + "."))
    return out


def resolve_signals(diagram: Any, record: Sequence[str] | None) -> dict[str, tuple[str, str]]:
    """Map each requested signal name to the leaf output port behind it.

    ``None`` records every leaf output and every exported output, except the outputs of the
    :class:`~blocks.shapes.ShapeCast` blocks the builder inserted (the same value as their input,
    in another shape); named explicitly, they are recorded too.
    """
    flat = diagram.flat
    leaf_ports = {f"{p}.{n}": (p, n) for p, n in flat.order}
    aliases = _exported_aliases(diagram)
    if record is None:
        chosen = {k: v for k, v in leaf_ports.items() if not isinstance(flat.leaves[v[0]], ShapeCast)}
        for k, v in aliases.items():
            chosen.setdefault(k, v)
        return chosen
    if isinstance(record, str):
        record = [record]
    chosen = {}
    known = {**leaf_ports, **aliases}
    for name in record:
        if name not in known:
            raise UnknownNameError(f"cannot record '{name}': no such output port" + suggest(name, known)
                                   + " (give 'block.port' paths, e.g. 'plant.y')", port=name)
        chosen[name] = known[name]
    return chosen


class Recorder:
    """Preallocated (or growing) buffers of recorded signals.

    Parameters
    ----------
    evaluator : Evaluator
    signals : dict of str to (leaf path, port)
    capacity : int
        Initial number of rows (grows by doubling when exceeded).
    record_states : bool
        Also keep the flat continuous and discrete states.
    """

    def __init__(self, evaluator: Any, signals: dict[str, tuple[str, str]], capacity: int,
                 record_states: bool = False) -> None:
        self.ev = evaluator
        self.refs = dict(signals)
        self.names = list(signals)
        self.index = [evaluator.port_index[signals[n]] for n in self.names]
        self.shapes = [evaluator.shapes[i] for i in self.index]
        capacity = max(int(capacity), 2)
        self.t = np.empty(capacity)
        self.bufs = [np.empty((capacity,) + tuple(s)) for s in self.shapes]
        self.pairs = list(zip(self.bufs, self.index))
        self.record_states = record_states
        if record_states:
            self.x = np.empty((capacity, evaluator.layout.nx))
            self.z = np.empty((capacity, evaluator.layout.nz))
        self.n = 0

    def _grow(self) -> None:
        cap = 2 * len(self.t)
        self.t = np.resize(self.t, cap)
        self.bufs = [np.concatenate([b, np.empty_like(b)]) for b in self.bufs]
        self.pairs = list(zip(self.bufs, self.index))
        if self.record_states:
            self.x = np.concatenate([self.x, np.empty_like(self.x)])
            self.z = np.concatenate([self.z, np.empty_like(self.z)])

    def sample(self, t: float, X: np.ndarray | None = None) -> None:
        """Store the present output values (the evaluator must have run ``eval_all`` at ``t``)."""
        k = self.n
        if k >= len(self.t):
            self._grow()
        self.t[k] = t
        V = self.ev.V
        try:
            for buf, i in self.pairs:
                buf[k] = V[i]
        except np.exceptions.ComplexWarning:  # raised as an error during a run (see Run.run)
            self._complex(t)
        if self.record_states:
            self.x[k] = self.ev.E if X is None else X
            self.z[k] = self.ev.Z
        self.n = k + 1

    def _complex(self, t: float) -> None:
        """Name the recorded output that turned complex at ``t``."""
        for name, i, shape in zip(self.names, self.index, self.shapes):
            if np.iscomplexobj(self.ev.V[i]):
                block, port = self.refs[name]
                raise BlockRuntimeError(
                    f"block '{block}' failed at t = {t:.9g} s: output '{port}' returned a complex value, whose "
                    f"imaginary part would be dropped: return a real array of shape {tuple(shape)} (as declared "
                    f"by declare_output; take .real or abs() where a complex intermediate is meant)",
                    time=t, block=block, port=port)
        raise

    def replace_last(self, t: float, X: np.ndarray | None = None) -> None:
        """Re-take the last sample if it was at ``t`` (after updates changed the values there)."""
        if self.n and abs(self.t[self.n - 1] - t) <= 1e-12 * max(1.0, abs(t)):
            self.n -= 1
        self.sample(t, X)

    def signals(self) -> dict[str, np.ndarray]:
        n = self.n
        return {name: buf[:n].copy() for name, buf in zip(self.names, self.bufs)}

    def times(self) -> np.ndarray:
        return self.t[: self.n].copy()
