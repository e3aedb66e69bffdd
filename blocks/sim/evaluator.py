"""Numeric evaluation of a flattened diagram, planned once and generated as straight-line code.

At construction the evaluator fixes everything that does not change during a
run: the buffers (state being evaluated, discrete state), one
:class:`~blocks.block.LocalContext` per leaf whose ``x`` and ``z`` are views
into those buffers, the order of the output calls, and where each output
value goes (the input dicts of its consumers). It then writes that plan as
Python source without loops or lookups and compiles it, so a right-hand-side
evaluation is one call per output port and per derivative, and nothing else.

Outputs of discrete blocks are not part of those evaluations: they are computed
by :meth:`Evaluator.eval_hit` at their blocks' hits, in the one sorted order of
every output, and held (in the consumers' input dicts and in ``Z``'s held slots)
until the next hit.
"""

from __future__ import annotations

import itertools
import linecache
import weakref
from typing import Any, Callable

import numpy as np

from ..backend import NUMPY
from ..block import LocalContext
from ..specs import PeriodicUpdateSpec
from ..context import Context, layout_of
from ..errors import BlockRuntimeError, BlocksError, ShapeMismatchError, UnconnectedInputError, plain
from ..flatten import plan_calls
from .guards import check_value

_SERIAL = itertools.count(1)  # tells the generated functions of different evaluators apart in linecache

__all__ = ["Evaluator"]


def _param_value(v: np.ndarray) -> Any:
    return float(v) if v.ndim == 0 else v


