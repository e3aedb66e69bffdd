"""Names of states, inputs, outputs and signals, with components, as linearize and trim take them.

* a top-level diagram input or output by its name: ``"u"``, ``"y[1]"``;
* a signal, that is an output port of a leaf block, by its path: ``"plant.y"``, ``"robot.arm.q[0]"``;
* a continuous state by the path of its block: ``"plant"``, ``"plant[1]"``.

``[i]`` picks one component (row-major flat index for matrix-shaped ports; ``[i,j]`` is accepted too).
python-control does not allow ``.`` in signal names, so the labels of a returned system replace it
by ``_`` (python-control's own delimiter for interconnected systems): ``"plant.y[1]"`` is labelled
``"plant_y[1]"``, the state of block ``plant`` ``"plant_x[0]"``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..context import layout_of
from ..errors import UnknownNameError, suggest

__all__ = ["Selection", "select", "label"]

_NAME = re.compile(r"^(?P<base>[^\[\]\s]+)(?:\[(?P<idx>[^\]]*)\])?$")


@dataclass(frozen=True)
class Selection:
    """Some components of one named quantity.

    Attributes
    ----------
    kind : {"input", "output", "signal", "state"}
        Top-level input, top-level output, leaf output port, or continuous state.
    base : str
        The name without components (``"plant.y"``).
    ref : tuple of str or None
        ``(leaf path, port)`` for a signal or a top-level output.
    shape : tuple of int
        Declared shape of the whole quantity.
    index : tuple of int
        Selected flat (row-major) indices.
    text : str
        The name as given.
    """

    kind: str
    base: str
    ref: tuple[str, str] | None
    shape: tuple[int, ...]
    index: tuple[int, ...]
    text: str

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    def labels(self) -> list[str]:
        """python-control labels of the selected components."""
        stem = self.base.replace(".", "_") + ("_x" if self.kind == "state" else "")
        if self.shape == ():
            return [stem]
        return [f"{stem}[{k}]" for k in self.index]


def label(name: str) -> str:
    """A python-control signal label for a diagram name (``.`` becomes ``_``)."""
    return name.replace(".", "_")


def _candidates(diagram: Any, kinds: tuple[str, ...]) -> dict[str, tuple[str, Any]]:
    flat = diagram.flat
    out: dict[str, tuple[str, Any]] = {}
    if "state" in kinds:
        for path, slot in layout_of(diagram).x_slots.items():
            out[path] = ("state", (None, slot.shape))
    if "input" in kinds:
        for name, port in diagram.input_ports.items():
            out.setdefault(name, ("input", (None, tuple(port.shape))))
    if "output" in kinds:
        for name, ref in flat.outputs.items():
            out.setdefault(name, ("output", (ref, tuple(flat.leaves[ref[0]].output_ports[ref[1]].shape))))
    if "signal" in kinds:
        for path, block in flat.leaves.items():
            for pname, port in block.output_ports.items():
                out.setdefault(f"{path}.{pname}", ("signal", ((path, pname), tuple(port.shape))))
    return out


_WHAT = {"state": "block with a continuous state", "input": "diagram input", "output": "diagram output",
         "signal": "signal (leaf output port)"}


def select(diagram: Any, name: Any, kinds: tuple[str, ...], keyword: str) -> Selection:
    """Resolve ``name`` to a :class:`Selection` of one of ``kinds``.

    Parameters
    ----------
    diagram : Diagram
        The diagram the name belongs to.
    name : str
        ``"base"`` or ``"base[i]"``.
    kinds : tuple of str
        Accepted kinds, in order of preference.
    keyword : str
        The keyword the name was passed with (for the error message).

    Raises
    ------
    UnknownNameError
        naming the keyword, with the closest valid names.
    """
    if not isinstance(name, str):
        raise UnknownNameError(f"{keyword}: names are strings such as 'plant.y' or 'plant.y[0]', got {name!r}",
                               port=str(name))
    m = _NAME.match(name)
    cands = _candidates(diagram, kinds)
    what = " or ".join(_WHAT[k] for k in kinds)
    if m is None or m.group("base") not in cands:
        base = m.group("base") if m else name
        hint = suggest(base, cands)
        listing = sorted(cands)
        shown = ", ".join(listing[:12]) + (", ..." if len(listing) > 12 else "")
        raise UnknownNameError(f"{keyword}: no {what} named {name!r}.{hint or ''} (valid: {shown or 'none'})",
                               port=name)
    base = m.group("base")
    kind, (ref, shape) = cands[base]
    n = int(np.prod(shape)) if shape else 1
    idx_text = m.group("idx")
    if idx_text is None:
        index = tuple(range(n))
    else:
        try:
            parts = tuple(int(p) for p in idx_text.split(","))
        except ValueError:
            raise UnknownNameError(f"{keyword}: bad component in {name!r}; write '{base}[i]' with an integer i",
                                   port=name) from None
        if shape == ():
            raise UnknownNameError(f"{keyword}: {base!r} is a scalar; name it without a component ('{base}')",
                                   port=name)
        if len(parts) == 1 and 0 <= parts[0] < n:
            index = parts
        elif len(parts) == len(shape) and all(0 <= p < s for p, s in zip(parts, shape)):
            index = (int(np.ravel_multi_index(parts, shape)),)
        else:
            raise UnknownNameError(f"{keyword}: component {idx_text} is out of range for {base!r} of shape "
                                   f"{shape} (flat indices 0..{n - 1})", port=name)
    return Selection(kind, base, ref, shape, index, name)
