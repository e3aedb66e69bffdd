"""The simulator-owned values of a diagram: time, states and parameters.

A :class:`Context` is plain data (numpy arrays and dicts), so it copies
(save/restore), varies (sweeps) and serialises (results) cheaply. Blocks hold
no values; the layout that maps each leaf's state to a slice of the flat
vectors is a :class:`Layout`, computed once per diagram.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ParameterError, UnknownNameError, suggest

__all__ = ["Context", "Layout", "layout_of", "flat_params", "flat_inputs"]


@dataclass(frozen=True)
class Slot:
    """Where one leaf's state lives in a flat vector."""

    path: str
    start: int
    stop: int
    shape: tuple[int, ...]


@dataclass
class Layout:
    """State and parameter layout of a flattened diagram (computed once, cached on the diagram)."""

    x_slots: dict[str, Slot]
    z_slots: dict[str, Slot]
    nx: int
    nz: int
    param_specs: dict[str, dict[str, Any]]
    input_shapes: dict[str, tuple[int, ...]]
    held_slots: dict[tuple[str, str], Slot] = field(default_factory=dict)
    """Held outputs of discrete blocks, ``(leaf, port) -> slot`` in ``z`` after every block's own
    discrete state: the value computed at the last hit (part of the state of a sampled-data run)."""

    def nonfinite_block(self, x: np.ndarray) -> str | None:
        """The leaf owning the first non-finite element of continuous state vector ``x`` (None if all finite)."""
        for path, s in self.x_slots.items():
            if not np.all(np.isfinite(x[s.start:s.stop])):
                return path
        return None

    def param_paths(self) -> list[str]:
        """Every parameter as ``"leaf.path.name"``, in layout order."""
        return [f"{b}.{n}" for b, specs in self.param_specs.items() for n in specs]


def layout_of(diagram: Any) -> Layout:
    """Return (and cache) the :class:`Layout` of ``diagram``."""
    return diagram.cached("layout", lambda: _layout(diagram))


def _layout(diagram: Any) -> Layout:
    flat = diagram.flat
    x_slots, z_slots = {}, {}
    nx = nz = 0
    for path, block in flat.leaves.items():
        if block.state_shape is not None:
            n = int(np.prod(block.state_shape))
            x_slots[path] = Slot(path, nx, nx + n, tuple(block.state_shape))
            nx += n
        if block.discrete_state_shape is not None:
            n = int(np.prod(block.discrete_state_shape))
            z_slots[path] = Slot(path, nz, nz + n, tuple(block.discrete_state_shape))
            nz += n
    held_slots = {}
    for path, port in flat.order:
        if flat.is_discrete(path):
            shape = tuple(flat.leaves[path].output_ports[port].shape)
            n = int(np.prod(shape))
            held_slots[(path, port)] = Slot(f"{path}.{port}", nz, nz + n, shape)
            nz += n
    specs = {path: block.parameters_at(path) for path, block in flat.leaves.items() if block.parameters}
    shapes = {name: tuple(port.shape) for name, port in diagram.input_ports.items()}
    return Layout(x_slots, z_slots, nx, nz, specs, shapes, held_slots)


