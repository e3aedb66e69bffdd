"""What the master steps: one unit per co-simulation FMU block, one for all native blocks together.

A unit has named input and output ports (flat float vectors), a direct-feedthrough map
(output -> inputs it reads at the same instant) and four operations: ``evaluate`` (set inputs at
the present communication point and read the outputs, no time passes), ``step`` (advance from
``t`` to ``t + h`` with inputs given as functions of time), and ``save`` / ``restore`` (the
unit's complete state at a communication point, for rollback and loop iteration).
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Mapping

import numpy as np

from blocks import DiagramBuilder, simulate

from ..importer.cs import CoSimulationFMUBlock

__all__ = ["FMUUnit", "NativeUnit"]

InputFn = Callable[[float], np.ndarray]


class FMUUnit:
    """A co-simulation FMU block driven directly through its FMU instance.

    Inputs are held over a step (an FMU takes one value per input and step): ``constant``
    connections give the value at the start of the step, ``linear`` ones the value of the
    extrapolation (or interpolation) at its middle, which makes the held input's integral
    over the step second-order accurate.
    """

    def __init__(self, block: CoSimulationFMUBlock) -> None:
        self.block = block
        self.name = block.name
        self.step_size = float(block.step)
        self.inputs = {g.name: int(g.size) for g in block.input_groups}
        self.outputs = {g.name: int(g.size) for g in block.output_groups}
        self.feedthrough = _fmu_feedthrough(block)
        self.stopped_at: float | None = None
        self.do_steps = 0

    @property
    def _fmu(self) -> Any:
        return self.block._inst.fmu

    def start(self, params: Mapping[str, np.ndarray], t0: float) -> None:
        """Reset and initialize the FMU with ``params`` at ``t0``."""
        self.block._initialize(dict(params), t0)
        self.stopped_at = None
        self.do_steps = 0

    def _set(self, u: Mapping[str, np.ndarray], t: float) -> None:
        blk = self.block
        for name, value in u.items():
            blk._guard(blk._in_acc[name].set, self._fmu, value, what=f"set input '{name}'", time=t)

    def _get(self, t: float) -> dict[str, np.ndarray]:
        blk = self.block
        y = np.asarray(blk._guard(blk._out_acc.get, self._fmu, what="get outputs", time=t), dtype=float).ravel()
        return {n: y[s].copy() for n, s in blk._out_slices.items()}

    def evaluate(self, t: float, u: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Set ``u`` at the communication point ``t`` and read the outputs."""
        self._set(u, t)
        return self._get(t)

    def step(self, t: float, h: float, u: Mapping[str, tuple[InputFn, bool]]) -> dict[str, np.ndarray]:
        """``doStep(t, h)`` with each input held at its value (start or middle of the step); outputs at ``t + h``."""
        self._set({n: fn(t + 0.5 * h) if mid else fn(t) for n, (fn, mid) in u.items()}, t)
        stop = self.block._do_step(self._fmu, t, h)
        self.do_steps += 1
        if stop is not None:
            self.stopped_at = float(stop)
        return self._get(t + h)

    def save(self) -> Any:
        three = self.block.fmi_major == 3
        return self.block._inst.call("getFMUState" if three else "getFMUstate")

    def restore(self, state: Any) -> None:
        three = self.block.fmi_major == 3
        self.block._inst.call("setFMUState" if three else "setFMUstate", state)
        self.stopped_at = None

    def free(self, state: Any) -> None:
        three = self.block.fmi_major == 3
        self.block._inst.call("freeFMUState" if three else "freeFMUstate", state)

    def can_save(self) -> bool:
        return bool(getattr(self.block.archive.md.coSimulation, "canGetAndSetFMUstate", False))


def _fmu_feedthrough(block: CoSimulationFMUBlock) -> dict[str, tuple[str, ...]]:
    """Output port -> input ports it depends on directly, from ``ModelStructure/Outputs``.

    An output not listed, or listed without ``dependencies``, depends on every input (the
    standard's default).
    """
    port_of = {id(v): g.name for g in block.input_groups for v in g.variables}
    listed = {id(u.variable): u for u in block.archive.md.outputs}
    names = [g.name for g in block.input_groups]
    out = {}
    for g in block.output_groups:
        deps: set[str] = set()
        for v in g.variables:
            unknown = listed.get(id(v))
            if unknown is None or unknown.dependencies is None:
                deps.update(names)
            else:
                deps.update(port_of[id(d)] for d in unknown.dependencies if id(d) in port_of)
        out[g.name] = tuple(n for n in names if n in deps)
    return out


