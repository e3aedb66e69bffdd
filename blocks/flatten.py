"""The flat view of a diagram: leaf blocks by path, wires resolved, loops found, outputs ordered.

Hierarchy is a modelling convenience; the simulator runs the leaves. This
module resolves every input of every leaf to its source (another leaf's
output, a top-level diagram input, or the port's default), builds the port
graph (output -> wired inputs, input -> output where feedthrough is declared)
and orders the output ports so that each is computed after the inputs it
depends on. A cycle on that graph is an algebraic loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .block import ALL, Block
from .errors import AlgebraicLoopError

__all__ = ["FlatDiagram", "flatten"]

Ref = tuple[str, str]  # (leaf path, port name)


@dataclass
class FlatDiagram:
    """Leaves and resolved wiring of a diagram.

    Attributes
    ----------
    leaves : dict of str to Block
        Leaf blocks by hierarchical path (``"robot.wall"``), in insertion order.
    sources : dict of Ref to Ref
        For each wired leaf input, the leaf output that drives it.
    external : dict of Ref to str
        Leaf inputs driven by a top-level diagram input (its name).
    outputs : dict of str to Ref
        Top-level diagram outputs and the leaf output behind each.
    order : list of Ref
        Every leaf output port, each after all outputs it depends on directly.
    """

    leaves: dict[str, Block] = field(default_factory=dict)
    sources: dict[Ref, Ref] = field(default_factory=dict)
    external: dict[Ref, str] = field(default_factory=dict)
    outputs: dict[str, Ref] = field(default_factory=dict)
    order: list[Ref] = field(default_factory=list)

    def feedthrough_inputs(self, ref: Ref) -> tuple[str, ...]:
        """Input names of leaf ``ref[0]`` that output ``ref[1]`` depends on directly."""
        block = self.leaves[ref[0]]
        ft = block.output_ports[ref[1]].feedthrough
        return tuple(block.input_ports) if ft == ALL else tuple(ft)

    def direct_sources(self, ref: Ref) -> list[Ref]:
        """Leaf outputs that output ``ref`` depends on at the same instant (one level)."""
        out = []
        for name in self.feedthrough_inputs(ref):
            src = self.sources.get((ref[0], name))
            if src is not None:
                out.append(src)
        return out

    def exported_feedthrough(self, name: str) -> list[str]:
        """Top-level inputs that the top-level output ``name`` depends on directly."""
        seen: set[Ref] = set()
        hits: list[str] = []
        stack = [self.outputs[name]]
        while stack:
            ref = stack.pop()
            if ref in seen:
                continue
            seen.add(ref)
            for inp in self.feedthrough_inputs(ref):
                ext = self.external.get((ref[0], inp))
                if ext is not None and ext not in hits:
                    hits.append(ext)
                src = self.sources.get((ref[0], inp))
                if src is not None:
                    stack.append(src)
        return hits


def _resolve_out(diagram: Any, ref: Ref, prefix: str) -> Ref:
    child = diagram.children[ref[0]]
    path = prefix + ref[0]
    if isinstance(child, Block):
        return path, ref[1]
    return _resolve_out(child, child.exported_outputs[ref[1]], path + ".")


def _resolve_in(diagram: Any, ref: Ref, prefix: str) -> list[Ref]:
    child = diagram.children[ref[0]]
    path = prefix + ref[0]
    if isinstance(child, Block):
        return [(path, ref[1])]
    out: list[Ref] = []
    for r in child.exported_inputs[ref[1]]:
        out.extend(_resolve_in(child, r, path + "."))
    return out


def _collect(diagram: Any, prefix: str, flat: FlatDiagram) -> None:
    for name, child in diagram.children.items():
        if isinstance(child, Block):
            flat.leaves[prefix + name] = child
        else:
            _collect(child, prefix + name + ".", flat)
    for c in diagram.connections:
        src = _resolve_out(diagram, (c.src_block, c.src), prefix)
        for dst in _resolve_in(diagram, (c.dst_block, c.dst), prefix):
            flat.sources[dst] = src


def flatten(diagram: Any) -> FlatDiagram:
    """Flatten ``diagram`` and order its outputs.

    Raises
    ------
    AlgebraicLoopError
        with the port chain, if outputs depend on themselves at one instant.
    """
    flat = FlatDiagram()
    _collect(diagram, "", flat)
    for name, refs in diagram.exported_inputs.items():
        for r in refs:
            for leaf in _resolve_in(diagram, r, ""):
                flat.external[leaf] = name
    for name, ref in diagram.exported_outputs.items():
        flat.outputs[name] = _resolve_out(diagram, ref, "")
    flat.order = _order_outputs(flat)
    return flat


def _order_outputs(flat: FlatDiagram) -> list[Ref]:
    """Depth-first topological order of output ports; a back edge is an algebraic loop."""
    WHITE, GREY, BLACK = 0, 1, 2
    state: dict[Ref, int] = {}
    order: list[Ref] = []
    for path, block in flat.leaves.items():
        for port in block.output_ports:
            root = (path, port)
            if state.get(root, WHITE) != WHITE:
                continue
            # iterative DFS; the stack holds (node, iterator over its direct sources)
            stack = [(root, iter(flat.direct_sources(root)))]
            state[root] = GREY
            while stack:
                node, it = stack[-1]
                nxt = next(it, None)
                if nxt is None:
                    stack.pop()
                    state[node] = BLACK
                    order.append(node)
                    continue
                s = state.get(nxt, WHITE)
                if s == WHITE:
                    state[nxt] = GREY
                    stack.append((nxt, iter(flat.direct_sources(nxt))))
                elif s == GREY:
                    chain_nodes = [n for n, _ in stack]
                    cycle = chain_nodes[chain_nodes.index(nxt):]
                    raise _loop_error(flat, cycle)
    return order


def _loop_error(flat: FlatDiagram, cycle: list[Ref]) -> AlgebraicLoopError:
    # The DFS walks from consumer to source; print the chain in signal-flow order.
    flow = list(reversed(cycle))
    ports: list[str] = []
    for i, src in enumerate(flow):
        dst_out = flow[(i + 1) % len(flow)]
        inp = next(n for n in flat.feedthrough_inputs(dst_out) if flat.sources.get((dst_out[0], n)) == src)
        ports += [f"{dst_out[0]}.{inp}", f"{dst_out[0]}.{dst_out[1]}"]
    ports.append(ports[0])
    blocks_in = sorted({r[0] for r in flow})
    msg = ("algebraic loop: " + " -> ".join(ports) + "\n"
           "Every output in this chain depends directly (feedthrough) on an input wired from the previous one, "
           "so no evaluation order exists. Break the loop with a state: insert a ZeroOrderHold, a Delay or an "
           "Integrator, or, if an output does not really depend on its input at the same instant, declare it "
           f"with feedthrough=() (blocks involved: {', '.join(blocks_in)}).")
    return AlgebraicLoopError(msg, loop=ports, block=flow[0][0])


def plan_calls(flat: FlatDiagram, outputs: list[Ref], derivative_paths: list[str],
               all_blocks: bool = False) -> list[tuple[str, str, str]]:
    """The evaluation sequence: ``("cache", path, name)``, ``("output", path, port)``, ``("deriv", path, "")``.

    Outputs come in ``outputs`` order (already topological), derivatives after
    them. Each cache entry is placed just before its block's first call at which
    every input it depends on has been produced. With ``all_blocks``, cache
    entries of blocks that have no call in the sequence come last (guards and
    updates read them).
    """
    items: list[tuple[str, str, str]] = [("output", p, n) for p, n in outputs]
    items += [("deriv", p, "") for p in derivative_paths]
    produced: set[Ref] = set()
    pending = {path: list(block.caches.values()) for path, block in flat.leaves.items() if block.caches}
    seq: list[tuple[str, str, str]] = []

    def ready(path: str, spec) -> bool:
        for name in spec.depends_on:
            src = flat.sources.get((path, name))
            if src is not None and src not in produced:
                return False
        return True

    for kind, path, name in items:
        if path in pending:
            waiting = []
            for spec in pending[path]:
                if ready(path, spec):
                    seq.append(("cache", path, spec.name))
                else:
                    waiting.append(spec)
            pending[path] = waiting
        seq.append((kind, path, name))
        if kind == "output":
            produced.add((path, name))
    used = {p for _, p, _ in items}
    for path, specs in pending.items():
        if specs and (all_blocks or path in used):
            seq += [("cache", path, spec.name) for spec in specs]
    return seq