@dataclass
class Context:
    """Time, continuous state ``x``, discrete state ``z``, parameters and diagram inputs.

    Attributes
    ----------
    diagram : Diagram
        The diagram whose values these are (its layout fixes where each leaf's state lives).
    t : float
        Time [s].
    x : ndarray, shape (nx,)
        All continuous states, leaf after leaf (see :meth:`state`).
    z : ndarray, shape (nz,)
        All discrete states, then the held outputs of discrete blocks (``Layout.held_slots``).
    params : dict of str to dict of str to ndarray
        Parameter values by leaf path and name.
    inputs : dict of str to ndarray
        Values of the top-level diagram inputs (constant over a run), if any.
    updates_done_at : float
        The instant whose periodic updates ``z`` already reflects (-inf for a fresh context).
    """

    diagram: Any
    t: float
    x: np.ndarray
    z: np.ndarray
    params: dict[str, dict[str, np.ndarray]]
    inputs: dict[str, np.ndarray] = field(default_factory=dict)
    updates_done_at: float = float("-inf")
    """Time of the last instant whose periodic updates are already applied to ``z`` (a run that
    continues from this context does not apply them twice)."""

    # -- construction ----------------------------------------------------------
    @classmethod
    def default(cls, diagram: Any, params: dict[str, Any] | None = None) -> "Context":
        """Defaults of every parameter (with ``params`` overrides) and the initial states they imply."""
        lay = layout_of(diagram)
        values = {b: {n: s.default.copy() for n, s in specs.items()} for b, specs in lay.param_specs.items()}
        ctx = cls(diagram, 0.0, np.zeros(lay.nx), np.zeros(lay.nz), values, {})
        for path, value in (params or {}).items():
            ctx.set_parameter(path, value, reset_states=False)
        ctx.check_parameters()
        ctx.reset_states()
        return ctx

    def copy(self) -> "Context":
        """A deep copy (save/restore)."""
        return Context(self.diagram, float(self.t), self.x.copy(), self.z.copy(),
                       {b: {n: v.copy() for n, v in p.items()} for b, p in self.params.items()},
                       {k: np.array(v, copy=True) for k, v in self.inputs.items()}, self.updates_done_at)

    def reset_states(self) -> None:
        """Set ``x`` and ``z`` to the initial states implied by the current parameters."""
        lay = layout_of(self.diagram)
        leaves = self.diagram.flat.leaves
        for path, slot in lay.x_slots.items():
            self.x[slot.start:slot.stop] = leaves[path].initial_state(self._block_params(path)).ravel()
        for path, slot in lay.z_slots.items():
            self.z[slot.start:slot.stop] = leaves[path].initial_discrete_state(self._block_params(path)).ravel()
        for (path, port), slot in lay.held_slots.items():
            self.z[slot.start:slot.stop] = leaves[path].initial_output(port, self._block_params(path)).ravel()

    # -- parameters ------------------------------------------------------------
    def set_parameter(self, path: str, value: Any, *, reset_states: bool = True) -> None:
        """Set parameter ``"leaf.path.name"`` (validated by the block's declared check).

        Parameters
        ----------
        path : str
            ``"leaf.path.name"``, e.g. ``"plant.k"``.
        value : array_like
            The new value, of the parameter's declared shape.
        reset_states : bool
            Also run the block's cross-parameter check and recompute the initial states (which may
            follow parameters, as ``x0``); False keeps the states, as for a run continued from a
            context, and leaves the check to :meth:`check_parameters`.

        Raises
        ------
        UnknownNameError, ParameterError
        """
        block_path, name = self._split_param(path)
        block = self.diagram.flat.leaves[block_path]
        self.params[block_path][name] = block.validate_parameter(name, value)
        if reset_states:
            block.check_parameters(self._block_params(block_path))
            self.reset_states()

    def get_parameter(self, path: str) -> np.ndarray:
        """Value of parameter ``"leaf.path.name"``.

        Parameters
        ----------
        path : str
            ``"leaf.path.name"``, e.g. ``"plant.k"`` or ``"sub.plant.k"`` in a nested diagram.

        Returns
        -------
        ndarray
            The value, of the parameter's declared shape (the context's own array: copy it
            before changing it in place).

        Raises
        ------
        ParameterError
            for an unknown block or parameter (with the nearest name).
        """
        block_path, name = self._split_param(path)
        return self.params[block_path][name]

    def check_parameters(self) -> None:
        """Run every block's cross-parameter check."""
        for path, block in self.diagram.flat.leaves.items():
            block.check_parameters(self._block_params(path))

    def parameter_dict(self) -> dict[str, Any]:
        """All parameters as ``{"leaf.name": list or float}`` (JSON-ready)."""
        return {f"{b}.{n}": (v.tolist() if v.ndim else float(v)) for b, p in self.params.items()
                for n, v in p.items()}

    # -- states ----------------------------------------------------------------
    def state(self, path: str) -> np.ndarray:
        """Continuous state of leaf ``path`` (a view into :attr:`x`, declared shape).

        Parameters
        ----------
        path : str
            Path of a leaf block with a continuous state, ``"plant"`` or ``"sub.plant"``.

        Raises
        ------
        UnknownNameError
            when no block with a continuous state has that path.
        """
        slot = self._slot(path, layout_of(self.diagram).x_slots, "continuous")
        return self.x[slot.start:slot.stop].reshape(slot.shape)

    def discrete_state(self, path: str) -> np.ndarray:
        """Discrete state of leaf ``path`` (a view into :attr:`z`, declared shape).

        Parameters
        ----------
        path : str
            Path of a leaf block with a discrete state.

        Raises
        ------
        UnknownNameError
            when no block with a discrete state has that path.
        """
        slot = self._slot(path, layout_of(self.diagram).z_slots, "discrete")
        return self.z[slot.start:slot.stop].reshape(slot.shape)

    def set_state(self, path: str, value: Any) -> None:
        """Set the continuous state of leaf ``path``.

        Parameters
        ----------
        path : str
            Path of a leaf block with a continuous state.
        value : array_like
            The new state, of the declared shape (or as many elements).

        Raises
        ------
        UnknownNameError
            for an unknown path.
        ParameterError
            for a value with another number of elements.
        """
        view = self.state(path)
        arr = np.asarray(value, dtype=float)
        if arr.size != view.size:
            raise ParameterError(f"state of '{path}' has shape {view.shape}, got a value of shape {arr.shape}",
                                 block=path)
        view[...] = arr.reshape(view.shape)

    def set_discrete_state(self, path: str, value: Any) -> None:
        """Set the discrete state of leaf ``path``.

        Parameters
        ----------
        path : str
            Path of a leaf block with a discrete state.
        value : array_like
            The new discrete state, of the declared shape (or as many elements).

        Raises
        ------
        UnknownNameError
            for an unknown path.
        """
        view = self.discrete_state(path)
        view[...] = np.asarray(value, dtype=float).reshape(view.shape)

    # -- helpers ---------------------------------------------------------------
    def _block_params(self, path: str) -> dict[str, np.ndarray]:
        return self.params.get(path, {})

    def _split_param(self, path: str) -> tuple[str, str]:
        block_path, _, name = path.rpartition(".")
        leaves = self.diagram.flat.leaves
        if block_path not in leaves:
            all_params = layout_of(self.diagram).param_paths()
            raise ParameterError(f"no parameter '{path}': no block '{block_path}'" + suggest(path, all_params),
                                 block=block_path or None, parameter=name)
        if name not in leaves[block_path].parameters:
            raise ParameterError(f"block '{block_path}' has no parameter '{name}'"
                                 + suggest(name, leaves[block_path].parameters)
                                 + f" (parameters: {sorted(leaves[block_path].parameters) or 'none'})",
                                 block=block_path, parameter=name)
        return block_path, name

    def _slot(self, path, slots, kind):
        if path not in slots:
            raise UnknownNameError(f"no block with a {kind} state at '{path}'" + suggest(path, slots)
                                   + f" (blocks with {kind} state: {sorted(slots) or 'none'})", block=path)
        return slots[path]

    def __repr__(self) -> str:
        return f"Context(t={self.t}, nx={self.x.size}, nz={self.z.size})"


