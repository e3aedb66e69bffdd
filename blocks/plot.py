"""A picture of a diagram with matplotlib alone (no Graphviz binary needed): :func:`plot_diagram`.

Layout: at every level the blocks are placed in columns by the longest path from the
diagram's sources along the wires (wires that close a loop are ignored for that, and
drawn as return wires below the blocks), ordered within a column by the mean height of
their sources. A subdiagram is either drawn expanded (a framed group laid out the same way,
its exported ports on the frame) or collapsed (one box with its exported ports). Each box
shows the block's name and class and its port names; each wire runs from an output port
(right edge) to an input port (left edge). :func:`diagram_svg` renders the same picture as
SVG text (for notebooks), through Graphviz's ``dot`` when it is installed.
"""

from __future__ import annotations

import io
import shutil
import subprocess
from dataclasses import dataclass, field
from typing import Any

__all__ = ["plot_diagram", "diagram_svg"]

_W, _ROW, _PAD, _GAP_X, _GAP_Y = 1.9, 0.32, 0.35, 1.1, 0.45


@dataclass
class _Box:
    name: str
    child: Any
    w: float
    h: float
    x: float = 0.0
    y: float = 0.0                       # lower-left corner, relative to the parent frame
    inner: "_Level | None" = None        # an expanded subdiagram


@dataclass
class _Level:
    diagram: Any
    boxes: dict[str, _Box]
    w: float
    h: float
    ins: list[str] = field(default_factory=list)
    outs: list[str] = field(default_factory=list)


def _ports_height(n_in: int, n_out: int) -> float:
    return max(0.85, _ROW * (max(n_in, n_out) + 1) + 0.25)


def _columns(names: list[str], edges: list[tuple[str, str]]) -> dict[str, int]:
    succ: dict[str, list[str]] = {n: [] for n in names}
    for a, b in edges:
        succ[a].append(b)
    # drop the wires that close loops (back edges of a depth-first search) to get a DAG
    state: dict[str, int] = {}
    back: set[tuple[str, str]] = set()

    def dfs(n: str) -> None:
        state[n] = 1
        for m in succ[n]:
            if state.get(m) == 1:
                back.add((n, m))
            elif m not in state:
                dfs(m)
        state[n] = 2

    has_pred = {b for a, b in edges if a != b}
    for n in [n for n in names if n not in has_pred] + names:
        if n not in state:
            dfs(n)
    col = {n: 0 for n in names}
    for _ in range(len(names)):
        changed = False
        for a, b in edges:
            if (a, b) not in back and a != b and col[b] < col[a] + 1:
                col[b] = col[a] + 1
                changed = True
        if not changed:
            break
    return col


def _layout(diagram: Any, expand: bool) -> _Level:
    # a nested diagram is a child of the diagram's own class (no import of .diagram, which imports this module)
    boxes: dict[str, _Box] = {}
    for name, child in diagram.children.items():
        if isinstance(child, type(diagram)) and expand:
            inner = _layout(child, expand)
            boxes[name] = _Box(name, child, inner.w + 2 * _PAD, inner.h + 2 * _PAD + 0.3, inner=inner)
        else:
            boxes[name] = _Box(name, child, _W, _ports_height(len(child.input_ports), len(child.output_ports)))
    names = list(boxes)
    edges = [(c.src_block, c.dst_block) for c in diagram.connections]
    col = _columns(names, edges)
    ncol = max(col.values(), default=-1) + 1
    by_col: list[list[str]] = [[n for n in names if col[n] == k] for k in range(ncol)]
    widths = [max(boxes[n].w for n in c) for c in by_col]
    heights = [sum(boxes[n].h for n in c) + _GAP_Y * (len(c) - 1) for c in by_col]
    total_h = max(heights, default=1.0)
    x = 0.0
    centre: dict[str, float] = {}
    for k, c in enumerate(by_col):
        preds = {n: [centre[a] for a, b in edges if b == n and a in centre] for n in c}
        c.sort(key=lambda n: -(sum(preds[n]) / len(preds[n])) if preds[n] else 0.0)
        y = (total_h + heights[k]) / 2
        for n in c:
            bx = boxes[n]
            y -= bx.h
            bx.x, bx.y = x + (widths[k] - bx.w) / 2, y
            centre[n] = y + bx.h / 2
            y -= _GAP_Y
        x += widths[k] + _GAP_X
    n_back = sum(1 for c in diagram.connections if col[c.dst_block] <= col[c.src_block])
    margin = 0.25 * n_back          # room below for the return wires
    for bx in boxes.values():
        bx.y += margin
    return _Level(diagram, boxes, max(x - _GAP_X, _W), total_h + margin,
                  list(diagram.exported_inputs), list(diagram.exported_outputs))


