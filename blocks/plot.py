"""A picture of a diagram with matplotlib alone (no Graphviz binary needed): :func:`plot_diagram`.

Layout: at every level the blocks are placed in columns by the longest path from the
diagram's sources along the wires (wires that close a loop are ignored for that, and
drawn as return wires below the blocks), ordered within a column by the mean height of
their sources. A subdiagram is either drawn expanded (a framed group laid out the same way,
its exported ports on the frame) or collapsed (one box with its exported ports). Each box
shows the block's name and class and its port names; each wire runs from an output port
(right edge) to an input port (left edge). Every source port has its own colour (dashed, then
dotted, after ten) and its own vertical trunk in each gap it crosses, shared by its branches (a
dot where they split), so crossing wires of different signals stay apart and can be followed.
:func:`diagram_svg` renders the same picture as SVG text (for notebooks), through Graphviz's
``dot`` when it is installed.
"""

from __future__ import annotations

import io
import shutil
import subprocess
from dataclasses import dataclass, field
from typing import Any

__all__ = ["plot_diagram", "diagram_svg"]

_W, _ROW, _PAD, _GAP_X, _GAP_Y, _LANE = 1.9, 0.32, 0.35, 1.3, 0.45, 0.2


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
    col: dict[str, int] = field(default_factory=dict)                  # column of each child
    spans: list[tuple[float, float]] = field(default_factory=list)     # (left, right) of each column
    bottom: float = 0.0                                                # lowest return lane's room


# matplotlib's tab10, mutually distinct colours: one per source port, so a wire can be followed across crossings
_PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22"]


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
    spans, x = [], 0.0
    for w in widths:
        spans.append((x, x + w))
        x += w + _GAP_X
    # one lane below the blocks per source port with a wire that runs back (right to left)
    n_lanes = len({(c.src_block, c.src) for c in diagram.connections if col[c.dst_block] <= col[c.src_block]})
    margin = _LANE * n_lanes + (0.15 if n_lanes else 0.0)
    for bx in boxes.values():
        bx.y += margin
    return _Level(diagram, boxes, max(x - _GAP_X, _W), total_h + margin,
                  list(diagram.exported_inputs), list(diagram.exported_outputs), col, spans)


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


def _arrow(ax: Any, xs: list[float], ys: list[float], color: str, lw: float = 1.1, ls: Any = "-") -> None:
    ax.plot(xs, ys, color=color, lw=lw, ls=ls, solid_joinstyle="round", zorder=1)
    ax.annotate("", xy=(xs[-1], ys[-1]), xytext=(xs[-1] - 0.12, ys[-1]),
                arrowprops=dict(arrowstyle="-|>", color=color, lw=lw, shrinkA=0, shrinkB=0), zorder=2)


def _wire(ax: Any, p: tuple[float, float], q: tuple[float, float], color: str) -> None:
    """A short wire (to or from a frame's port): straight, or one step half-way."""
    (x0, y0), (x1, y1) = p, q
    xm = 0.5 * (x0 + x1)
    _arrow(ax, [x0, xm, xm, x1], [y0, y0, y1, y1], color)


def _hits_a_box(level: _Level, ox: float, oy: float, y: float, xa: float, xb: float) -> bool:
    lo, hi = min(xa, xb) + 1e-6, max(xa, xb) - 1e-6
    for bx in level.boxes.values():
        x, by = ox + bx.x, oy + bx.y
        if by - 0.04 < y < by + bx.h + 0.04 and x < hi and x + bx.w > lo:
            return True
    return False