class NativeUnit:
    """The diagram's native blocks (copies of them) as one sub-diagram run by :func:`blocks.simulate`.

    Native inputs fed by an FMU (or a top-level input) become inputs of the sub-diagram, native
    outputs read by an FMU become its outputs. Between communication points the sub-diagram is
    integrated by the engine with the inputs as functions of time (a line for ``linear``
    connections), so a native block sees the extrapolated ramp itself.

    Parameters
    ----------
    children : dict of str to Block or Diagram
        The native children of the top-level diagram (copied, the originals are untouched).
    connections : list of (src, dst)
        Wires between native children, as ``((block, port), (block, port))``.
    inputs : dict of str to (block, port)
        Sub-diagram input name -> the native input it drives.
    outputs : dict of str to (block, port)
        Sub-diagram output name -> the native output it shows.
    solver : dict
        Keywords of :func:`blocks.simulate` (``solver``, ``dt``, ``rtol``, ...).
    """

    name = "native"

    def __init__(self, children: Mapping[str, Any], connections: list, inputs: Mapping[str, tuple[str, str]],
                 outputs: Mapping[str, tuple[str, str]], solver: Mapping[str, Any]) -> None:
        b = DiagramBuilder("native")
        for child in children.values():
            b.add(copy.deepcopy(child))
        for (sb, sp), (db, dp) in connections:
            b.connect(f"{sb}.{sp}", f"{db}.{dp}")
        for name, (blk, port) in inputs.items():
            b.export_input(f"{blk}.{port}", name=name)
        for name, (blk, port) in outputs.items():
            b.export_output(f"{blk}.{port}", name=name)
        self.diagram = b.build()
        d = self.diagram
        self.inputs = {n: int(np.prod(p.shape)) for n, p in d.input_ports.items()}
        self.outputs = {n: int(np.prod(p.shape)) for n, p in d.output_ports.items()}
        self._shapes = {n: tuple(p.shape) for n, p in d.input_ports.items()}
        self.feedthrough = {n: tuple(d.flat.exported_feedthrough(n)) for n in d.output_ports}
        self.solver = dict(solver)
        self.record = [n for n in d.output_ports]
        self.ctx: Any = None
        self.step_size = float("inf")
        self.stopped_at: float | None = None
        self.do_steps = 0
        self.signals: dict[str, np.ndarray] = {}

    def signal_paths(self) -> list[str]:
        """Every output port of the native blocks (recorded at the communication points)."""
        paths = []
        for name, child in self.diagram.children.items():
            paths += [f"{name}.{p}" for p in child.output_ports]
        return paths

    def start(self, params: Mapping[str, Mapping[str, np.ndarray]], t0: float) -> None:
        ctx = self.diagram.create_context()
        for leaf, values in params.items():
            if leaf in ctx.params:
                ctx.params[leaf] = {k: np.array(v, copy=True) for k, v in values.items()}
        ctx.check_parameters()
        ctx.reset_states()
        ctx.t = float(t0)
        self.ctx = ctx
        self.do_steps = 0

    def _shaped(self, u: Mapping[str, Any]) -> dict[str, Any]:
        out = {}
        for n, v in u.items():
            shape = self._shapes[n]
            out[n] = (lambda t, f=v, s=shape: np.reshape(f(t), s)) if callable(v) else np.reshape(v, shape)
        return out

    def _run(self, t1: float, u: Mapping[str, Any]) -> Any:
        kw = dict(self.solver)
        return simulate(self.diagram, t1, context=self.ctx, inputs=self._shaped(u),
                        record=self.record + self.signal_paths(), **kw)

    def _read(self, res: Any) -> dict[str, np.ndarray]:
        self.signals = {p: np.asarray(res[p][-1], dtype=float).copy() for p in self.signal_paths()}
        return {n: np.asarray(res[n][-1], dtype=float).ravel().copy() for n in self.outputs}

    def evaluate(self, t: float, u: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Outputs at the present time with inputs ``u`` (a run of length zero; the state is kept)."""
        return self._read(self._run(self.ctx.t, u))

    def step(self, t: float, h: float, u: Mapping[str, tuple[InputFn, bool]]) -> dict[str, np.ndarray]:
        res = self._run(t + h, {n: fn for n, (fn, _mid) in u.items()})
        self.ctx = res.context
        self.do_steps += 1
        return self._read(res)

    def save(self) -> Any:
        return self.ctx.copy()

    def restore(self, state: Any) -> None:
        self.ctx = state.copy()

    def free(self, state: Any) -> None:
        pass

    def can_save(self) -> bool:
        return True