def _port_y(box_y: float, h: float, names: list[str], name: str) -> float:
    # ports spread evenly below the title lines
    k = names.index(name)
    return box_y + (h - 0.28) * (1 - (k + 1) / (len(names) + 1))


def _anchors(box: _Box, ox: float, oy: float) -> dict[tuple[str, str], tuple[float, float]]:
    x, y = ox + box.x, oy + box.y
    ins, outs = list(box.child.input_ports), list(box.child.output_ports)
    out = {("in", n): (x, _port_y(y, box.h, ins, n)) for n in ins}
    out.update({("out", n): (x + box.w, _port_y(y, box.h, outs, n)) for n in outs})
    return out


def _wire(ax: Any, p: tuple[float, float], q: tuple[float, float], bottom: float, lane: int, color: str,
          k: int = 0) -> None:
    (x0, y0), (x1, y1) = p, q
    if x1 > x0 + 0.05:
        # the vertical run in the middle, staggered per wire so parallel wires stay apart
        xm = x0 + 0.5 * (x1 - x0) + 0.09 * ((k % 7) - 3) * min(1.0, (x1 - x0) / 1.5)
        xs, ys = [x0, xm, xm, x1], [y0, y0, y1, y1]
    else:  # a return wire: out to the right, along its own lane below the blocks, back in from the left
        yb = bottom + 0.12 + 0.22 * lane
        dx = 0.12 + 0.08 * (lane % 6)
        xs, ys = [x0, x0 + dx, x0 + dx, x1 - dx, x1 - dx, x1], [y0, y0, yb, yb, y1, y1]
    ax.plot(xs, ys, color=color, lw=1.1, solid_joinstyle="round", zorder=1)
    ax.annotate("", xy=(x1, y1), xytext=(x1 - 0.12, y1),
                arrowprops=dict(arrowstyle="-|>", color=color, lw=1.1, shrinkA=0, shrinkB=0), zorder=2)


def _draw(ax: Any, level: _Level, ox: float, oy: float, depth: int) -> dict[tuple[str, str, str], tuple]:
    from matplotlib.patches import FancyBboxPatch
    anchors: dict[tuple[str, str, str], tuple[float, float]] = {}
    for name, bx in level.boxes.items():
        x, y = ox + bx.x, oy + bx.y
        if bx.inner is not None:
            ax.add_patch(FancyBboxPatch((x, y), bx.w, bx.h, boxstyle="round,pad=0.02,rounding_size=0.12",
                                        fc=(0.93, 0.95, 1.0) if depth % 2 == 0 else (0.97, 0.97, 1.0),
                                        ec="#5b6fb3", lw=1.2, ls="--", zorder=0))
            ax.text(x + 0.12, y + bx.h - 0.18, f"{name}  (diagram)", fontsize=8, weight="bold", color="#33407a",
                    va="center", ha="left")
            inner = _draw(ax, bx.inner, x + _PAD, y + _PAD, depth + 1)
            # the frame's ports, joined to the children they stand for
            for k, (pname, refs) in enumerate(bx.child.exported_inputs.items()):
                py = _port_y(y, bx.h, list(bx.child.exported_inputs), pname)
                anchors[(name, "in", pname)] = (x, py)
                ax.text(x + 0.05, py + 0.08, pname, fontsize=6.5, color="#33407a", ha="left")
                for b, p in refs:
                    _wire(ax, (x, py), inner[(b, "in", p)], y, 0, "#5b6fb3")
            for pname, (b, p) in bx.child.exported_outputs.items():
                py = _port_y(y, bx.h, list(bx.child.exported_outputs), pname)
                anchors[(name, "out", pname)] = (x + bx.w, py)
                ax.text(x + bx.w - 0.05, py + 0.08, pname, fontsize=6.5, color="#33407a", ha="right")
                _wire(ax, inner[(b, "out", p)], (x + bx.w, py), y, 0, "#5b6fb3")
            continue
        kind = type(bx.child).__name__
        collapsed = kind == "Diagram"
        ax.add_patch(FancyBboxPatch((x, y), bx.w, bx.h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                    fc="#e8eefc" if collapsed else "#fffdf5", ec="#333333", lw=1.1, zorder=2))
        ax.text(x + bx.w / 2, y + bx.h - 0.17, name, fontsize=8.5, weight="bold", ha="center", va="center", zorder=3)
        ax.text(x + bx.w / 2, y + bx.h - 0.36, kind if not collapsed else "diagram (collapsed)", fontsize=6.5,
                style="italic", color="#555555", ha="center", va="center", zorder=3)
        for (side, pname), (px, py) in _anchors(bx, ox, oy).items():
            anchors[(name, side, pname)] = (px, py)
            ax.text(px + (0.06 if side == "in" else -0.06), py, pname, fontsize=6.5, va="center",
                    ha="left" if side == "in" else "right", color="#222222", zorder=3)
    lane = 0
    for k, c in enumerate(level.diagram.connections):
        p, q = anchors[(c.src_block, "out", c.src)], anchors[(c.dst_block, "in", c.dst)]
        back = q[0] <= p[0] + 0.05
        _wire(ax, p, q, oy, lane, "#1f3a93" if depth == 0 else "#3b5bb5", k)
        lane += back
    return anchors


