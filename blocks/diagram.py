"""Diagrams: blocks wired by name, validated at build time, usable as blocks themselves.

:class:`DiagramBuilder` collects blocks and connections; :meth:`DiagramBuilder.build`
checks the wiring (unknown names, shapes, double and missing connections,
algebraic loops on the port graph) and returns an immutable :class:`Diagram`.
A diagram exports inputs and outputs, so it can be added to another builder;
names then nest (``robot.wall.f``).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Callable, Hashable, Sequence, TypeVar, Union

from .block import Block, InputPort, OutputPort
from .errors import (BuilderUsedError, DeclarationError, DoubleWiringError, DuplicateNameError, ShapeMismatchError,
                     UnconnectedInputError, UnknownNameError, WiringError, suggest)

__all__ = ["Diagram", "DiagramBuilder", "Connection"]

PortRef = Union[str, InputPort, OutputPort]
_T = TypeVar("_T")

# the built diagram each block belongs to, by identity (a copy of a block is a new, free block)
_OWNER: "weakref.WeakKeyDictionary[Any, str]" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Connection:
    """One wire at one diagram level: ``src`` output of child ``src_block`` to input ``dst`` of ``dst_block``.

    Attributes
    ----------
    src_block : str
        Name of the child (block or subdiagram) whose output drives the wire.
    src : str
        Name of that output port.
    dst_block : str
        Name of the child whose input the wire feeds.
    dst : str
        Name of that input port.
    """

    src_block: str
    src: str
    dst_block: str
    dst: str

    def __str__(self) -> str:
        return f"{self.src_block}.{self.src} -> {self.dst_block}.{self.dst}"


def _shape_str(shape: tuple[int, ...]) -> str:
    return "scalar ()" if shape == () else str(tuple(shape))


class Diagram:
    """A validated, immutable block diagram. Build one with :class:`DiagramBuilder`.

    A diagram has no calc functions of its own: the simulator flattens it to
    its leaf blocks. Its exported inputs and outputs make it usable as a block
    inside another diagram.

    Attributes
    ----------
    name : str
        Name of the diagram (its prefix when nested).
    children : dict of str to Block or Diagram
        The direct children by name.
    connections : list of Connection
        The wires at this level.
    exported_inputs : dict of str to list of (str, str)
        Each diagram input by name, with the ``(child, input port)`` pairs it feeds.
    exported_outputs : dict of str to (str, str)
        Each diagram output by name, with the ``(child, output port)`` it forwards.

    The constructor is :meth:`DiagramBuilder.build`'s: it takes the builder's validated
    children and wires as they are.
    """

    symbolic = True

    def __init__(self, name: str, children: dict[str, Any], connections: list[Connection],
                 exported_inputs: dict[str, list[tuple[str, str]]],
                 exported_outputs: dict[str, tuple[str, str]]) -> None:
        self.name = name
        self.children = dict(children)
        self.connections = list(connections)
        self.exported_inputs = {k: list(v) for k, v in exported_inputs.items()}
        self.exported_outputs = dict(exported_outputs)
        self._cache: dict[Hashable, Any] = {}
        self.symbolic = all(getattr(c, "symbolic", True) for c in self.children.values())
        self._inputs = {n: InputPort(self, n, self._child_input(refs[0]).shape)  # type: ignore[arg-type]
                        for n, refs in self.exported_inputs.items()}
        self._outputs = {}
        self._flat = None
        from .flatten import flatten  # the flat view also checks loops across levels
        flat = flatten(self)
        self._flat = flat
        for n, ref in self.exported_outputs.items():
            port = self._child_output(ref)
            ft = tuple(flat.exported_feedthrough(n))
            self._outputs[n] = OutputPort(self, n, port.shape, None, ft)  # type: ignore[arg-type]
        self._own_children()

    def _own_children(self) -> None:
        for child in self.children.values():  # a block belongs to one diagram (DiagramBuilder.add checks it)
            _OWNER[child] = self.name

    def cached(self, key: Hashable, build: Callable[[], _T]) -> _T:
        """What the engine derives from this diagram, computed once by ``build()`` and kept here.

        The diagram is immutable, so its layout, fused system and compiled kernels never go stale; this
        dict is the one place they are kept. It is not pickled (it holds CasADi objects and loaded
        libraries): an unpickled diagram rebuilds them on first use.

        Parameters
        ----------
        key : hashable
            What is kept (``"layout"``, ``("batch_kernel", method, ...)``).
        build : callable
            ``build() -> value``, called only when ``key`` is not kept yet.

        Returns
        -------
        object
            The kept value.
        """
        if key not in self._cache:  # not try/except: an error of build() must not show a KeyError as its context
            self._cache[key] = build()
        return self._cache[key]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    def copy(self, name: str | None = None) -> "Diagram":
        """A copy of the diagram with its own blocks (deep), to use a subsystem twice: ``b.add(sub.copy("right"))``.

        A block object belongs to one diagram; the copy's blocks are new objects of the same
        declarations and defaults, so the copy can go where the original cannot.

        Parameters
        ----------
        name : str, optional
            The copy's name (its prefix when nested); default the original's.

        Returns
        -------
        Diagram
            The copy, nothing derived from the original kept (its fused system is built anew).

        Raises
        ------
        DeclarationError
            for a name that is not letters, digits and ``_``.
        """
        import copy as _copy
        new = _copy.deepcopy(self)
        if name is not None:
            if not isinstance(name, str) or not name or not all(ch.isalnum() or ch == "_" for ch in name):
                raise DeclarationError(f"diagram '{self.name}': invalid copy name {name!r}: use letters, digits "
                                       f"and '_'", block=self.name)
            new.name = name
            new._own_children()
        return new

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._own_children()

    # -- block-like interface --------------------------------------------------
    @property
    def input_ports(self) -> dict[str, InputPort]:
        return dict(self._inputs)

    @property
    def output_ports(self) -> dict[str, OutputPort]:
        return dict(self._outputs)

    def input_port(self, name: str) -> InputPort:
        """The exported input ``name`` (a port of the diagram used as a block).

        Parameters
        ----------
        name : str
            Name given to :meth:`DiagramBuilder.export_input`.

        Raises
        ------
        UnknownNameError
            when the diagram exports no such input (the message lists those it exports).
        """
        if name not in self._inputs:
            raise UnknownNameError(f"diagram '{self.name}' exports no input '{name}'" + suggest(name, self._inputs)
                                   + f" (exported inputs: {sorted(self._inputs) or 'none'})",
                                   block=self.name, port=name)
        return self._inputs[name]

    def output_port(self, name: str) -> OutputPort:
        """The exported output ``name`` (a port of the diagram used as a block).

        Parameters
        ----------
        name : str
            Name given to :meth:`DiagramBuilder.export_output`.

        Raises
        ------
        UnknownNameError
            when the diagram exports no such output (the message lists those it exports).
        """
        if name not in self._outputs:
            raise UnknownNameError(f"diagram '{self.name}' exports no output '{name}'" + suggest(name, self._outputs)
                                   + f" (exported outputs: {sorted(self._outputs) or 'none'})",
                                   block=self.name, port=name)
        return self._outputs[name]

    # -- introspection ---------------------------------------------------------
    @property
    def flat(self):
        """The flattened view (:class:`blocks.flatten.FlatDiagram`) used by the simulator."""
        return self._flat

    def create_context(self):
        """A new :class:`blocks.Context` with every parameter and initial state at its default."""
        from .context import Context
        return Context.default(self)

    def connection_table(self) -> str:
        """A readable table of every wire, at every level, with shapes."""
        rows = [("source", "destination", "shape")]
        for path, d in self._walk():
            pre = f"{path}." if path else ""
            for c in d.connections:
                shape = d._child_output((c.src_block, c.src)).shape
                rows.append((f"{pre}{c.src_block}.{c.src}", f"{pre}{c.dst_block}.{c.dst}", _shape_str(shape)))
            for n, refs in d.exported_inputs.items():
                for b, p in refs:
                    rows.append((f"{pre}{n} (diagram input)", f"{pre}{b}.{p}", _shape_str(d._inputs[n].shape)))
            for n, (b, p) in d.exported_outputs.items():
                rows.append((f"{pre}{b}.{p}", f"{pre}{n} (diagram output)", _shape_str(d._outputs[n].shape)))
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        lines = [f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows]
        lines.insert(1, "-" * len(lines[0]))
        return "\n".join(lines)

    def to_dot(self) -> str:
        """Graphviz source of the diagram: one record node per leaf block (its input ports on the
        left, name and class in the middle, outputs on the right), subdiagrams as clusters, one
        edge per wire between ports.

        Render it with Graphviz (``dot -Tsvg diagram.dot -o diagram.svg``) or any DOT viewer;
        without Graphviz, :meth:`plot` draws the same diagram with matplotlib.

        Returns
        -------
        str
            The DOT source (``digraph``, left to right).
        """
        out = [f'digraph "{self.name}" {{', "  rankdir=LR;", "  node [shape=box, fontname=Helvetica];"]

        def emit(d: Diagram, prefix: str, indent: str) -> None:
            for name, child in d.children.items():
                path = f"{prefix}{name}"
                if isinstance(child, Diagram):
                    out.append(f'{indent}subgraph "cluster_{path}" {{ label="{name}";')
                    emit(child, path + ".", indent + "  ")
                    out.append(f"{indent}}}")
                else:
                    ins = "|".join(f"<i_{p}>{p}" for p in child._inputs)
                    outs = "|".join(f"<o_{p}>{p}" for p in child._outputs)
                    label = f"{{{{{ins}}}|{name}\\n{type(child).__name__}|{{{outs}}}}}"
                    out.append(f'{indent}"{path}" [shape=record, label="{label}"];')

        emit(self, "", "  ")
        flat = self._flat
        for dst, src in flat.sources.items():
            (sb, sp), (db, dp) = src, dst
            out.append(f'  "{sb}":"o_{sp}" -> "{db}":"i_{dp}";')
        out.append("}")
        return "\n".join(out)

    def __repr__(self) -> str:
        return f"<Diagram '{self.name}' with {len(self.children)} blocks>"

    def plot(self, ax: Any = None, *, expand: bool = True, title: str | None = None) -> Any:
        """Draw the blocks and wires with matplotlib (no Graphviz needed); see :func:`blocks.plot.plot_diagram`.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new figure.
        expand : bool, default True
            Subdiagrams drawn expanded (their blocks in a frame) or collapsed (one box).
        title : str, optional
            Title; default the name and block count.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plot import plot_diagram
        return plot_diagram(self, ax, expand=expand, title=title)

    def _repr_svg_(self) -> str:
        from .plot import diagram_svg  # notebooks: Graphviz when installed, else matplotlib
        return diagram_svg(self)

    def _repr_html_(self) -> str:
        return (f"<div><b>Diagram '{self.name}'</b>: {len(self.flat.leaves)} blocks, "
                f"{len(self.flat.sources)} wires<br>{self._repr_svg_()}</div>")

    # -- helpers ---------------------------------------------------------------
    def _walk(self, path: str = ""):
        yield path, self
        for n, c in self.children.items():
            if isinstance(c, Diagram):
                yield from c._walk(f"{path}.{n}" if path else n)

    def _child_input(self, ref: tuple[str, str]) -> InputPort:
        return self.children[ref[0]].input_port(ref[1])

    def _child_output(self, ref: tuple[str, str]) -> OutputPort:
        return self.children[ref[0]].output_port(ref[1])