def _route(ax: Any, level: _Level, ox: float, oy: float, anchors: dict, colors: dict) -> None:
    """Wires of one level. Every source port gets one colour and, in each gap between columns it
    crosses, one vertical trunk of its own (its branches share it, with a dot where they split), so
    wires of different signals never run on top of each other. Wires that go back (right to left)
    drop into a lane of their own below the blocks."""
    conns = list(level.diagram.connections)
    col, spans = level.col, level.spans
    ncol = len(spans)

    def gap(g: int) -> tuple[float, float]:        # gap g lies left of column g (g = ncol: right of all)
        left = ox + (spans[g - 1][1] if g > 0 else spans[0][0] - 0.9)
        right = ox + (spans[g][0] if g < ncol else spans[-1][1] + 0.9)
        return left, right

    plan = []          # (connection, p, q, kind, gaps)
    users: dict[int, list[tuple]] = {}
    lanes: dict[tuple, int] = {}
    for c in conns:
        key = (c.src_block, c.src)
        p, q = anchors[(c.src_block, "out", c.src)], anchors[(c.dst_block, "in", c.dst)]
        cs, cd = col[c.src_block], col[c.dst_block]
        if cd > cs:
            g = cs + 1
            for cand in range(cs + 1, cd + 1):           # the first gap whose two horizontals are clear
                xg = sum(gap(cand)) / 2
                if not _hits_a_box(level, ox, oy, p[1], p[0], xg) and not _hits_a_box(level, ox, oy, q[1], xg, q[0]):
                    g = cand
                    break
            plan.append((c, p, q, "fwd", (g,)))
            users.setdefault(g, []).append((key, p[1]))
        else:
            lanes.setdefault(key, len(lanes))
            plan.append((c, p, q, "back", (cs + 1, cd)))
            users.setdefault(cs + 1, []).append((key, p[1]))
            users.setdefault(cd, []).append((key, q[1]))
    slot: dict[tuple[int, tuple], float] = {}
    for g, us in users.items():
        keys: list[tuple] = []
        for k, y in sorted(us, key=lambda t: -t[1]):     # higher sources take the left of the gap
            if k not in keys:
                keys.append(k)
        left, right = gap(g)
        a, b = left + 0.15, right - 0.25
        for i, k in enumerate(keys):
            slot[(g, k)] = a + (b - a) * ((i + 0.5) / len(keys)) if len(keys) > 1 else 0.5 * (a + b)
    trunks: dict[tuple[int, tuple, float], list[float]] = {}
    for c, (x0, y0), (x1, y1), kind, gs in plan:
        key = (c.src_block, c.src)
        if key not in colors:     # after ten sources the colours repeat dashed, then dotted
            n = len(colors)
            colors[key] = (_PALETTE[n % len(_PALETTE)], ["-", (0, (5, 2)), (0, (1, 1.5))][n // len(_PALETTE) % 3])
        color, ls = colors[key]
        if kind == "fwd":
            xv = slot[(gs[0], key)]
            xs, ys = [x0, xv, xv, x1], [y0, y0, y1, y1]
            trunks.setdefault((gs[0], key, xv), []).extend([y0, y1])
        else:
            yl = oy + 0.12 + _LANE * lanes[key]
            xa, xb = slot[(gs[0], key)], slot[(gs[1], key)]
            xs, ys = [x0, xa, xa, xb, xb, x1], [y0, y0, yl, yl, y1, y1]
            trunks.setdefault((gs[0], key, xa), []).extend([y0, yl])
            trunks.setdefault((gs[1], key, xb), []).extend([yl, y1])
        _arrow(ax, xs, ys, color, ls=ls)
    # a dot where a trunk branches (a point strictly inside the trunk's extent)
    dots = [(xv, y) for (_, _, xv), yy in trunks.items() for y in set(yy) if min(yy) + 1e-9 < y < max(yy) - 1e-9]
    if dots:
        ax.scatter([d[0] for d in dots], [d[1] for d in dots], s=9, c=[colors[k][0] for (_, k, xv), yy in trunks.items()
                                                                      for y in set(yy)
                                                                      if min(yy) + 1e-9 < y < max(yy) - 1e-9],
                   zorder=3)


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
                    _wire(ax, (x, py), inner[(b, "in", p)], "#5b6fb3")
            for pname, (b, p) in bx.child.exported_outputs.items():
                py = _port_y(y, bx.h, list(bx.child.exported_outputs), pname)
                anchors[(name, "out", pname)] = (x + bx.w, py)
                ax.text(x + bx.w - 0.05, py + 0.08, pname, fontsize=6.5, color="#33407a", ha="right")
                _wire(ax, inner[(b, "out", p)], (x + bx.w, py), "#5b6fb3")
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
    _route(ax, level, ox, oy, anchors, {})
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
            _wire(ax, (-0.6, y), (x, y), "#2e7d32")
            ax.text(-0.65, y, pname, fontsize=7.5, ha="right", va="center", color="#2e7d32")
    for pname, (b, p) in diagram.exported_outputs.items():
        x, y = anchors[(b, "out", p)]
        _wire(ax, (x, y), (level.w + 0.6, y), "#2e7d32")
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
