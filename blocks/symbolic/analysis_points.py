"""Analysis points: a view of a diagram in which named signals take an additive input or are cut open.

An analysis point on signal ``s`` (an output port of a leaf, or some of its components) inserts, between
the port and every block it feeds, ``s' = s + du`` (an *injection*: ``du`` becomes a new input of the
view) or ``s' = du`` (an *opening*: the loop is cut there, its consumers see only ``du``). The port itself
keeps its value, so measuring ``s`` measures what its block produces, before the point. This is
Simulink's analysis point with a loop opening, and python-control's ``interconnect`` with the
connection at ``s`` removed and ``s`` made an external input and output.

The view is a diagram-like object whose flat view has one extra leaf per point; it is built for the
symbolic path only (:func:`blocks.symbolic.fusion.fuse`) and never simulated.
"""

from __future__ import annotations

import copy
from typing import Any

import casadi as ca

from ..block import Block
from ..specs import InputPort, SampleTime
from .fusion import flatten_symbolic, to_symbolic

__all__ = ["AnalysisPointView", "injection_input"]


def injection_input(k: int) -> str:
    """Name of the view's input that carries the injection of the ``k``-th point."""
    return f"analysis_point_{k}"


class _Injection(Block):
    """``y = s`` with the ``inject`` components plus ``du`` and the ``opened`` components replaced by it."""

    def __init__(self, name: str, shape: tuple[int, ...], inject: tuple[int, ...], opened: frozenset[int]) -> None:
        super().__init__(name)
        self._shape, self._inject, self._opened = shape, inject, opened
        self.declare_input("s", shape)
        if inject:
            self.declare_input("du", (len(inject),))
        self.declare_output("y", shape, self.calc_y)

    def calc_y(self, ctx: Any) -> Any:
        flat = flatten_symbolic(ctx.u["s"], self._shape, f"analysis point '{self.name}'")
        parts = [ca.SX(0) if i in self._opened else flat[i] for i in range(flat.numel())]
        for k, i in enumerate(self._inject):
            parts[i] = parts[i] + ctx.u["du"][k]
        return to_symbolic(ca.vertcat(*parts), self._shape)


class AnalysisPointView:
    """``diagram`` with analysis points (see the module docstring).

    Parameters
    ----------
    diagram : Diagram
        The diagram; it is not modified.
    points : list of (ref, inject, opened)
        ``ref = (leaf path, port)``; ``inject`` the flat components that take an input (in order);
        ``opened`` the flat components that are cut.

    Attributes
    ----------
    inputs : dict of ref to str
        The view's input that carries each point's injection (points with an injection only).
    """

    symbolic = True

    def __init__(self, diagram: Any, points: list[tuple[tuple[str, str], tuple[int, ...], frozenset[int]]]) -> None:
        self.base = diagram
        self.name = diagram.name
        self._cache: dict[Any, Any] = {}
        base = diagram.flat
        flat = copy.copy(base)
        flat.leaves = dict(base.leaves)
        flat.sources = dict(base.sources)
        flat.external = dict(base.external)
        flat.order = list(base.order)
        flat.sample_times = dict(base.sample_times)
        self._inputs = dict(diagram.input_ports)
        self.inputs: dict[tuple[str, str], str] = {}
        for k, (ref, inject, opened) in enumerate(points):
            path = f"analysis_point_{k}"
            shape = tuple(base.leaves[ref[0]].output_ports[ref[1]].shape)
            block = _Injection(path, shape, tuple(inject), frozenset(opened))
            flat.leaves[path] = block
            # continuous: it passes a held value on as it is, and computes this hit's value in a hit's pass
            flat.sample_times[path] = SampleTime.continuous()
            for dst, src in base.sources.items():
                if src == ref:
                    flat.sources[dst] = (path, "y")
            flat.sources[(path, "s")] = ref
            if inject:
                name = injection_input(k)
                flat.external[(path, "du")] = name
                self._inputs[name] = InputPort(block, name, (len(inject),))  # type: ignore[arg-type]
                self.inputs[ref] = name
            # right after its source: every consumer of the source comes later in the order
            flat.order.insert(flat.order.index(ref) + 1, (path, "y"))
        self._flat = flat

    def cached(self, key: Any, build: Any) -> Any:
        """What the engine derives from the view (layout, fused system), computed once (see ``Diagram.cached``)."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    @property
    def flat(self) -> Any:
        return self._flat

    @property
    def input_ports(self) -> dict[str, InputPort]:
        return dict(self._inputs)

    @property
    def output_ports(self) -> dict[str, Any]:
        return self.base.output_ports