class DiagramBuilder:
    """Collects blocks and wires, then builds a validated :class:`Diagram`.

    Parameters
    ----------
    name : str
        Name of the diagram (``"root"`` by default; used as a prefix only when
        the diagram is nested in another).

    Examples
    --------
    >>> from blocks import library as L
    >>> b = DiagramBuilder()
    >>> src = b.add(L.Constant(2.0, name="c"))
    >>> k = b.add(L.Gain(3.0, name="gain"))
    >>> b.connect("c.y", "gain.u")
    >>> d = b.build()
    >>> float(blocks.simulate(d, 1.0, dt=0.5)["gain.y"][-1])
    6.0
    """

    def __init__(self, name: str = "root") -> None:
        if not isinstance(name, str) or not name or not all(ch.isalnum() or ch == "_" for ch in name):
            raise DeclarationError(f"invalid diagram name {name!r}: use letters, digits and '_'", block=str(name))
        self.name = name
        self._children: dict[str, Any] = {}
        self._connections: list[Connection] = []
        self._exported_inputs: dict[str, list[tuple[str, str]]] = {}
        self._exported_outputs: dict[str, tuple[str, str]] = {}
        self._built = False

    def __repr__(self) -> str:
        kinds = ", ".join(f"{n}: {type(c).__name__}" for n, c in list(self._children.items())[:10])
        more = f", ... {len(self._children) - 10} more" if len(self._children) > 10 else ""
        state = "built" if self._built else "open"
        return (f"<DiagramBuilder '{self.name}' ({state}): {len(self._children)} blocks [{kinds}{more}], "
                f"{len(self._connections)} wires, inputs {sorted(self._exported_inputs) or 'none'}, "
                f"outputs {sorted(self._exported_outputs) or 'none'}>")

    def _check_unbuilt(self, what: str) -> None:
        if self._built:
            raise BuilderUsedError(
                f"diagram builder '{self.name}': {what} after build(); a builder makes one diagram and its blocks "
                f"belong to that diagram. Use a new DiagramBuilder (with new blocks) for another diagram",
                block=self.name)

    def add(self, block: Any) -> Any:
        """Add a block or a built diagram; returns it (so ``k = b.add(L.Gain(...))`` reads well).

        Parameters
        ----------
        block : Block or Diagram
            A new block, or a built diagram to nest (its exported ports become the
            child's ports). Its ``name`` is its name in this diagram.

        Raises
        ------
        DuplicateNameError
            if a child of that name exists already.
        BuilderUsedError
            after :meth:`build`, or if ``block`` already belongs to a built diagram.
        """
        self._check_unbuilt("add()")
        if not isinstance(block, (Block, Diagram)):
            raise WiringError(f"diagram '{self.name}': add() takes a Block or a Diagram, got {type(block).__name__}",
                              block=self.name)
        owner = _OWNER.get(block)
        if owner is not None:
            raise BuilderUsedError(
                f"diagram '{self.name}': block '{block.name}' already belongs to the built diagram '{owner}'; two "
                f"diagrams never share a block object. Create a new {type(block).__name__} (or add a "
                f"copy.deepcopy of it)", block=block.name)
        if block.name in self._children:
            other = self._children[block.name]
            if other is block:
                raise DuplicateNameError(f"diagram '{self.name}': block '{block.name}' was added twice",
                                         block=block.name)
            raise DuplicateNameError(
                f"diagram '{self.name}': two blocks are named '{block.name}' "
                f"({type(other).__name__} and {type(block).__name__}); give one another name=",
                block=block.name)
        if any(block is c for c in self._children.values()):
            raise DuplicateNameError(f"diagram '{self.name}': the same block object was added twice",
                                     block=block.name)
        self._children[block.name] = block
        return block

    def connect(self, src: PortRef, dst: PortRef) -> None:
        """Wire output ``src`` ("block.port" or an OutputPort) to input ``dst``.

        Fan-out (one output to several inputs) is allowed; an input accepts one wire.
        Shapes, double wiring and unconnected inputs are checked by :meth:`build`.

        Parameters
        ----------
        src : str or OutputPort
            The driving output, ``"block.port"`` (a child of this builder) or the port object.
        dst : str or InputPort
            The driven input, ``"block.port"`` or the port object.

        Raises
        ------
        UnknownNameError
            for a block or port this builder does not have (with the nearest name).
        WiringError
            for an input given as ``src``, an output as ``dst``, or a malformed reference.
        BuilderUsedError
            after :meth:`build`.
        """
        self._check_unbuilt("connect()")
        sb, sp = self._ref(src, "output")
        db, dp = self._ref(dst, "input")
        self._connections.append(Connection(sb, sp, db, dp))

    def export_input(self, dst: PortRef | Sequence[PortRef], name: str | None = None) -> str:
        """Make child input(s) ``dst`` a diagram input called ``name`` (one diagram input may feed several).

        Parameters
        ----------
        dst : str, InputPort or sequence of them
            The child input(s) the diagram input feeds (``"block.port"``); all must have the
            same shape.
        name : str, optional
            Name of the diagram input (the key of ``simulate(..., inputs=)``). Default: the
            first target's port name.

        Returns
        -------
        str
            The name of the diagram input.

        Raises
        ------
        DuplicateNameError
            when the diagram already exports an input of that name.
        """
        self._check_unbuilt("export_input()")
        targets = [dst] if isinstance(dst, (str, InputPort)) else list(dst)
        refs = [self._ref(t, "input") for t in targets]
        name = name or refs[0][1]
        if name in self._exported_inputs:
            raise DuplicateNameError(f"diagram '{self.name}' already exports an input '{name}'", block=self.name,
                                     port=name)
        self._exported_inputs[name] = refs
        return name

    def export_output(self, src: PortRef, name: str | None = None) -> str:
        """Make child output ``src`` a diagram output called ``name``.

        Parameters
        ----------
        src : str or OutputPort
            The child output forwarded (``"block.port"``).
        name : str, optional
            Name of the diagram output (``res[name]``). Default: the port's name.

        Returns
        -------
        str
            The name of the diagram output.

        Raises
        ------
        DuplicateNameError
            when the diagram already exports an output of that name.
        """
        self._check_unbuilt("export_output()")
        ref = self._ref(src, "output")
        name = name or ref[1]
        if name in self._exported_outputs:
            raise DuplicateNameError(f"diagram '{self.name}' already exports an output '{name}'", block=self.name,
                                     port=name)
        self._exported_outputs[name] = ref
        return name

    def build(self) -> Diagram:
        """Validate everything and return the :class:`Diagram`.

        Raises
        ------
        UnknownNameError, ShapeMismatchError, DoubleWiringError, UnconnectedInputError, AlgebraicLoopError
        BuilderUsedError
            when called a second time (a builder is single-use, as Drake's).
        """
        self._check_unbuilt("build()")
        from .shapes import resolve_shapes  # blocks built without a shape take it from their wiring
        resolve_shapes(self)
        self._validate()
        d = Diagram(self.name, self._children, self._connections, self._exported_inputs,
                    self._exported_outputs)
        self._built = True
        return d

    # -- validation ------------------------------------------------------------
    def _ref(self, ref: PortRef, kind: str) -> tuple[str, str]:
        if isinstance(ref, (InputPort, OutputPort)):
            if (kind == "input") != isinstance(ref, InputPort):
                raise WiringError(f"diagram '{self.name}': {ref.path} is an {'input' if kind == 'output' else 'output'}"
                                  f" port; expected an {kind} port here", block=ref.block.name, port=ref.name)
            owner = self._children.get(ref.block.name)
            if owner is not ref.block:
                raise UnknownNameError(f"diagram '{self.name}': port {ref.path} belongs to a block that was not "
                                       f"added to this builder", block=ref.block.name, port=ref.name)
            return ref.block.name, ref.name
        if not isinstance(ref, str) or "." not in ref:
            raise WiringError(f"diagram '{self.name}': port reference {ref!r} must be 'block.port' or a port object",
                              block=self.name)
        bname, _, pname = ref.rpartition(".")
        if bname not in self._children:
            raise UnknownNameError(f"diagram '{self.name}' has no block '{bname}' (in {ref!r})"
                                   + suggest(bname, self._children)
                                   + f" (blocks: {sorted(self._children) or 'none'})", block=bname)
        child = self._children[bname]
        ports = child.input_ports if kind == "input" else child.output_ports
        if pname not in ports:
            other = child.output_ports if kind == "input" else child.input_ports
            hint = (f" ('{pname}' is an {'output' if kind == 'input' else 'input'} port)" if pname in other
                    else suggest(pname, ports))
            raise UnknownNameError(f"block '{bname}' has no {kind} port '{pname}'{hint}"
                                   f" ({kind}s: {sorted(ports) or 'none'})", block=bname, port=pname)
        return bname, pname

    def _validate(self) -> None:
        driven: dict[tuple[str, str], str] = {}
        for c in self._connections:
            src = self._children[c.src_block].output_port(c.src)
            dst = self._children[c.dst_block].input_port(c.dst)
            if tuple(src.shape) != tuple(dst.shape):
                raise ShapeMismatchError(
                    f"diagram '{self.name}': cannot connect output port {c.src_block}.{c.src} "
                    f"(shape {_shape_str(src.shape)}) to input port {c.dst_block}.{c.dst} "
                    f"(shape {_shape_str(dst.shape)}); insert a Mux/Demux/Gain or fix the declared shapes",
                    block=c.dst_block, port=c.dst)
            key = (c.dst_block, c.dst)
            if key in driven:
                raise DoubleWiringError(
                    f"diagram '{self.name}': input port {c.dst_block}.{c.dst} is wired twice "
                    f"(from {driven[key]} and from {c.src_block}.{c.src}); an input takes one source — "
                    f"use a Sum block to add signals", block=c.dst_block, port=c.dst)
            driven[key] = f"{c.src_block}.{c.src}"
        for name, refs in self._exported_inputs.items():
            shapes = {tuple(self._children[b].input_port(p).shape) for b, p in refs}
            if len(shapes) > 1:
                raise ShapeMismatchError(f"diagram '{self.name}': exported input '{name}' feeds ports of different "
                                         f"shapes {sorted(shapes)}", block=self.name, port=name)
            for b, p in refs:
                if (b, p) in driven:
                    raise DoubleWiringError(f"diagram '{self.name}': input port {b}.{p} is both wired (from "
                                            f"{driven[(b, p)]}) and exported as diagram input '{name}'",
                                            block=b, port=p)
                driven[(b, p)] = f"diagram input '{name}'"
        for bname, child in self._children.items():
            for pname, port in child.input_ports.items():
                if (bname, pname) not in driven and getattr(port, "default", None) is None:
                    raise UnconnectedInputError(
                        f"diagram '{self.name}': input port {bname}.{pname} (shape {_shape_str(port.shape)}) is not "
                        f"connected; connect it, export it with export_input('{bname}.{pname}'), or declare a "
                        f"default", block=bname, port=pname)
