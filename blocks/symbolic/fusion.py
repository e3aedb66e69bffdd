"""The symbolic path: a whole diagram as CasADi expressions.

:func:`fuse` evaluates every block function of a diagram once on CasADi SX
symbols (``ctx.xp`` is :data:`blocks.backend.CASADI`) and returns the closed
loop as one :class:`FusedSystem`: ``xdot = f(t, x, z, u, p)``, the outputs,
the discrete updates and the event guards. On top of it:

* :func:`blocks.symbolic.linearization.linearize`: the exact Jacobians as a ``control.StateSpace``;
* :func:`blocks.symbolic.lyapunov.lie_derivative`: ``dV/dt`` of a scalar function of the state
  along the fused dynamics, and its evaluation along a simulation result;
* :mod:`blocks.compiled.fused`: the RK4 loop over ``f`` compiled to C.

Flat vectors use numpy's row-major order for matrix-shaped states, ports and
parameters, so the numeric and symbolic paths agree element by element.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from ..backend import CASADI
from ..block import LocalContext
from ..context import Context, flat_inputs, flat_params, layout_of  # flat_*: re-exported
from ..errors import DeclarationError, SymbolicUnsupportedError, UnknownNameError, suggest
from ..flatten import plan_calls

import casadi as ca

__all__ = ["FusedSystem", "fuse", "to_symbolic", "flatten_symbolic", "flat_params",
           "flat_inputs"]


def to_symbolic(flat: Any, shape: tuple[int, ...]) -> Any:
    """View a flat (n, 1) column as the canonical symbolic value of ``shape``.

    ``()`` -> 1x1, ``(n,)`` -> n x 1 column, ``(r, c)`` -> r x c (row-major fill).
    """
    if len(shape) == 0:
        return flat[0]
    if len(shape) == 1:
        return flat
    if len(shape) == 2:
        r, c = shape
        return ca.reshape(flat, c, r).T
    raise DeclarationError(f"symbolic path supports shapes of rank <= 2, got {shape}")


def flatten_symbolic(value: Any, shape: tuple[int, ...], what: str) -> Any:
    """Inverse of :func:`to_symbolic`: a value of ``shape`` as a flat (n, 1) column (row-major)."""
    if not isinstance(value, (ca.SX, ca.MX, ca.DM)):
        value = ca.DM(np.asarray(value, dtype=float)) if np.ndim(value) <= 2 else None
        if value is None:
            raise DeclarationError(f"{what}: value of rank > 2 on the symbolic path")
    n = int(np.prod(shape)) if shape else 1
    if value.numel() != n:
        raise DeclarationError(f"{what}: expected {n} element(s) for shape {shape}, got {value.shape}")
    if len(shape) == 2 and value.shape == tuple(shape):
        return ca.reshape(value.T, n, 1)
    return ca.reshape(value, n, 1)


def _canonical(value: Any, shape: tuple[int, ...], what: str) -> Any:
    return to_symbolic(flatten_symbolic(value, shape, what), shape)


@dataclass
class FusedSystem:
    """A diagram as CasADi expressions and Functions.

    Attributes
    ----------
    t, x, z, u, p : casadi.SX
        Symbols: time (1x1), continuous state (nx x 1), discrete state
        (nz x 1), top-level inputs (nu x 1), parameters (np x 1).
    xdot : casadi.SX
        Time derivative of ``x`` (nx x 1).
    signals : dict of str to casadi.SX
        Every leaf output port (``"plant.y"``), flattened row-major.
    outputs : dict of str to casadi.SX
        The top-level exported outputs, flattened.
    updates : list of (period, offset, path, casadi.SX or None)
        Each update (at a discrete block's hits, or periodic): the full next discrete state;
        then one entry per discrete rate (expression None), whose hits compute and hold the
        outputs of that rate. The compiled step takes one flag per entry.
    guards : list of (path, EventSpec, casadi.SX)
    f, g, h : casadi.Function
        ``f(t, x, z, u, p) -> xdot``; ``g(...) -> exported outputs``;
        ``h(...) -> all signals`` (concatenated in :attr:`signal_slices` order).
    state_names, discrete_names, input_names, output_names, param_names : list of str
        One name per flat element (``"plant.x[1]"``).
    x0, z0, u0, p0 : ndarray
        Values from the context the system was fused with.
    """

    diagram: Any
    t: Any
    x: Any
    z: Any
    u: Any
    p: Any
    xdot: Any
    signals: dict[str, Any]
    outputs: dict[str, Any]
    updates: list[tuple[float, float, str, Any]]
    guards: list[tuple[str, Any, Any]]
    state_names: list[str]
    discrete_names: list[str]
    input_names: list[str]
    output_names: list[str]
    param_names: list[str]
    param_slices: dict[str, slice]
    signal_slices: dict[str, slice]
    x0: np.ndarray
    z0: np.ndarray
    u0: np.ndarray
    p0: np.ndarray
    f: Any = None
    g: Any = None
    h: Any = None
    rates: list = field(default_factory=list)
    tm: Any = None
    """With blocks of known switch times (:meth:`~blocks.Block.declare_switch_times`): the symbol of
    the time that decides their modes, ``ctx.t_mode`` (None without such blocks). Every expression
    above has it replaced by ``t``; :attr:`xdot_modes` keeps it."""
    xdot_modes: Any = None
    """``xdot`` with the modes decided at ``tm`` (a step's stages take ``tm`` = the step's start)."""
    hit: Any = None
    """With discrete rates: ``hit(t, x, z, u, p, flags) -> z`` after the discrete work of an instant
    (outputs in the sorted order, those of the flagged rates computed and held, then the flagged
    updates); flags as :attr:`updates`. None without discrete rates (the updates alone)."""

    @property
    def args(self) -> list[Any]:
        return [self.t, self.x, self.z, self.u, self.p]

    def signal(self, path: str) -> Any:
        """Flat expression of output port ``path``."""
        if path in self.signals:
            return self.signals[path]
        if path in self.outputs:
            return self.outputs[path]
        raise UnknownNameError(f"no output port '{path}'" + suggest(path, list(self.signals) + list(self.outputs)),
                               port=path)

    def state(self, path: str) -> Any:
        """Symbolic continuous state of leaf ``path`` (declared shape)."""
        lay = layout_of(self.diagram)
        if path not in lay.x_slots:
            raise UnknownNameError(f"no block with a continuous state at '{path}'" + suggest(path, lay.x_slots),
                                   block=path)
        s = lay.x_slots[path]
        return to_symbolic(self.x[s.start:s.stop], s.shape)

    def param(self, path: str) -> Any:
        """Symbolic parameter ``"leaf.name"`` (declared shape)."""
        if path not in self.param_slices:
            raise UnknownNameError(f"no parameter '{path}'" + suggest(path, self.param_slices), parameter=path)
        sl = self.param_slices[path]
        block, _, name = path.rpartition(".")
        shape = self.diagram.flat.leaves[block].parameters[name].shape
        return to_symbolic(self.p[sl], shape)

    def numeric(self, expr: Any) -> Any:
        """Substitute the fused context's numeric p and u into ``expr`` (leaves t, x, z symbolic)."""
        return ca.substitute([expr], [self.p, self.u], [ca.DM(self.p0), ca.DM(self.u0)])[0]


def _names(prefix: str, shape: tuple[int, ...]) -> list[str]:
    if len(shape) == 0:
        return [prefix]
    return [f"{prefix}[{','.join(map(str, i))}]" for i in np.ndindex(*shape)]


def fuse(diagram: Any, context: Context | None = None) -> FusedSystem:
    """Evaluate ``diagram`` symbolically (see :class:`FusedSystem`).

    Parameters
    ----------
    diagram : Diagram
        A diagram whose leaves are all symbolic-capable.
    context : Context, optional
        Source of ``x0, z0, p0`` (and ``u0`` for top-level inputs given as constants).

    Raises
    ------
    SymbolicUnsupportedError
        naming the first numeric-only block.
    """
    flat = diagram.flat
    for path, block in flat.leaves.items():
        if not getattr(block, "symbolic", True):
            raise SymbolicUnsupportedError(
                f"block '{path}' ({type(block).__name__}) is numeric-only and has no symbolic form; the fused, "
                f"linearization and export paths need every block symbolic (run it with fused=False, or replace "
                f"it by a symbolic block)", block=path)
        if block.stop_time is not None:
            raise SymbolicUnsupportedError(
                f"block '{path}' ({type(block).__name__}) declares a stop time (declare_stop_time), which the "
                f"fused, linearization and export paths do not carry; run it with fused=False, or end the run "
                f"with a terminal event instead", block=path)
    ctx = context if context is not None else diagram.create_context()
    # the symbols and expressions are built once per diagram; each call gets its own values
    fs = diagram.cached("fused", lambda: _fuse(diagram, ctx))
    return replace(fs, x0=ctx.x.copy(), z0=ctx.z.copy(), u0=flat_inputs(diagram, ctx),
                   p0=flat_params(diagram, ctx))


def _fuse(diagram: Any, ctx: Context) -> FusedSystem:
    flat = diagram.flat
    lay = layout_of(diagram)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", lay.nx)
    z = ca.SX.sym("z", lay.nz)
    in_shapes = lay.input_shapes
    nu = sum(int(np.prod(s)) if s else 1 for s in in_shapes.values())
    u = ca.SX.sym("u", nu)
    param_slices: dict[str, slice] = {}
    param_names: list[str] = []
    k = 0
    for bpath, specs in lay.param_specs.items():
        for name, spec in specs.items():
            n = int(np.prod(spec.shape)) if spec.shape else 1
            param_slices[f"{bpath}.{name}"] = slice(k, k + n)
            param_names += _names(f"{bpath}.{name}", spec.shape)
            k += n
    p = ca.SX.sym("p", k)

    ctxs: dict[str, LocalContext] = {}
    switching = [path for path, block in flat.leaves.items() if block.switch_times is not None]
    tm = ca.SX.sym("tm") if switching else None
    for path, block in flat.leaves.items():
        c = LocalContext(path, CASADI, t)
        if path in switching:
            c.tm = tm
        if path in lay.x_slots:
            s = lay.x_slots[path]
            c.x = to_symbolic(x[s.start:s.stop], s.shape)
        if path in lay.z_slots:
            s = lay.z_slots[path]
            c.z = to_symbolic(z[s.start:s.stop], s.shape)
        for name, spec in block.parameters.items():
            c.p[name] = to_symbolic(p[param_slices[f"{path}.{name}"]], spec.shape)
        for name, port in block.input_ports.items():
            if port.default is not None:
                c.u[name] = _canonical(port.default, port.shape, f"{path}.{name} default")
        ctxs[path] = c
    k = 0
    input_names: list[str] = []
    for name, shape in in_shapes.items():
        n = int(np.prod(shape)) if shape else 1
        val = to_symbolic(u[k:k + n], shape)
        input_names += _names(name, shape)
        k += n
        for (bp, bn), ext in flat.external.items():
            if ext == name:
                ctxs[bp].u[bn] = val

    consumers: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for dst, src in flat.sources.items():
        consumers.setdefault(src, []).append(dst)
    signals: dict[str, Any] = {}
    parts = []
    held = lay.held_slots
    for kind, path, name in plan_calls(flat, list(flat.order), list(lay.x_slots), all_blocks=True):
        block = flat.leaves[path]
        if flat.is_discrete(path):  # between hits a discrete block's outputs are its held values
            if kind == "output":
                s_ = held[(path, name)]
                signals[f"{path}.{name}"] = z[s_.start:s_.stop]
                for bp, bn in consumers.get((path, name), []):
                    ctxs[bp].u[bn] = to_symbolic(z[s_.start:s_.stop], s_.shape)
            continue
        if kind == "cache":
            try:
                ctxs[path].cache[name] = block.caches[name].calc(ctxs[path])
            except Exception as e:
                raise SymbolicUnsupportedError(f"cache '{name}' of block '{path}' failed on CasADi symbols: "
                                               f"{type(e).__name__}: {e}", block=path) from e
        elif kind == "output":
            port = block.output_ports[name]
            what = f"output '{name}' of block '{path}'"
            try:
                v = port.calc(ctxs[path])
            except SymbolicUnsupportedError:
                raise
            except Exception as e:  # a block that claims symbolic support but fails on SX
                raise SymbolicUnsupportedError(f"{what} failed on CasADi symbols: {type(e).__name__}: {e}",
                                               block=path, port=name) from e
            v = _canonical(v, port.shape, what)
            signals[f"{path}.{name}"] = flatten_symbolic(v, port.shape, what)
            for bp, bn in consumers.get((path, name), []):
                ctxs[bp].u[bn] = v
        else:
            s_ = lay.x_slots[path]
            try:
                d = block.derivatives(ctxs[path])
            except Exception as e:
                raise SymbolicUnsupportedError(f"derivatives() of block '{path}' failed on CasADi symbols: "
                                               f"{type(e).__name__}: {e}", block=path) from e
            parts.append(flatten_symbolic(d, s_.shape, f"derivatives of block '{path}'"))
    signals = {f"{r[0]}.{r[1]}": signals[f"{r[0]}.{r[1]}"] for r in flat.order}
    xdot = ca.vertcat(*parts) if parts else ca.SX(0, 1)
    hit_fn = None
    if flat.rates:
        updates, hit_fn = _hit_map(diagram, t, x, z, u, p, ctxs, consumers)
    else:
        updates = _updates(diagram, z, ctxs)
    guards = []
    for path, block in flat.leaves.items():
        for ev in block.events:
            guards.append((path, ev, ca.SX(ev.guard(ctxs[path]))))
    xdot_modes = None
    if tm is not None:  # everything but the stages' derivatives takes the modes of its own time
        xdot_modes = xdot
        xdot = ca.substitute(xdot, tm, t)
        signals = {k: ca.substitute(v, tm, t) for k, v in signals.items()}
        guards = [(path, ev, ca.substitute(g, tm, t)) for path, ev, g in guards]
        updates = [(per, off, path, None if new is None else ca.substitute(new, tm, t))
                   for per, off, path, new in updates]
    outputs = {name: signals[f"{r[0]}.{r[1]}"] for name, r in flat.outputs.items()}
    output_names = []
    for name, r in flat.outputs.items():
        output_names += _names(name, flat.leaves[r[0]].output_ports[r[1]].shape)
    state_names = []
    for path, s in lay.x_slots.items():
        state_names += _names(f"{path}.x", s.shape)
    discrete_names = []
    for path, s in lay.z_slots.items():
        discrete_names += _names(f"{path}.z", s.shape)
    sig_slices = {}
    k = 0
    for name, e in signals.items():
        sig_slices[name] = slice(k, k + e.numel())
        k += e.numel()
    for (path, port), s in lay.held_slots.items():
        discrete_names += _names(f"{path}.{port}.held", s.shape)
    fs = FusedSystem(diagram, t, x, z, u, p, xdot, signals, outputs, updates, guards, state_names,
                     discrete_names, input_names, output_names, param_names, param_slices, sig_slices,
                     ctx.x.copy(), ctx.z.copy(), flat_inputs(diagram, ctx), flat_params(diagram, ctx),
                     rates=list(flat.rates), hit=hit_fn, tm=tm, xdot_modes=xdot_modes)
    args = fs.args
    names = ["t", "x", "z", "u", "p"]
    fs.f = ca.Function("f", args, [xdot], names, ["xdot"])
    y = ca.vertcat(*outputs.values()) if outputs else ca.SX(0, 1)
    fs.g = ca.Function("g", args, [y], names, ["y"])
    allsig = ca.vertcat(*signals.values()) if signals else ca.SX(0, 1)
    fs.h = ca.Function("h", args, [allsig], names, ["signals"])
    return fs


def _update_list(flat: Any) -> list[tuple[str, float, float, Any]]:
    """(path, period, offset, update) of every update: at a discrete block's hits, then periodic."""
    out = []
    for path, block in flat.leaves.items():
        if block.hit_update is not None:
            st = flat.sample_times[path]
            out.append((path, st.period, st.offset, block.hit_update))
        for up in block.periodic_updates:
            out.append((path, up.period, up.offset, up.update))
    return out


def _full_z(z: Any, nz: int, s: Any, new: Any) -> Any:
    # element by element: slicing a 1x1 SX with z[:0] gives a 1x0 matrix and vertcat would grow
    pieces = [z[i] for i in range(nz)]
    pieces[s.start:s.stop] = [new[i] for i in range(s.stop - s.start)]
    return ca.vertcat(*pieces)


def _updates(diagram: Any, z: Any, ctxs: dict[str, LocalContext]) -> list[tuple[float, float, str, Any]]:
    """Each update as the full next discrete state, from the values of one evaluation (no discrete rates)."""
    lay = layout_of(diagram)
    updates = []
    for path, period, offset, update in _update_list(diagram.flat):
        s = lay.z_slots[path]
        new = flatten_symbolic(update(ctxs[path]), s.shape, f"update of block '{path}'")
        updates.append((period, offset, path, _full_z(z, lay.nz, s, new)))
    return updates


def _hit_map(diagram: Any, t: Any, x: Any, z: Any, u: Any, p: Any, ctxs: dict[str, LocalContext],
             consumers: dict) -> tuple[list[tuple[float, float, str, Any]], Any]:
    """The updates and the discrete work of an instant as one Function of flags (one per update and rate).

    A second evaluation of every output in the sorted order, on contexts of their own: continuous
    outputs as always, a discrete output ``if_else(flag of its rate, calc(ctx), held)``; the updates
    then read the values of this pass, and the held slots take the outputs computed in it.
    """
    flat = diagram.flat
    lay = layout_of(diagram)
    ups = _update_list(flat)
    rate_index = {st: len(ups) + k for k, st in enumerate(flat.rates)}
    flags = ca.SX.sym("flags", len(ups) + len(flat.rates))
    hc: dict[str, LocalContext] = {}
    for path, c in ctxs.items():
        h = LocalContext(path, CASADI, t, c.x, c.z, dict(c.u), c.p)
        hc[path] = h
    pieces = [z[i] for i in range(lay.nz)]
    for kind, path, name in plan_calls(flat, list(flat.order), [], all_blocks=True):
        block = flat.leaves[path]
        if kind == "cache":
            hc[path].cache[name] = block.caches[name].calc(hc[path])
            continue
        port = block.output_ports[name]
        what = f"output '{name}' of block '{path}'"
        try:
            v = flatten_symbolic(port.calc(hc[path]), port.shape, what)
        except (SymbolicUnsupportedError, DeclarationError):
            raise
        except Exception as e:
            raise SymbolicUnsupportedError(f"{what} failed on CasADi symbols: {type(e).__name__}: {e}",
                                           block=path, port=name) from e
        if flat.is_discrete(path):
            s = lay.held_slots[(path, name)]
            v = ca.if_else(flags[rate_index[flat.sample_times[path]]] > 0.5, v, z[s.start:s.stop])
            pieces[s.start:s.stop] = [v[i] for i in range(s.stop - s.start)]
        for bp, bn in consumers.get((path, name), []):
            hc[bp].u[bn] = to_symbolic(v, port.shape)
    updates = []
    for k, (path, period, offset, update) in enumerate(ups):
        s = lay.z_slots[path]
        new = flatten_symbolic(update(hc[path]), s.shape, f"update of block '{path}'")
        updates.append((period, offset, path, _full_z(z, lay.nz, s, new)))
        for i in range(s.start, s.stop):
            pieces[i] = ca.if_else(flags[k] > 0.5, new[i - s.start], pieces[i])
    for st in flat.rates:
        first = next(path for path in flat.leaves if flat.sample_times[path] == st)
        updates.append((st.period, st.offset, first, None))
    hit = ca.Function("hit", [t, x, z, u, p, flags], [ca.vertcat(*pieces) if pieces else ca.SX(0, 1)],
                      ["t", "x", "z", "u", "p", "flags"], ["z_next"])
    return updates, hit