def flat_params(diagram: Any, ctx: Context) -> np.ndarray:
    """The parameter values of ``ctx`` as the fused vector ``p`` (layout order, each row-major).

    Parameters
    ----------
    diagram : Diagram
        The diagram ``ctx`` belongs to.
    ctx : Context
        Its parameter values.

    Returns
    -------
    ndarray, shape (np,)
    """
    lay = layout_of(diagram)
    vals = [np.asarray(ctx.params[b][n], dtype=float).ravel() for b, specs in lay.param_specs.items() for n in specs]
    return np.concatenate(vals) if vals else np.zeros(0)


def flat_inputs(diagram: Any, ctx: Context) -> np.ndarray:
    """The constant top-level input values of ``ctx`` as the fused vector ``u`` (0 for an unset input).

    Parameters
    ----------
    diagram : Diagram
        The diagram ``ctx`` belongs to.
    ctx : Context
        Its input values.

    Returns
    -------
    ndarray, shape (nu,)
    """
    lay = layout_of(diagram)
    vals = []
    for name, shape in lay.input_shapes.items():
        n = int(np.prod(shape)) if shape else 1
        v = ctx.inputs.get(name)
        vals.append(np.zeros(n) if v is None or callable(v) else np.asarray(v, dtype=float).ravel())
    return np.concatenate(vals) if vals else np.zeros(0)
