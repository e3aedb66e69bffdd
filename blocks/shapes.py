"""Shapes that infer themselves: a block built without a shape takes it from what it is wired to.

A block declares :meth:`blocks.Block.declare_inferred_shape` when its shape was not given and
its numeric arguments do not fix it (``Gain(2.0)``, ``Sum("+-")``, ``Integrator()``, ``Step()``).
It then has a provisional shape (its default, usually a scalar) and a *group* of ports
that share one shape (for ``Sum``: every input and the output). At
:meth:`blocks.DiagramBuilder.build`, :func:`resolve_shapes` joins the groups that are
wired to each other, collects the shapes of the fixed ports wired to each joined group,
and puts in the place of every block of the group whose shape changes a new block of
that shape: the same class constructed from the same arguments (the block base records
every constructor call) with ``shape=``. The block object that was added stays what it
was, a block of the provisional shape; the diagram's block is ``diagram.children[name]``.
Rules:

* one shape wired to a group: the group takes it;
* nothing fixed wired to it: the group keeps its default (a scalar);
* a scalar ``()`` and a one-element vector ``(1,)``: the group takes ``(1,)`` (the SISO
  ports of ``StateSpace``/``TransferFunction``), since the meaning is the same value;
* anything else: :class:`~blocks.errors.ShapeMismatchError` naming both ports.

Afterwards, every wire that still joins a scalar to a ``(1,)`` port gets a
:class:`ShapeCast` block (named ``<destination block>_<port>_cast``) that passes the
value through with the other shape, so ``Clock -> TransferFunction`` just works. Other
shape differences remain the builder's :class:`~blocks.errors.ShapeMismatchError`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable

import numpy as np

from .block import Block, LocalContext
from .errors import ShapeMismatchError

__all__ = ["inferred_shape_ports", "resolve_shapes", "ShapeCast"]

Shape = tuple[int, ...]


def inferred_shape_ports(block: Any) -> frozenset[tuple[str, str]]:
    """The ``("in" | "out", name)`` ports whose shape ``block`` infers from its wiring (empty if none).

    Parameters
    ----------
    block : Block or Diagram
        Any child of a builder.
    """
    rec = getattr(block, "_shape_inference", None)
    return rec.ports if rec is not None else frozenset()


def _shape_str(shape: Shape) -> str:
    return "scalar ()" if shape == () else str(tuple(shape))


def _unambiguous(a: Shape, b: Shape) -> bool:
    return {tuple(a), tuple(b)} == {(), (1,)}


def resolve_shapes(builder: Any) -> None:
    """Give every shape-inferring child of ``builder`` its shape and insert the scalar/(1,) casts.

    Called by :meth:`blocks.DiagramBuilder.build` before validation. Replaces the inferring
    blocks whose shape changes by blocks of their shape and adds :class:`ShapeCast` children and
    their wires to the builder.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder being built.

    Raises
    ------
    ShapeMismatchError
        when one group of inferring blocks is wired to two incompatible shapes; the message
        names both ports.
    """
    children = builder._children
    conns = builder._connections
    parent = {n: n for n, c in children.items() if inferred_shape_ports(c)}

    def find(n: str) -> str:
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    def node(block: str, kind: str, port: str) -> str | None:
        return block if (kind, port) in inferred_shape_ports(children[block]) else None

    for c in conns:
        s, d = node(c.src_block, "out", c.src), node(c.dst_block, "in", c.dst)
        if s and d:
            parent[find(s)] = find(d)
    # per group: (fixed shape, fixed port path, group port path)
    fixed: dict[str, list[tuple[Shape, str, str]]] = {}
    for c in conns:
        s, d = node(c.src_block, "out", c.src), node(c.dst_block, "in", c.dst)
        if s and not d:
            shp = tuple(children[c.dst_block].input_port(c.dst).shape)
            fixed.setdefault(find(s), []).append((shp, f"input port {c.dst_block}.{c.dst}",
                                                  f"output port {c.src_block}.{c.src}"))
        elif d and not s:
            shp = tuple(children[c.src_block].output_port(c.src).shape)
            fixed.setdefault(find(d), []).append((shp, f"output port {c.src_block}.{c.src}",
                                                  f"input port {c.dst_block}.{c.dst}"))
    chosen: dict[str, Shape] = {}
    for root in {find(n) for n in parent}:
        seen = fixed.get(root, [])
        shapes = {s for s, _, _ in seen}
        if not shapes:
            chosen[root] = children[root]._shape_inference.default
        elif len(shapes) == 1:
            chosen[root] = next(iter(shapes))
        elif shapes == {(), (1,)}:
            chosen[root] = (1,)
        else:
            a = seen[0]
            b = next(x for x in seen if x[0] != a[0] and not _unambiguous(x[0], a[0]))
            raise ShapeMismatchError(
                f"diagram '{builder.name}': {a[2]} takes its shape from its wiring, but it is joined to {a[1]} "
                f"(shape {_shape_str(a[0])}) and, through blocks of the same shape, {b[2]} is joined to {b[1]} "
                f"(shape {_shape_str(b[0])}); give the blocks between them an explicit shape= or fix the wiring",
                block=a[2].split()[-1].rsplit(".", 1)[0], port=a[2].rsplit(".", 1)[1])
    for n in parent:
        rec = children[n]._shape_inference
        shape = chosen[find(n)]
        if rec.current != shape:
            children[n] = rec.rebuild(children[n], shape)
    _insert_casts(builder)


def _insert_casts(builder: Any) -> None:
    children = builder._children
    new: list = []  # of diagram.Connection (diagram.py imports this module, not the reverse)
    for c in builder._connections:
        src = tuple(children[c.src_block].output_port(c.src).shape)
        dst = tuple(children[c.dst_block].input_port(c.dst).shape)
        if src != dst and _unambiguous(src, dst):
            name = f"{c.dst_block}_{c.dst}_cast"
            k = 1
            while name in children:
                name, k = f"{c.dst_block}_{c.dst}_cast{k}", k + 1
            children[name] = ShapeCast(src, dst, name=name)
            # the wire split in two around the cast (replace: no import of .diagram, which imports this module)
            new += [dataclasses.replace(c, dst_block=name, dst="u"), dataclasses.replace(c, src_block=name, src="y")]
        else:
            new.append(c)
    builder._connections[:] = new


class ShapeCast(Block):
    """Pass a value between a scalar ``()`` port and a one-element vector ``(1,)`` port, ``y = u``.

    Inserted by :func:`resolve_shapes` where a wire joins those two shapes.

    Parameters
    ----------
    src_shape : tuple of int
        Shape of ``u``: ``()`` or ``(1,)``.
    dst_shape : tuple of int
        Shape of ``y``: the other one.
    name : str, optional
        Block name.

    Ports
    -----
    u : input, ``src_shape``
    y : output, ``dst_shape``; direct feedthrough
    """

    def __init__(self, src_shape: Shape, dst_shape: Shape, *, name: str | None = None) -> None:
        super().__init__(name)
        self.declare_input("u", src_shape)
        to_vector = tuple(dst_shape) == (1,)
        self.declare_output("y", dst_shape, self.calc_vector if to_vector else self.calc_scalar)

    def calc_vector(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        return u if ctx.xp.symbolic else np.array([u], dtype=float).reshape(1)

    def calc_scalar(self, ctx: LocalContext) -> Any:
        u = ctx.u["u"]
        return u if ctx.xp.symbolic else float(u[0])
