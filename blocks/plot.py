"""A picture of a diagram with matplotlib alone (no Graphviz binary needed): :func:`plot_diagram`.

Layout: the layered drawing of Graphviz's ``dot`` (Sugiyama's method). At every level the blocks
are placed in columns (layers) by the longest path from the diagram's sources along the wires
(wires that close a loop are ignored for that, and drawn as return wires routed below the
blocks), ordered within a column to reduce crossings (barycentre sweeps, left to right and back).
A wire that skips columns runs in a gap clear of every box, or else below the blocks with the
return wires: no wire passes behind a box. More than six columns fold into bands stacked top to
bottom, their gaps aligned so that wires run down them. Blocks inserted by ``build()``
(:class:`blocks.shapes.ShapeCast` between a scalar and a one-element vector) are not drawn: their
two wires are drawn as one. A subdiagram is either drawn expanded (a framed group laid out the same way,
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
_BAND, _BAND_GAP = 6, 0.5  # at most six columns side by side; then the next band below
_INCH = 0.85  # figure inches per layout unit: the same for every diagram, so the 8.5 pt names stay readable


@dataclass(frozen=True)
class _Wire:
    """A drawn wire: a connection of the level, or the two halves of one through a hidden ShapeCast."""

    src_block: str
    src: str
    dst_block: str
    dst: str


def _is_cast(child: Any) -> bool:
    from .shapes import ShapeCast
    return isinstance(child, ShapeCast)


def _visible(diagram: Any) -> tuple[dict[str, Any], list[_Wire]]:
    """The children to draw and the wires between them, each ShapeCast replaced by the wire it sits on."""
    children = {n: c for n, c in diagram.children.items() if not _is_cast(c)}
    wires = []
    for c in diagram.connections:
        if c.src_block not in children:
            continue
        dst_block, dst = c.dst_block, c.dst
        while dst_block not in children and dst_block in diagram.children:  # through the casts
            nxt = next(k for k in diagram.connections if k.src_block == dst_block)
            dst_block, dst = nxt.dst_block, nxt.dst
        wires.append(_Wire(c.src_block, c.src, dst_block, dst))
    return children, wires


def leaf_count(diagram: Any) -> int:
    """Blocks a picture of ``diagram`` shows (every leaf but the ShapeCasts that ``build()`` inserted)."""
    return sum(1 for b in diagram.flat.leaves.values() if not _is_cast(b))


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
    wires: list = field(default_factory=list)                          # what is drawn (casts hidden)
    ins: list[str] = field(default_factory=list)
    outs: list[str] = field(default_factory=list)
    col: dict[str, int] = field(default_factory=dict)                  # column of each child
    spans: list[tuple[float, float]] = field(default_factory=list)     # (left, right) of each column of a band
    per_band: int = 1                                                  # columns per band
    band_bottom: list[float] = field(default_factory=list)             # lowest box edge of each band
    lanes: dict[int, dict] = field(default_factory=dict)               # band -> source port -> lane below it


# matplotlib's tab10, mutually distinct colours: one per source port, so a wire can be followed across crossings
_PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22"]


def _ports_height(n_in: int, n_out: int) -> float:
    return max(0.85, _ROW * (max(n_in, n_out) + 1) + 0.25)


def _box_width(name: str, child: Any) -> float:
    """Wide enough for the name (8.5 pt bold), the class (6.5 pt) and an input and output label side by side."""
    ins = max((len(n) for n in child.input_ports), default=0)
    outs = max((len(n) for n in child.output_ports), default=0)
    return max(_W, 0.062 * (ins + outs) + 0.5, 0.09 * len(name) + 0.3, 0.065 * len(type(child).__name__) + 0.3)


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
    children, wires = _visible(diagram)
    for name, child in children.items():
        if isinstance(child, type(diagram)) and expand:
            inner = _layout(child, expand)
            boxes[name] = _Box(name, child, inner.w + 2 * _PAD, inner.h + 2 * _PAD + 0.3, inner=inner)
        else:
            boxes[name] = _Box(name, child, _box_width(name, child),
                               _ports_height(len(child.input_ports), len(child.output_ports)))
    names = list(boxes)
    edges = [(c.src_block, c.dst_block) for c in wires]
    col = _pull_sources(_columns(names, edges), edges)
    ncol = max(col.values(), default=-1) + 1
    by_col = _order(names, edges, col, ncol)
    # a long chain folds into bands of columns stacked top to bottom (their gaps aligned, so a wire can
    # run down a gap through every band): at most _BAND columns side by side
    n_bands = max(1, -(-ncol // _BAND))
    per = max(1, -(-ncol // n_bands))
    widths = [max((boxes[n].w for k in range(j, ncol, per) for n in by_col[k]), default=_W) for j in range(per)]
    spans, x = [], 0.0
    for w in widths:
        spans.append((x, x + w))
        x += w + _GAP_X
    heights = [sum(boxes[n].h for n in c) + _GAP_Y * (len(c) - 1) for c in by_col]
    band_h = [max(heights[k] for k in range(b * per, min(ncol, (b + 1) * per))) for b in range(n_bands)]
    level = _Level(diagram, boxes, max(x - _GAP_X, _W), 0.0, wires, list(diagram.exported_inputs),
                   list(diagram.exported_outputs), col, spans)
    level.per_band = per

    def place(margins: list[float]) -> None:
        top = sum(band_h) + sum(margins) + _BAND_GAP * (n_bands - 1)
        level.h, level.band_bottom = top, []
        for b in range(n_bands):
            for k in range(b * per, min(ncol, (b + 1) * per)):
                y = top - (band_h[b] - heights[k]) / 2
                left = spans[k - b * per][0]
                for n in by_col[k]:
                    bx = boxes[n]
                    y -= bx.h
                    bx.x, bx.y = left + (widths[k - b * per] - bx.w) / 2, y
                    y -= _GAP_Y
            top -= band_h[b]
            level.band_bottom.append(top)
            top -= margins[b] + _BAND_GAP
    place([0.0] * n_bands)
    # one lane below its band per source port with a wire that runs back (right to left), into another
    # band, or forward past boxes that no gap lets it clear
    level.lanes = {}
    for c in wires:
        key = (c.src_block, c.src)
        if _around(level, c):
            band = level.lanes.setdefault(col[c.src_block] // per, {})
            band.setdefault(key, len(band))
    place([_LANE * len(level.lanes.get(b, {})) + (0.15 if level.lanes.get(b) else 0.0) for b in range(n_bands)])
    return level


def _pull_sources(col: dict[str, int], edges: list[tuple[str, str]]) -> dict[str, int]:
    """A block without inputs sits one column before its first consumer, not in column 0 (as ``dot``'s ranks)."""
    has_pred = {b for a, b in edges if a != b}
    out = dict(col)
    for n in col:
        succ = [out[b] for a, b in edges if a == n and b != n and out[b] > out[n]]
        if n not in has_pred and succ:
            out[n] = min(succ) - 1
    return out


def _order(names: list[str], edges: list[tuple[str, str]], col: dict[str, int], ncol: int) -> list[list[str]]:
    """Blocks of each column, top to bottom, with few crossings: barycentre sweeps (as ``dot`` does).

    Each block moves to the mean position of its neighbours in the column before (sweeping right)
    or after (sweeping left); wires within a column or closing a loop are not counted. The order
    with the fewest crossings between adjacent columns is kept.
    """
    by_col = [[n for n in names if col[n] == k] for k in range(ncol)]
    fwd = [(a, b) for a, b in edges if col[b] > col[a]]
    nbr_left: dict[str, list[str]] = {n: [] for n in names}
    nbr_right: dict[str, list[str]] = {n: [] for n in names}
    for a, b in fwd:
        nbr_left[b].append(a)
        nbr_right[a].append(b)

    def crossings(order: list[list[str]]) -> int:
        pos = {n: i for c in order for i, n in enumerate(c)}
        segs = [(pos[a], pos[b], col[a]) for a, b in fwd if col[b] == col[a] + 1]
        return sum(1 for i, (a1, b1, c1) in enumerate(segs) for a2, b2, c2 in segs[i + 1:]
                   if c1 == c2 and (a1 - a2) * (b1 - b2) < 0)

    def sweep(order: list[list[str]], ks: range, nbrs: dict[str, list[str]]) -> list[list[str]]:
        order = [list(c) for c in order]
        for k in ks:
            pos = {n: i / max(1, len(c) - 1) for c in order for i, n in enumerate(c)}
            old = {n: i for i, n in enumerate(order[k])}
            key = {n: (sum(pos[m] for m in nbrs[n]) / len(nbrs[n]) if nbrs[n] else old[n] / max(1, len(order[k]) - 1))
                   for n in order[k]}
            order[k].sort(key=lambda n: (key[n], old[n]))
        return order

    best, best_x = by_col, crossings(by_col)
    order = by_col
    for _ in range(4):
        order = sweep(sweep(order, range(1, ncol), nbr_left), range(ncol - 2, -1, -1), nbr_right)
        x = crossings(order)
        if x < best_x:
            best, best_x = order, x
    return best


def _around(level: "_Level", c: Any) -> bool:
    """Whether wire ``c`` runs below the blocks: it goes back (or stays in its column), or it skips
    columns and no gap between them lets both of its horizontals pass clear of every box."""
    col, per = level.col, level.per_band
    cs, cd = col[c.src_block], col[c.dst_block]
    if cd <= cs or cs // per != cd // per:
        return True
    return _forward_gap(level, c) is None


def _forward_gap(level: "_Level", c: Any) -> int | None:
    """The first gap (left of column g) between the source's and the destination's columns from which
    the wire's two horizontals at port height cross no box; None if there is none."""
    col, spans, per = level.col, level.spans, level.per_band
    cs, cd = col[c.src_block] % per, col[c.dst_block] % per
    anchors = {}
    for name in (c.src_block, c.dst_block):
        anchors[name] = _anchors(level.boxes[name], 0.0, 0.0)
    p = anchors[c.src_block][("out", c.src)] if ("out", c.src) in anchors[c.src_block] else None
    q = anchors[c.dst_block][("in", c.dst)] if ("in", c.dst) in anchors[c.dst_block] else None
    if p is None or q is None:  # a frame's port (expanded subdiagram): the next gap
        return cs + 1
    for g in range(cs + 1, cd + 1):
        xg = 0.5 * (spans[g - 1][1] + spans[g][0])
        if not _hits_a_box(level, 0.0, 0.0, p[1], p[0], xg) and not _hits_a_box(level, 0.0, 0.0, q[1], xg, q[0]):
            return g
    return None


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
    wires of different signals never run on top of each other. Wires that go back (right to left), and
    forward wires that no gap lets pass clear of the boxes, drop into a lane of their own below the blocks."""
    conns = list(level.wires)
    col, spans, per = level.col, level.spans, level.per_band
    ncol = len(spans)

    def gap(g: int) -> tuple[float, float]:        # gap g lies left of column g (g = ncol: right of all)
        left = ox + (spans[g - 1][1] if g > 0 else spans[0][0] - 0.9)
        right = ox + (spans[g][0] if g < ncol else spans[-1][1] + 0.9)
        return left, right

    plan = []          # (connection, p, q, kind, gaps, lane height)
    users: dict[int, list[tuple]] = {}
    for c in conns:
        key = (c.src_block, c.src)
        p, q = anchors[(c.src_block, "out", c.src)], anchors[(c.dst_block, "in", c.dst)]
        cs, cd = col[c.src_block] % per, col[c.dst_block] % per      # columns within their bands
        g = None if _around(level, c) else _forward_gap(level, c)
        if g is not None:
            plan.append((c, p, q, "fwd", (g,), 0.0))
            users.setdefault(g, []).append((key, p[1]))
        else:  # down the gap after the source, along its lane below the source's band, up or down the gap before
            band = col[c.src_block] // per
            yl = oy + level.band_bottom[band] - 0.15 - _LANE * level.lanes[band][key]
            plan.append((c, p, q, "back", (cs + 1, cd), yl))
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
    for c, (x0, y0), (x1, y1), kind, gs, yl in plan:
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
        fig, ax = plt.subplots(figsize=_figsize(level))
    else:
        fig = ax.figure
    anchors = _draw(ax, level, 0.0, 0.0, 0)
    # the diagram's own exported ports, as labelled stubs at the edges; one that would pass a box comes
    # over the top of the blocks and down in the gap beside its port
    top = level.h + 0.25
    for k, (pname, refs) in enumerate(diagram.exported_inputs.items()):
        for b, p in refs:
            x, y = anchors[(b, "in", p)]
            if _hits_a_box(level, 0.0, 0.0, y, -0.6, x):
                xg, yt = x - 0.3 - 0.08 * k, top + 0.12 * k
                _arrow(ax, [-0.6, xg, xg, x], [yt, yt, y, y], "#2e7d32")
                y = yt
            else:
                _wire(ax, (-0.6, y), (x, y), "#2e7d32")
            ax.text(-0.65, y, pname, fontsize=7.5, ha="right", va="center", color="#2e7d32")
    for k, (pname, (b, p)) in enumerate(diagram.exported_outputs.items()):
        x, y = anchors[(b, "out", p)]
        if _hits_a_box(level, 0.0, 0.0, y, x, level.w + 0.6):
            xg, yt = x + 0.3 + 0.08 * k, top + 0.12 * k
            _arrow(ax, [x, xg, xg, level.w + 0.6], [y, y, yt, yt], "#2e7d32")
            y = yt
        else:
            _wire(ax, (x, y), (level.w + 0.6, y), "#2e7d32")
        ax.text(level.w + 0.65, y, pname, fontsize=7.5, ha="left", va="center", color="#2e7d32")
    n_leaf = leaf_count(diagram) if getattr(diagram, "flat", None) is not None else len(level.boxes)
    ax.set_title(title if title is not None else f"diagram '{diagram.name}': {n_leaf} blocks", fontsize=10)
    ax.set_xlim(-1.6, level.w + 1.6)
    ax.set_ylim(-0.3, level.h + 0.3 + 0.12 * max(len(diagram.exported_inputs), len(diagram.exported_outputs)))
    ax.set_aspect("equal")
    ax.axis("off")
    return fig


def _figsize(level: _Level) -> tuple[float, float]:
    """Inches for a level: the same scale for every diagram (text stays readable), within matplotlib's limits."""
    return (min(max(4.0, _INCH * (level.w + 3.2)), 300.0), min(max(2.5, _INCH * (level.h + 1.4)), 300.0))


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
    fig.set_size_inches(*_figsize(level))
    plot_diagram(diagram, ax, expand=expand)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    return buf.getvalue()