def plot_diagram(diagram: Any, ax: Any = None, *, expand: bool = True, title: str | None = None) -> Any:
    """Draw ``diagram``'s blocks and wires with matplotlib; returns the figure.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure sized to the diagram.
    expand : bool, default True
        Draw subdiagrams expanded (their blocks inside a frame) or collapsed (one box each).
    title : str, optional
        Title above the picture; default the diagram's name and its block count.

    Returns
    -------
    matplotlib.figure.Figure
    """
    level = _layout(diagram, expand)
    if ax is None:
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(max(4.0, 1.25 * level.w + 1.5), max(2.5, 1.25 * level.h + 1.2)))
    else:
        fig = ax.figure
    anchors = _draw(ax, level, 0.0, 0.0, 0)
    # the diagram's own exported ports, as labelled stubs at the edges
    for pname, refs in diagram.exported_inputs.items():
        for b, p in refs:
            x, y = anchors[(b, "in", p)]
            _wire(ax, (-0.6, y), (x, y), 0, 0, "#2e7d32")
            ax.text(-0.65, y, pname, fontsize=7.5, ha="right", va="center", color="#2e7d32")
    for pname, (b, p) in diagram.exported_outputs.items():
        x, y = anchors[(b, "out", p)]
        _wire(ax, (x, y), (level.w + 0.6, y), 0, 0, "#2e7d32")
        ax.text(level.w + 0.65, y, pname, fontsize=7.5, ha="left", va="center", color="#2e7d32")
    n_leaf = len(diagram.flat.leaves) if getattr(diagram, "flat", None) is not None else len(diagram.children)
    ax.set_title(title if title is not None else f"diagram '{diagram.name}': {n_leaf} blocks", fontsize=10)
    ax.set_xlim(-1.6, level.w + 1.6)
    ax.set_ylim(-0.3, level.h + 0.3)
    ax.set_aspect("equal")
    ax.axis("off")
    return fig


def diagram_svg(diagram: Any, *, expand: bool = True, engine: str = "auto") -> str:
    """The diagram as SVG text: Graphviz's ``dot`` on :meth:`Diagram.to_dot` if installed, else matplotlib.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    expand : bool, default True
        Subdiagrams expanded or collapsed (matplotlib engine; Graphviz always shows clusters).
    engine : {"auto", "graphviz", "matplotlib"}, default "auto"
        ``"auto"`` uses Graphviz when the ``dot`` program is on the PATH.

    Returns
    -------
    str
        An SVG document.
    """
    if engine not in ("auto", "graphviz", "matplotlib"):
        from .errors import DeclarationError
        raise DeclarationError(f"diagram_svg: engine must be 'auto', 'graphviz' or 'matplotlib', got {engine!r}",
                               parameter="engine")
    dot = shutil.which("dot")
    if engine == "graphviz" or (engine == "auto" and dot):
        if not dot:
            from .errors import DeclarationError
            raise DeclarationError("diagram_svg: engine='graphviz' needs the Graphviz 'dot' program on the PATH "
                                   "(e.g. apt-get install graphviz); engine='matplotlib' needs nothing",
                                   parameter="engine")
        return subprocess.run([dot, "-Tsvg"], input=diagram.to_dot(), capture_output=True, text=True,
                              check=True).stdout
    from matplotlib.figure import Figure   # a figure without pyplot: no GUI backend, no global state
    fig = Figure()
    ax = fig.add_subplot()
    level = _layout(diagram, expand)
    fig.set_size_inches(max(4.0, 1.25 * level.w + 1.5), max(2.5, 1.25 * level.h + 1.2))
    plot_diagram(diagram, ax, expand=expand)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    return buf.getvalue()
