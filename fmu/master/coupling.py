"""The diagram seen by the master: units, the links between their ports, and the feedthrough graph.

Every co-simulation FMU block at the top level of the diagram is a unit of its own; all other
blocks (native blocks and subdiagrams) form one native unit. A link feeds one input port of a
unit from an output port of another unit (or from a top-level input of the diagram) and carries
the connection's extrapolation (``"constant"`` or ``"linear"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from blocks.errors import suggest

from ..importer.base import FMUBlockBase
from ..importer.cs import CoSimulationFMUBlock
from .errors import CosimError
from .cosim_units import FMUUnit, NativeUnit

__all__ = ["Link", "Coupling", "couple", "EXTRAPOLATIONS"]

EXTRAPOLATIONS = ("constant", "linear")


@dataclass
class Link:
    """``dst_unit.dst_port`` reads ``src_unit.src_port`` (or the top-level input ``src_port`` if ``src_unit`` is None)."""

    dst_unit: str
    dst_port: str
    src_unit: str | None
    src_port: str
    kind: str
    label: str  # the destination as the user names it: "block.port"


@dataclass
class Coupling:
    units: dict[str, Any]           # unit name -> FMUUnit / NativeUnit, in the diagram's order
    links: list[Link]
    labels: dict[tuple[str, str], str]   # (unit, port) -> "block.port" in the user's diagram
    outputs: dict[str, tuple[str, str]]  # top-level output -> (unit, port)


def couple(diagram: Any, extrapolation: str | Mapping[str, str], native_solver: Mapping[str, Any]) -> Coupling:
    """Split ``diagram`` into units and links; check the extrapolation keys."""
    children = diagram.children
    for name, child in children.items():
        if isinstance(child, FMUBlockBase) and not isinstance(child, CoSimulationFMUBlock):
            raise CosimError(f"block '{name}' is a model-exchange FMU; the co-simulation master steps co-simulation "
                             f"FMUs: load it with kind='cs', or run the diagram with blocks.simulate().", block=name)
    fmus = {n: c for n, c in children.items() if isinstance(c, CoSimulationFMUBlock)}
    if not fmus:
        raise CosimError(f"diagram '{diagram.name}' has no co-simulation FMU block; run it with blocks.simulate().",
                         block=diagram.name)
    native = {n: c for n, c in children.items() if n not in fmus}
    source_of: dict[tuple[str, str], tuple[str | None, str]] = {}
    for c in diagram.connections:
        source_of[(c.dst_block, c.dst)] = (c.src_block, c.src)
    for name, refs in diagram.exported_inputs.items():
        for ref in refs:
            source_of[tuple(ref)] = (None, name)

    labels: dict[tuple[str, str], str] = {}
    nat_in: dict[str, tuple[str, str]] = {}
    nat_out: dict[str, tuple[str, str]] = {}
    nat_wires = []
    raw: list[tuple[str, str, str | None, str, str]] = []  # dst unit, dst port, src unit, src port, label

    def src_ref(blk: str | None, port: str) -> tuple[str | None, str]:
        if blk is None or blk in fmus:
            return blk, port
        key = f"{blk}__{port}"
        nat_out[key] = (blk, port)
        labels[("native", key)] = f"{blk}.{port}"
        return "native", key

    for (db, dp), (sb, sp) in source_of.items():
        label = f"{db}.{dp}"
        if db in fmus:
            su, spp = src_ref(sb, sp)
            raw.append((db, dp, su, spp, label))
        elif sb is not None and sb not in fmus:
            nat_wires.append(((sb, sp), (db, dp)))
        else:
            key = f"{db}__{dp}"
            nat_in[key] = (db, dp)
            labels[("native", key)] = label
            raw.append(("native", key, sb, sp, label))
    for name, (blk, port) in diagram.exported_outputs.items():
        src_ref(blk, port)

    kinds = _kinds(extrapolation, [r[4] for r in raw])
    units: dict[str, Any] = {}
    native_unit = None
    if native:
        native_unit = NativeUnit(native, nat_wires, nat_in, nat_out, native_solver)
    for name, child in children.items():
        if name in fmus:
            units[name] = FMUUnit(child)
            for g in child.input_groups + child.output_groups:
                labels[(name, g.name)] = f"{name}.{g.name}"
        elif native_unit is not None and "native" not in units:
            units["native"] = native_unit
    links = [Link(d, p, su, sp, kinds[label], label) for d, p, su, sp, label in raw]
    outputs = {}
    for name, (blk, port) in diagram.exported_outputs.items():
        outputs[name] = (blk, port) if blk in fmus else ("native", f"{blk}__{port}")
    return Coupling(units, links, labels, outputs)


def _kinds(extrapolation: str | Mapping[str, str], labels: list[str]) -> dict[str, str]:
    def check(value: Any, where: str) -> str:
        if value not in EXTRAPOLATIONS:
            raise CosimError(f"extrapolation of {where} must be one of {EXTRAPOLATIONS}, got {value!r}"
                             + suggest(str(value), list(EXTRAPOLATIONS)), parameter="extrapolation")
        return value

    if isinstance(extrapolation, str):
        kind = check(extrapolation, "every connection")
        return {lab: kind for lab in labels}
    out = {lab: "constant" for lab in labels}
    for key, value in dict(extrapolation).items():
        if key not in out:
            raise CosimError(f"extrapolation: '{key}' is not an input fed across units (an FMU input, or a native "
                             f"input fed by an FMU)" + suggest(key, labels) + f"; connections: {', '.join(labels)}",
                             port=key, parameter="extrapolation")
        out[key] = check(value, f"'{key}'")
    return out


def feedthrough_cycle(c: Coupling) -> list[str] | None:
    """One cycle of direct-feedthrough ports (``"A.y", "B.u", "B.y", "A.u", "A.y"``), or None."""
    feeds: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for ln in c.links:
        if ln.src_unit is None:
            continue
        unit = c.units[ln.dst_unit]
        for out, deps in unit.feedthrough.items():
            if ln.dst_port in deps:
                feeds.setdefault((ln.src_unit, ln.src_port), []).append((ln.dst_unit, ln.dst_port, out))
    colour: dict[tuple[str, str], int] = {}
    stack: list[tuple[str, str]] = []
    entry: dict[tuple[str, str], tuple[str, str]] = {}  # node -> the input port the path entered it by

    def lab(ref: tuple[str, str]) -> str:
        return c.labels.get(ref, ".".join(ref))

    def visit(node: tuple[str, str]) -> list[str] | None:
        colour[node] = 1
        stack.append(node)
        for du, dp, out in feeds.get(node, []):
            nxt = (du, out)
            if colour.get(nxt) == 1:
                cyc = stack[stack.index(nxt):]
                chain = []
                for j, n in enumerate(cyc):
                    chain += [lab(n), lab(entry[cyc[j + 1]] if j + 1 < len(cyc) else (du, dp))]
                return chain + [lab(nxt)]
            if colour.get(nxt, 0) == 0:
                entry[nxt] = (du, dp)
                found = visit(nxt)
                if found:
                    return found
        colour[node] = 2
        stack.pop()
        return None

    for node in list(feeds):
        if colour.get(node, 0) == 0:
            found = visit(node)
            if found:
                return found
    return None