class Evaluator:
    """Evaluate outputs, derivatives, guards and updates of a diagram for one parameter set.

    Parameters
    ----------
    diagram : Diagram
    context : Context
        Supplies parameter values and diagram inputs (copied; later changes to
        the context do not affect the evaluator).
    inputs : dict of str to array_like or callable, optional
        Values of top-level diagram inputs: constants or functions of time.

    Attributes
    ----------
    E : ndarray, shape (nx,)
        The continuous state being evaluated (blocks see views into it).
    Z : ndarray, shape (nz,)
        The discrete state (blocks see views into it).
    V : list
        The latest value of every output port, indexed as :attr:`port_index`.
    """

    def __init__(self, diagram: Any, context: Context, inputs: dict[str, Any] | None = None,
                 record: set[tuple[str, str]] | None = None) -> None:
        self.diagram = diagram
        flat = diagram.flat
        lay = layout_of(diagram)
        self.layout = lay
        self.E = np.zeros(lay.nx)
        self.Z = np.array(context.z, dtype=float, copy=True)
        self.ctxs: dict[str, LocalContext] = {}
        for path, block in flat.leaves.items():
            c = LocalContext(path, NUMPY)
            if path in lay.x_slots:
                s = lay.x_slots[path]
                c.x = self.E[s.start:s.stop].reshape(s.shape)
            if path in lay.z_slots:
                s = lay.z_slots[path]
                c.z = self.Z[s.start:s.stop].reshape(s.shape)
            c.p = {n: _param_value(v) for n, v in context.params.get(path, {}).items()}
            for name, port in block.input_ports.items():
                if port.default is not None:
                    c.u[name] = _param_value(port.default)
            self.ctxs[path] = c
        self.port_index = {ref: i for i, ref in enumerate(flat.order)}
        self.V: list[Any] = [None] * len(flat.order)
        self.shapes = [flat.leaves[p].output_ports[n].shape for p, n in flat.order]

        # top-level inputs: constants go into the dicts once, functions of time are called per evaluation
        given = dict(context.inputs)
        given.update(inputs or {})
        for name in diagram.input_ports:
            if name not in given:
                raise UnconnectedInputError(
                    f"diagram input '{name}' has no value: pass inputs={{'{name}': value or function of t}}",
                    port=name)
            value = given[name]
            if not callable(value):
                shape = lay.input_shapes[name]
                why = check_value(value, shape, f"inputs['{name}']",
                                  f"diagram input '{name}' has shape {tuple(shape)}: give a value of that shape or a "
                                  f"function of t returning one", flat_ok=True)
                if why is not None:
                    raise ShapeMismatchError(why.replace("returned", "is"), port=name)
                arr = np.asarray(value, dtype=float).reshape(shape)
                for (p, n), ext in flat.external.items():
                    if ext == name:
                        self.ctxs[p].u[n] = _param_value(arr)

        # which outputs are needed for derivatives (the rest are computed only when recording)
        needed: set[tuple[str, str]] = set()
        stack = []
        for path, block in flat.leaves.items():
            if path in lay.x_slots:
                for name in block.input_ports:
                    src = flat.sources.get((path, name))
                    if src is not None:
                        stack.append(src)
        discrete = {ref for ref in flat.order if flat.is_discrete(ref[0])}
        self.discrete_outputs = discrete
        while stack:
            ref = stack.pop()
            if ref in needed or ref in discrete:  # a held output needs nothing between hits
                continue
            needed.add(ref)
            block = flat.leaves[ref[0]]
            # an output's calc may read any input of its block (feedthrough bounds only the same-instant
            # dependency), so every wired input of that block is needed too
            for name in block.input_ports:
                src = flat.sources.get((ref[0], name))
                if src is not None:
                    stack.append(src)
        self.needed = needed
        # a full evaluation (recording, guards, updates) adds what is recorded and what events and
        # updates read; outputs nobody reads are never computed
        if record is None:
            self.observed = set(flat.order) - discrete
        else:
            seeds = list(record)
            for path, block in flat.leaves.items():
                if block.events or block.periodic_updates:
                    seeds += [flat.sources[(path, n)] for n in block.input_ports if (path, n) in flat.sources]
            observed = set(needed)
            while seeds:
                ref = seeds.pop()
                if ref in observed or ref in discrete:
                    continue
                observed.add(ref)
                for name in flat.leaves[ref[0]].input_ports:
                    src = flat.sources.get((ref[0], name))
                    if src is not None:
                        seeds.append(src)
            self.observed = observed

        self._ext_inputs = []
        for name in diagram.input_ports:
            value = given[name]
            if callable(value):
                targets = [(p, n) for (p, n), ext in flat.external.items() if ext == name]
                self._ext_inputs.append((value, targets, lay.input_shapes[name]))

        # held outputs of discrete blocks: where each lives in Z, which rate computes it
        self.rates = list(flat.rates)
        self.held = [(flat.order.index(ref), ref, slot) for ref, slot in lay.held_slots.items()]
        self.H = [False] * len(self.rates)  # which rates hit at the instant eval_hit evaluates
        # blocks that can end the run (declare_stop_time), and a flag each: a last hit at its stop time
        self.stop_list = [(path, block.stop_time) for path, block in flat.leaves.items()
                          if block.stop_time is not None]
        self.S = [False] * len(self.stop_list)

        self._owners: dict[tuple[str, int], tuple[str, str]] = {}
        self._filenames: dict[str, str] = {}  # file name of each generated function -> its mode
        self.eval_all = self._generate("all")
        self.eval_deriv = self._generate("deriv")
        self._eval_hit = self._generate("hit") if self.rates else None
        self.load_held()

        # guards and updates (updates at a discrete block's hits, then the periodic ones)
        self.event_list: list[tuple[str, Any]] = []
        for path, block in flat.leaves.items():
            for ev in block.events:
                self.event_list.append((path, ev))
        self.update_list: list[tuple[str, Any]] = []
        for path, block in flat.leaves.items():
            if block.hit_update is not None:
                st = flat.sample_times[path]
                self.update_list.append((path, PeriodicUpdateSpec(st.period, st.offset, block.hit_update)))
            for up in block.periodic_updates:
                self.update_list.append((path, up))
        # every update is a discrete block's hit update, so an instant with an update due is a hit of its rate,
        # whose evaluation (eval_hit) computes every output: nothing needs evaluating before it
        self.hits_cover_updates = not any(block.periodic_updates for block in flat.leaves.values())
        self.G = np.zeros(len(self.event_list))
        # blocks with known switch times (declare_switch_times): the drivers land on them, and set the
        # time that decides these blocks' modes for each step
        self.switch_list = [(block.switch_times, self.ctxs[path]) for path, block in flat.leaves.items()
                            if block.switch_times is not None]
        self._checked_updates: set[int] = set()
        # per update, made once: its function, its block's context, its slot and a view of it in Z
        self._update_calls = []
        for path, up in self.update_list:
            s = lay.z_slots.get(path)
            self._update_calls.append((up.update, self.ctxs[path], s,
                                       None if s is None else self.Z[s.start:s.stop]))

    def load_held(self) -> None:
        """Give every consumer of a discrete output the value held in ``Z`` (at the start of a run)."""
        flat = self.diagram.flat
        for i, ref, slot in self.held:
            v = self._held_value(slot)
            self.V[i] = v
            for dst, src in flat.sources.items():
                if src == ref:
                    self.ctxs[dst[0]].u[dst[1]] = v

    def _held_value(self, slot) -> Any:
        if slot.shape == ():
            return float(self.Z[slot.start])
        return self.Z[slot.start:slot.stop].reshape(slot.shape).copy()

    def next_switch(self, after: float) -> float:
        """The first known switch time of any block strictly after ``after`` [s] (``inf``: none)."""
        best = np.inf
        for fn, c in self.switch_list:
            t_save = c.t
            c.t = after
            try:
                s = float(fn(c))
            finally:
                c.t = t_save
            if after < s < best:
                best = s
        return best

    def set_mode_time(self, tm: float | None) -> None:
        """The time that decides the modes of the blocks with known switch times (None: each evaluation's ``t``)."""
        for _, c in self.switch_list:
            c.tm = tm

    def eval_hit(self, t: float, rates: list[bool]) -> None:
        """Every output at an instant where the discrete ``rates`` (flags, as :attr:`rates`) hit.

        In the one sorted order, continuous outputs are computed and each discrete output of a
        hitting rate is computed from its block's state and this hit's inputs, then held (written
        to its slot in ``Z``); discrete outputs of other rates keep their held value. Call
        :meth:`eval_all` afterwards for the derivatives.
        """
        self.H[:] = rates
        self._eval_hit(t, None)

    def eval_final(self, t: float, rates: list[bool], stopper: int) -> None:
        """The outputs of the instant at which block ``stop_list[stopper]`` ends the run.

        As :meth:`eval_hit` for the ``rates`` that hit at ``t``, and the stopping block's
        discrete outputs computed there too (its last hit, without its update)."""
        if self._eval_hit is None:
            return
        self.S[stopper] = True
        try:
            self.eval_hit(t, rates)
        finally:
            self.S[stopper] = False

    def stop_times(self) -> list[float]:
        """Every block's declared stop time at the present state [s] (``inf``: not asked)."""
        return [float(spec.stop_time(self.ctxs[path])) for path, spec in self.stop_list]

    # ------------------------------------------------------------------ code generation
    def _generate(self, mode: str) -> Callable[[float, np.ndarray], None]:
        """Straight-line code of one evaluation: ``"all"`` (recorded outputs, guards, updates and
        derivatives), ``"deriv"`` (what the derivatives need) or ``"hit"`` (every output, discrete ones
        of the hitting rates computed and held)."""
        flat = self.diagram.flat
        lay = self.layout
        all_outputs = mode != "deriv"
        hit = mode == "hit"
        env: dict[str, Any] = {"V": self.V, "Z": self.Z, "H": self.H, "S": self.S}
        stopper = {path: j for j, (path, _) in enumerate(self.stop_list)}
        rate_of = {st: k for k, st in enumerate(self.rates)}
        held = {ref: slot for ref, slot in lay.held_slots.items()}
        lines = ["def _eval(t, D):"]
        names = {}
        for i, path in enumerate(flat.leaves):
            cname = f"c{i}"
            names[path] = cname
            env[cname] = self.ctxs[path]
            lines.append(f"    {cname}.t = t")
        for k, (fn, targets, shape) in enumerate(self._ext_inputs):
            env[f"ext{k}"] = fn
            env[f"ext_shape{k}"] = shape
            lines.append(f"    e = _asarray(ext{k}(t), dtype=float).reshape(ext_shape{k})")
            if shape == ():
                lines.append("    e = float(e)")
            for p, n in targets:
                env[f"u_{names[p]}"] = self.ctxs[p].u
                lines.append(f"    u_{names[p]}[{n!r}] = e")
        env["_asarray"] = np.asarray
        consumers: dict[tuple[str, str], list[tuple[str, str]]] = {}
        for dst, src in flat.sources.items():
            consumers.setdefault(src, []).append(dst)
        if hit:
            outs, derivs = list(flat.order), []
        else:
            outs = [r for r in flat.order if (r in self.observed if all_outputs else r in self.needed)]
            derivs = list(lay.x_slots)
        for kind, path, name in plan_calls(flat, outs, derivs, all_blocks=all_outputs):
            block = flat.leaves[path]
            cname = names[path]
            ind = "    "
            if flat.is_discrete(path):
                if not hit:
                    continue  # a discrete block computes (and caches) nothing between its hits
                hit_flag = f"H[{rate_of[flat.sample_times[path]]}]"
                if path in stopper:
                    hit_flag += f" or S[{stopper[path]}]"
                lines.append(f"    if {hit_flag}:")
                ind = "        "
            if kind == "cache":
                fname = f"k_{cname}_{name}"
                env[fname] = block.caches[name].calc
                env[f"cache_{cname}"] = self.ctxs[path].cache
                self._owners[(mode, len(lines) + 1)] = (path, f"cache '{name}'")
                lines.append(f"{ind}cache_{cname}[{name!r}] = {fname}({cname})")
            elif kind == "output":
                ref = (path, name)
                i = self.port_index[ref]
                fname = f"f{i}"
                env[fname] = block.output_ports[name].calc
                self._owners[(mode, len(lines) + 1)] = (path, f"output '{name}'")
                lines.append(f"{ind}v = {fname}({cname})")
                if ref in held:  # held in Z; consumers get the held copy (immune to a view changing later)
                    s_ = held[ref]
                    if s_.shape == ():
                        lines.append(f"{ind}Z[{s_.start}] = v")
                        lines.append(f"{ind}v = float(Z[{s_.start}])")
                    else:
                        # a view of the slot in the port's shape, made once (Z is never reallocated)
                        env[f"hz{i}"] = self.Z[s_.start:s_.stop].reshape(s_.shape)
                        lines.append(f"{ind}hz{i}[...] = v")
                        lines.append(f"{ind}v = hz{i}.copy()")
                if all_outputs:  # only full evaluations are recorded or read by guards
                    lines.append(f"{ind}V[{i}] = v")
                for p, n in consumers.get(ref, []):
                    env[f"u_{names[p]}"] = self.ctxs[p].u
                    lines.append(f"{ind}u_{names[p]}[{n!r}] = v")
            else:
                slot = lay.x_slots[path]
                dname = f"d_{cname}"
                env[dname] = block.derivatives
                self._owners[(mode, len(lines) + 1)] = (path, "derivatives()")
                if len(slot.shape) <= 1:
                    lines.append(f"    D[{slot.start}:{slot.stop}] = {dname}({cname})")
                else:
                    lines.append(f"    D[{slot.start}:{slot.stop}] = _ravel({dname}({cname}))")
        env["_ravel"] = np.ravel
        if len(lines) == 1:
            lines.append("    pass")
        # the names are the globals of the generated function, not closure cells of a factory: CPython copies
        # every free variable into the frame at each call, and a frame of thousands of cells (a diagram of
        # hundreds of blocks) crosses the interpreter's 16 kB data-stack chunks, so that, depending on the
        # depth it is called at, every block call from it maps and unmaps a fresh chunk (5-25 x slower).
        # A specialised global load costs about what a cell load does, and the frame stays small.
        body = "\n".join(lines) + "\n"
        # a file name of its own, its source in linecache: a traceback, pdb or a debugger shows the generated
        # line ("f3(c2)") with the block calls around it; the entry goes when the function does
        filename = f"<blocks evaluator {mode} of diagram '{self.diagram.name}' #{next(_SERIAL)}>"
        self._filenames[filename] = mode
        code = compile(body, filename, "exec")
        scope: dict[str, Any] = dict(env)
        scope["__builtins__"] = __builtins__
        exec(code, scope)
        fn = scope["_eval"]
        fn.__source__ = body  # kept for debugging and for the docs
        linecache.cache[filename] = (len(body), None, body.splitlines(True), filename)
        weakref.finalize(fn, linecache.cache.pop, filename, None)
        return fn

    # ------------------------------------------------------------------ guards, updates, resets
    def eval_guards(self) -> np.ndarray:
        """Evaluate every event guard at the current buffers (call after :meth:`eval_all`)."""
        G = self.G
        for k, (path, ev) in enumerate(self.event_list):
            G[k] = float(ev.guard(self.ctxs[path]))
        return G

    def due_updates(self, t: float, tol: float) -> list[int]:
        """Indices of periodic updates with a sample hit at ``t``."""
        due = []
        for k, (_, up) in enumerate(self.update_list):
            m = round((t - up.offset) / up.period)
            if m >= 0 and abs(up.offset + m * up.period - t) <= tol:
                due.append(k)
        return due

    def apply_updates(self, indices: list[int]) -> bool:
        """Compute every due update from the present values, then write them all.

        Called after the outputs of the instant (:meth:`eval_hit`), so each update sees the inputs
        of this hit and the state from before any update (Simulink's Update phase).

        Returns True if the discrete state changed (outputs must then be recomputed).
        """
        calls = self._update_calls
        new = []
        for k in indices:
            try:
                new.append((k, calls[k][0](calls[k][1])))
            except BlocksError:  # a block's own typed error says what it means
                raise
            except Exception as e:  # noqa: BLE001 - reported with the block's name
                raise self._update_error(k, f"raised {type(e).__name__}: {e}") from e
        changed = False
        checked = self._checked_updates
        for k, value in new:
            _, _, s, old = calls[k]
            if k not in checked or s is None:  # the first hit of each update is checked in full
                self._check_update(k, s, value)
            try:
                value = np.asarray(value, dtype=float).ravel()
                # equal bytes are equal values (NaN included); unequal bytes of equal values (-0.0) only
                # cost a re-evaluation. Much cheaper than np.array_equal on the small states of a step.
                if not changed and (value.shape != old.shape or value.tobytes() != old.tobytes()):
                    changed = True
                old[...] = value
            except (TypeError, ValueError) as e:
                self._check_update(k, s, value)
                raise self._update_error(k, f"returned a value that does not fit: {e}") from e
        return changed

    def _update_error(self, k: int, why: str) -> BlockRuntimeError:
        path, up = self.update_list[k]
        t = self.ctxs[path].t
        return BlockRuntimeError(f"block '{path}' failed at t = {t:.9g} s: its periodic update (period {up.period:g} s) "
                                 f"{why}", time=t, block=path)

    def _check_update(self, k: int, s: Any, value: Any) -> None:
        path, _ = self.update_list[k]
        if s is None:
            raise self._update_error(k, "ran, but the block has no discrete state: declare_discrete_state(shape) "
                                        "first; the update returns the new discrete state")
        why = check_value(value, s.shape, "returned",
                          f"an update returns the new discrete state, shape {tuple(s.shape)} "
                          f"(declare_discrete_state)", flat_ok=True)
        if why is not None:
            raise self._update_error(k, why.replace("returned returned", "returned"))
        self._checked_updates.add(k)

    def apply_reset(self, k: int) -> None:
        """Apply the reset map of event ``k`` to the buffers."""
        path, ev = self.event_list[k]
        if ev.reset is None:
            return
        t = self.ctxs[path].t

        def fail(why: str) -> BlockRuntimeError:
            return BlockRuntimeError(f"block '{path}' failed at t = {t:.9g} s: the reset of event '{ev.name}' {why}",
                                     time=t, block=path)
        try:
            out = ev.reset(self.ctxs[path])
        except BlocksError:
            raise
        except Exception as e:  # noqa: BLE001 - reported with the block's name
            raise fail(f"raised {type(e).__name__}: {e}") from e
        if not isinstance(out, (tuple, list)) or len(out) != 2:
            raise fail(f"returned {type(out).__name__} {plain(out)}; a reset returns the pair (x_new, z_new), "
                       f"None for a part it keeps: return (x_new, None)")
        x_new, z_new = out
        lay = self.layout
        for value, slots, buf, what, decl in ((x_new, lay.x_slots, self.E, "continuous", "declare_state"),
                                              (z_new, lay.z_slots, self.Z, "discrete", "declare_discrete_state")):
            if value is None:
                continue
            s = slots.get(path)
            if s is None:
                raise fail(f"returned a new {what} state, but the block has no {what} state: return None "
                           f"in its place")
            why = check_value(value, s.shape, f"returned a {what} state that",
                              f"return the new {what} state with the shape of {decl}", flat_ok=True)
            if why is not None:
                raise fail(why.replace("that returned", "of"))
            buf[s.start:s.stop] = np.asarray(value, dtype=float).ravel()

    def start(self, context: Context) -> None:
        for path, block in self.diagram.flat.leaves.items():
            block.start(context.params.get(path, {}), context.t)

    def stop(self) -> None:
        for block in self.diagram.flat.leaves.values():
            try:
                block.stop()
            except Exception:  # a failing cleanup must not hide the run's own error
                pass

    # ------------------------------------------------------------------ diagnostics
    def locate_exception(self, exc: BaseException) -> tuple[str, str, float] | None:
        """(block path, what, time) of the generated call an exception came through, if any."""
        tb = exc.__traceback__
        found = None
        while tb is not None:
            code = tb.tb_frame.f_code
            if code.co_filename in self._filenames:
                mode, line = self._filenames[code.co_filename], tb.tb_lineno  # line k + 1: lines[k]
                # a line that stores the value of a call (into a held slot, a consumer's input) is the call's
                owned = [k for k in self._owners if k[0] == mode and k[1] <= line]
                key = max(owned, key=lambda k: k[1]) if owned else None
                if key is not None:
                    path, what = self._owners[key]
                    found = (path, what, float(tb.tb_frame.f_locals.get("t", float("nan"))))
            tb = tb.tb_next
        return found

    def diagnose(self, t: float, exc: BaseException | None = None) -> tuple[str | None, str]:
        """Find which block produced an exception or a non-finite value at the present buffers.

        Re-evaluates the plan one call at a time (slow; used only after a failure).
        Sets ``diagnosis_kind`` to ``"kind"`` when a function returned something of the wrong
        shape or type (not merely a non-finite number).
        """
        self.diagnosis_kind = "value"
        flat = self.diagram.flat
        consumers: dict[tuple[str, str], list[tuple[str, str]]] = {}
        for dst, src in flat.sources.items():
            consumers.setdefault(src, []).append(dst)
        for c in self.ctxs.values():
            c.t = t
        for fn, targets, shape in self._ext_inputs:
            try:
                e = np.asarray(fn(t), dtype=float).reshape(shape)
            except Exception as err:  # noqa: BLE001
                name = next((x for r, x in flat.external.items() if r == targets[0]), "?")
                return None, f"the function given as inputs['{name}'] failed ({type(err).__name__}: {err})"
            for p, n in targets:
                self.ctxs[p].u[n] = float(e) if shape == () else e
        for kind, path, name in plan_calls(flat, list(flat.order), [], all_blocks=True):
            if kind == "cache":
                try:
                    self.ctxs[path].cache[name] = flat.leaves[path].caches[name].calc(self.ctxs[path])
                except Exception as e:  # noqa: BLE001
                    return path, f"cache '{name}' raised {type(e).__name__}: {e}"
                continue
            ref = (path, name)
            block = flat.leaves[ref[0]]
            try:
                v = block.output_ports[ref[1]].calc(self.ctxs[ref[0]])
            except KeyError as e:
                if e.args and e.args[0] in block.input_ports:
                    return ref[0], (f"output '{ref[1]}' reads input '{e.args[0]}' before it is available: it "
                                    f"does not declare feedthrough from it; declare "
                                    f"feedthrough=(..., '{e.args[0]}') or do not read the input there")
                return ref[0], f"output '{ref[1]}' raised KeyError: {e}"
            except Exception as e:  # noqa: BLE001 - reported with the block's name
                return ref[0], f"output '{ref[1]}' raised {type(e).__name__}: {e}"
            shape = block.output_ports[ref[1]].shape
            why = check_value(v, shape, f"output '{ref[1]}'",
                              f"return a real array of shape {tuple(shape)} (as declared by declare_output)")
            if why is not None:
                self.diagnosis_kind = "kind"
                return ref[0], why
            if not np.all(np.isfinite(np.asarray(v, dtype=float))):
                return ref[0], f"output '{ref[1]}' is not finite ({np.asarray(v).tolist()})"
            for p, n in consumers.get(ref, []):
                self.ctxs[p].u[n] = v
        for path in self.layout.x_slots:
            block = flat.leaves[path]
            c = self.ctxs[path]
            if not np.all(np.isfinite(c.x)):
                return path, f"continuous state is not finite ({np.asarray(c.x).tolist()})"
            try:
                d = block.derivatives(c)
            except Exception as e:  # noqa: BLE001
                return path, f"derivatives() raised {type(e).__name__}: {e}"
            shape = tuple(self.layout.x_slots[path].shape)
            why = check_value(d, shape, "derivatives()", f"return dx/dt as a real array of the state's shape {shape}",
                              flat_ok=True)
            if why is not None:
                self.diagnosis_kind = "kind"
                return path, why
            if not np.all(np.isfinite(np.asarray(d, dtype=float))):
                return path, f"derivative is not finite ({np.asarray(d).tolist()})"
        if exc is not None:
            return None, f"{type(exc).__name__}: {exc}"
        return None, "a value became non-finite"
