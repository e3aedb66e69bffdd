"""The flat view of a diagram: leaf blocks by path, wires resolved, loops found, outputs ordered.

Hierarchy is a modelling convenience; the simulator runs the leaves. This
module resolves every input of every leaf to its source (another leaf's
output, a top-level diagram input, or the port's default), builds the port
graph (output -> wired inputs, input -> output where feedthrough is declared)
and orders the output ports so that each is computed after the inputs it
depends on. A cycle on that graph is an algebraic loop. It also resolves every
leaf's sample time (inherited ones from what drives their inputs, by
Simulink's rules).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from .block import ALL, Block, SampleTime
from .errors import AlgebraicLoopError, DeclarationError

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
    sample_times : dict of str to SampleTime
        Every leaf's resolved sample time: continuous, discrete or constant (never inherited).
    rates : list of SampleTime
        The distinct discrete sample times, fastest first.
    """

    leaves: dict[str, Block] = field(default_factory=dict)
    sources: dict[Ref, Ref] = field(default_factory=dict)
    external: dict[Ref, str] = field(default_factory=dict)
    outputs: dict[str, Ref] = field(default_factory=dict)
    order: list[Ref] = field(default_factory=list)
    sample_times: dict[str, SampleTime] = field(default_factory=dict)
    rates: list[SampleTime] = field(default_factory=list)

    def is_discrete(self, path: str) -> bool:
        """True if leaf ``path`` has a discrete (resolved) sample time: its outputs are held between hits."""
        return self.sample_times[path].kind == "discrete"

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
    flat.sample_times = resolve_sample_times(flat)
    flat.rates = sorted({st for st in flat.sample_times.values() if st.is_discrete},
                        key=lambda st: (st.period, st.offset))
    return flat


# ---------------------------------------------------------------------------------------- sample times
_RANK = {"constant": 1, "discrete": 2, "continuous": 3}


def _fraction(t: float) -> Fraction:
    return Fraction(t).limit_denominator(10**9)


def _combine(inputs: list[SampleTime]) -> SampleTime | None:
    """The sample time a block inherits from the resolved sample times of its inputs (Simulink's rules).

    Any continuous input makes it continuous; constant inputs do not count; equal discrete rates give
    that rate; different ones give the fastest when every other is an integer multiple of it (same
    offsets), else their greatest common divisor (as Simulink does with a fixed-step solver).
    """
    if not inputs:
        return None
    if any(st.kind == "continuous" for st in inputs):
        return SampleTime.continuous()
    rates = {st for st in inputs if st.is_discrete}
    if not rates:
        return SampleTime.constant()
    if len(rates) == 1:
        return next(iter(rates))
    fastest = min(rates, key=lambda st: st.period)
    if all(st.offset == fastest.offset and abs(st.period / fastest.period - round(st.period / fastest.period))
           <= 1e-9 * st.period / fastest.period for st in rates):
        return fastest
    g = Fraction(0)
    for st in rates:
        for v in (st.period, st.offset):
            if v:
                f = _fraction(v)
                g = Fraction(math.gcd(g.numerator * f.denominator, f.numerator * g.denominator),
                             g.denominator * f.denominator) if g else f
    return SampleTime.discrete(float(g))


def resolve_sample_times(flat: FlatDiagram) -> dict[str, SampleTime]:
    """Every leaf's sample time, inherited ones resolved forward on the port graph to a fixed point.

    Top-level diagram inputs count as continuous (they may be functions of time), unconnected inputs
    with a default as constant. A block whose inputs are only inherited blocks in a loop, or that has
    no driven input, is continuous.

    Raises
    ------
    DeclarationError
        for a block with an update at its hits (``declare_update``) whose sample time resolves to
        continuous or constant.
    """
    out: dict[str, SampleTime | None] = {}
    inherited = []
    for path, block in flat.leaves.items():
        st = block.sample_time
        if st.kind == "inherited":
            out[path] = None
            inherited.append(path)
        else:
            out[path] = st
    continuous = SampleTime.continuous()
    for _ in range(len(inherited) + 2):
        changed = False
        for path in inherited:
            ins: list[SampleTime] = []
            for name in flat.leaves[path].input_ports:
                src = flat.sources.get((path, name))
                if src is not None:
                    if out[src[0]] is not None:
                        ins.append(out[src[0]])  # type: ignore[arg-type]
                elif (path, name) in flat.external:
                    ins.append(continuous)
                else:
                    ins.append(SampleTime.constant())
            new = _combine(ins)
            old = out[path]
            if new is not None and old is not None and _RANK[new.kind] < _RANK[old.kind]:
                new = old  # the iteration only moves up the lattice
            if new != old:
                out[path], changed = new, True
        if not changed:
            break
    resolved = {p: (st if st is not None else continuous) for p, st in out.items()}
    for path, block in flat.leaves.items():
        if block.hit_update is not None and not resolved[path].is_discrete:
            raise DeclarationError(
                f"block '{path}' updates its discrete state at its hits (declare_update) but its sample time "
                f"resolves to {resolved[path]} (it inherits the rate of its inputs); give it a sample period, "
                f"or drive it from a discrete block (a ZeroOrderHold)", block=path)
    return resolved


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
           "so no evaluation order exists. Break the loop with a state: insert a UnitDelay (a one-sample delay) or "
           "an Integrator, or, if an output does not really depend on its input at the same instant, declare it "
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
