"""The co-simulation master: :func:`cosimulate` steps the FMU blocks of a diagram and its native blocks."""

from __future__ import annotations

import math
import time as _time
from typing import Any, Mapping, Sequence

import numpy as np

from blocks import Result
from blocks.errors import ArgumentTypeError, UnknownKeywordError, suggest

from .control import StepControl
from .coupling import Coupling, couple, feedthrough_cycle
from .errors import CosimError, CosimLoopError, CosimStepError
from .history import History

__all__ = ["cosimulate", "ORDERS", "LOOP_POLICIES"]

ORDERS = ("jacobi", "gauss_seidel")
LOOP_POLICIES = ("iterate", "error")


def cosimulate(diagram: Any, t_final: float, *, cosim_order: str | Sequence[str] = "jacobi",
               extrapolation: str | Mapping[str, str] = "constant", step_control: StepControl | None = None,
               algebraic_loops: str = "iterate", loop_tol: float = 1e-10, loop_max_iter: int = 50,
               params: Mapping[str, Any] | None = None, inputs: Mapping[str, Any] | None = None,
               native_solver: Mapping[str, Any] | None = None, **unknown: Any) -> Result:
    """Co-simulate a diagram of co-simulation FMU blocks (and native blocks) wired directly.

    A master in the style of libcosim, OMSimulator and FMPy's SSP runner. Every co-simulation
    FMU block at the top level of ``diagram`` is stepped with its own communication step
    (``FMUBlock(..., step=h)``; the steps must be integer multiples of the smallest one, the
    macro step); all other blocks form one native unit, integrated by :func:`blocks.simulate`
    from one macro point to the next. At each communication point the master reads the outputs,
    and for outputs with direct feedthrough (``ModelStructure`` dependencies of an FMU, the
    port graph of the native blocks) sets the inputs of that instant and reads them again, in
    data-flow order; loops of such outputs are iterated to a fixed point (or refused).

    Parameters
    ----------
    diagram : blocks.Diagram
        A built diagram whose top-level children include co-simulation FMU blocks.
    t_final : float
        End time [s]; without step control a multiple of every communication step.
    cosim_order : {"jacobi", "gauss_seidel"} or sequence of str
        ``"jacobi"``: every unit due at ``t`` steps with inputs extrapolated from values up to
        ``t`` (the order of :func:`blocks.simulate` with FMU blocks). ``"gauss_seidel"``: the
        units step one after the other in the diagram's order (the native blocks together, at
        the place of the first one), each reading what the units before it reached at
        ``t + h``. A sequence of FMU block names is Gauss-Seidel in that order (the native unit
        last).
    extrapolation : {"constant", "linear"} or dict of str to str
        How a unit's input from another unit is extrapolated over a step, for every connection
        or per connection keyed by the destination input (``{"mass1.F": "linear"}``; others
        ``"constant"``). An FMU holds one value per step: the extrapolation at the start
        (``constant``) or the middle (``linear``) of the step; native blocks read the line itself.
    step_control : StepControl, optional
        Adaptive communication step with rollback (all units step together); needs FMUs that
        can get and set their state. Default: fixed steps.
    algebraic_loops : {"iterate", "error"}
        A loop of direct-feedthrough outputs across units: fixed-point iteration at each
        communication point, every FMU of the loop restored to its state at that point before
        each sweep; or :class:`~fmu.master.errors.CosimLoopError` naming the loop.
    loop_tol : float
        Convergence of the loop iteration: the largest change of a loop output per sweep,
        relative to ``1 + |y|``.
    loop_max_iter : int
        Sweeps before the iteration gives up with :class:`~fmu.master.errors.CosimLoopError`.
    params : dict, optional
        Parameter overrides ``{"mass1.m1_A": ...}`` (paths as in :meth:`blocks.Context.set_parameter`).
    inputs : dict, optional
        Values of the diagram's top-level inputs: constants or functions of time.
    native_solver : dict, optional
        Keywords of :func:`blocks.simulate` for the native unit (default ``{"solver": "rk4",
        "dt": macro step / 10}``).
    **unknown
        Rejected with the closest keyword.

    Returns
    -------
    blocks.Result
        Every FMU output and native output port at every communication point (``res.t``), the
        top-level outputs, ``res.stats`` (``steps``, ``rejected``, ``do_steps`` per unit,
        ``loop_sweeps``, ``wall_time``) and ``res.solver`` (the master's settings). ``status``
        is ``"terminated"`` when an FMU ended the simulation itself.

    Raises
    ------
    CosimError
        A diagram or setting the master cannot run (no FMU block, a model-exchange FMU block,
        steps that are not multiples, an unknown extrapolation key).
    CosimLoopError
        An algebraic loop with ``algebraic_loops="error"``, or one that did not converge.
    CosimStepError
        Step control could not meet the tolerance above ``h_min``.
    """
    if unknown:
        known = ["cosim_order", "extrapolation", "step_control", "algebraic_loops", "loop_tol", "loop_max_iter",
                 "params", "inputs", "native_solver"]
        key = next(iter(unknown))
        hint = " Did you mean 'cosim_order'?" if "order" in key or key in ("master", "algorithm") else suggest(key, known)
        raise UnknownKeywordError(f"cosimulate() has no keyword '{key}'{hint} (keywords: {', '.join(known)})",
                                  keyword=key)
    master = _Master(diagram, float(t_final), cosim_order, extrapolation, step_control, algebraic_loops,
                     float(loop_tol), int(loop_max_iter), params or {}, inputs or {}, native_solver)
    return master.run()


class _Master:
    def __init__(self, diagram: Any, t_final: float, order: Any, extrapolation: Any, control: StepControl | None,
                 loops: str, loop_tol: float, loop_max_iter: int, params: Mapping[str, Any],
                 inputs: Mapping[str, Any], native_solver: Mapping[str, Any] | None) -> None:
        if not hasattr(diagram, "children") or not hasattr(diagram, "connections"):
            raise ArgumentTypeError(f"cosimulate() needs a built blocks.Diagram, got {type(diagram).__name__}"
                                    + (" (call build())" if hasattr(diagram, "build") else ""))
        if not (math.isfinite(t_final) and t_final > 0):
            raise CosimError(f"cosimulate(): t_final must be a finite time > 0, got {t_final!r}", parameter="t_final")
        if loops not in LOOP_POLICIES:
            raise CosimError(f"algebraic_loops must be one of {LOOP_POLICIES}, got {loops!r}", parameter="algebraic_loops")
        if control is not None and not isinstance(control, StepControl):
            raise ArgumentTypeError(f"step_control must be a fmu.StepControl, got {type(control).__name__}")
        self.diagram = diagram
        self.t_final = t_final
        self.control = control
        self.loops = loops
        self.loop_tol = loop_tol
        self.loop_max_iter = loop_max_iter
        steps = [c.step for c in diagram.children.values() if hasattr(c, "step") and hasattr(c, "_do_step")]
        self.H = min(steps) if steps else 1.0
        if control is not None:
            self.H = control.initial or self.H
        solver = dict(native_solver) if native_solver is not None else {"solver": "rk4", "dt": self.H / 10}
        self.c: Coupling = couple(diagram, extrapolation, solver)
        self.units = self.c.units
        self.gauss_seidel, self.order = self._order(order)
        self.ratio = self._ratios()
        self.ctx = diagram.create_context()
        for path, value in params.items():
            self.ctx.set_parameter(path, value)
        self.inputs = self._inputs(inputs)
        self.tol = 1e-9 * self.H
        self.hist = {n: History() for n in self.units}
        self.cycle = feedthrough_cycle(self.c)
        if self.cycle and loops == "error":
            raise CosimLoopError("algebraic loop between co-simulation units through outputs with direct feedthrough: "
                                 + " -> ".join(self.cycle) + "; pass algebraic_loops='iterate' to solve it by "
                                 "fixed-point iteration, or break it (an output without feedthrough).",
                                 loop=self.cycle, block=self.cycle[0].split(".")[0])
        self.links_into = {n: [ln for ln in self.c.links if ln.dst_unit == n] for n in self.units}
        self.eval_order = self._feedthrough_groups()
        self.loop_sweeps = 0
        self.rejected = 0
        self.used: dict[int, Any] = {}   # link -> the input function its consumer read in the last step

    # ------------------------------------------------------------------ setup
    def _order(self, order: Any) -> tuple[bool, list[str]]:
        names = list(self.units)
        if isinstance(order, str):
            if order not in ORDERS:
                alias = order.lower().replace("-", "_").replace(" ", "_")
                hint = f" Did you mean {alias!r}?" if alias in ORDERS else suggest(order, list(ORDERS))
                raise CosimError(f"cosim_order must be one of {ORDERS} or a list of FMU block names, got {order!r}."
                                 + hint, parameter="cosim_order")
            return order == "gauss_seidel", names
        seq = list(order)
        fmus = [n for n in names if n != "native"]
        for n in seq:
            if n not in fmus:
                raise CosimError(f"cosim_order: '{n}' is not a co-simulation FMU block of the diagram"
                                 + suggest(n, fmus) + f" (FMU blocks: {', '.join(fmus)})", block=n,
                                 parameter="cosim_order")
        if sorted(seq) != sorted(fmus):
            missing = [n for n in fmus if n not in seq]
            raise CosimError(f"cosim_order must name every FMU block once; missing or repeated: "
                             f"{', '.join(missing) or 'repeated names'}", parameter="cosim_order")
        return True, seq + (["native"] if "native" in names else [])

    def _ratios(self) -> dict[str, int]:
        out = {}
        for n, u in self.units.items():
            if n == "native":
                out[n] = 1
                continue
            if self.control is not None:  # every unit steps with the controlled step
                out[n] = 1
                continue
            m = u.step_size / self.H
            if abs(m - round(m)) > 1e-9 * m:
                raise CosimError(f"block '{n}': communication step {u.step_size:g} s is not a multiple of the smallest "
                                 f"one, {self.H:g} s; choose steps that are integer multiples of each other.", block=n,
                                 parameter="step")
            out[n] = int(round(m))
        if self.control is None:
            big = max(out.values()) * self.H
            k = self.t_final / big
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise CosimError(f"t_final = {self.t_final:g} s is not a multiple of the largest communication step "
                                 f"{big:g} s; choose t_final on the common grid.", parameter="t_final")
        return out

    def _inputs(self, inputs: Mapping[str, Any]) -> dict[str, Any]:
        names = list(self.diagram.input_ports)
        for k in inputs:
            if k not in names:
                raise CosimError(f"inputs: diagram '{self.diagram.name}' has no input '{k}'" + suggest(k, names),
                                 port=k, parameter="inputs")
        out = {}
        for n in names:
            if n not in inputs:
                raise CosimError(f"diagram input '{n}' has no value: pass inputs={{'{n}': value or function of t}}",
                                 port=n, parameter="inputs")
            v = inputs[n]
            out[n] = v if callable(v) else (lambda t, c=np.asarray(v, dtype=float).ravel(): c)
        return out

    def _feedthrough_groups(self) -> list[list[str]]:
        """Units with feedthrough outputs grouped in strongly connected sets, in data-flow order."""
        deps: dict[str, set[str]] = {n: set() for n in self.units}
        for n, u in self.units.items():
            ft_inputs = {p for ins in u.feedthrough.values() for p in ins}
            for ln in self.links_into[n]:
                if ln.dst_port in ft_inputs and ln.src_unit is not None:
                    deps[n].add(ln.src_unit)
        # Tarjan's strongly connected components (emitted in dependency order)
        index: dict[str, int] = {}
        low: dict[str, int] = {}
        stack: list[str] = []
        groups: list[list[str]] = []

        def strong(v: str) -> None:
            index[v] = low[v] = len(index)
            stack.append(v)
            for w in sorted(deps[v], key=list(self.units).index):
                if w not in index:
                    strong(w)
                    low[v] = min(low[v], low[w])
                elif w in stack:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    comp.append(w)
                    if w == v:
                        break
                groups.append(sorted(comp, key=list(self.units).index))

        for v in self.units:
            if v not in index:
                strong(v)
        return groups

    # ------------------------------------------------------------------ coupling values
    def _input_fns(self, n: str, t: float, h: float, gs: bool) -> dict[str, tuple[Any, bool]]:
        out = {}
        for ln in self.links_into[n]:
            if ln.src_unit is None:
                fn = self.inputs[ln.src_port]
            else:
                fn = self.hist[ln.src_unit].function(ln.src_port, ln.kind, t, h, gs, self.tol)
            out[ln.dst_port] = (fn, ln.kind == "linear")
            self.used[id(ln)] = fn
        return out

    def _inputs_now(self, n: str, t: float) -> dict[str, np.ndarray]:
        out = {}
        for ln in self.links_into[n]:
            if ln.src_unit is None:
                out[ln.dst_port] = np.asarray(self.inputs[ln.src_port](t), dtype=float)
            else:
                out[ln.dst_port] = self.hist[ln.src_unit].function(ln.src_port, ln.kind, t, 0.0, True, self.tol)(t)
        return out

    def _at_point(self, n: str, t: float) -> bool:
        return abs(self.hist[n].last_time - t) <= self.tol

    def _evaluate(self, n: str, t: float) -> dict[str, np.ndarray]:
        u = self.units[n]
        y = u.evaluate(t, self._inputs_now(n, t))
        self.hist[n].add(t, y, getattr(u, "signals", {}).copy())
        return y

    def _settle(self, t: float, initial: bool = False) -> None:
        """The feedthrough pass at communication point ``t``: outputs that read this instant's inputs.

        At the start (``initial``) every unit with inputs reads them once, in data-flow order, so
        an FMU's first outputs follow its first inputs, as ``simulate_fmu`` sets them.
        """
        for group in self.eval_order:
            group = [n for n in group if self._at_point(n, t)
                     and (bool(self.links_into[n]) if initial else self._needs_eval(n))]
            if not group:
                continue
            if len(group) == 1 and not self._self_loop(group[0]):
                self._evaluate(group[0], t)
                continue
            self._iterate(group, t)

    def _needs_eval(self, n: str) -> bool:
        u = self.units[n]
        return (n == "native" and bool(self.links_into[n])) or any(u.feedthrough.values())

    def _self_loop(self, n: str) -> bool:
        ft = {p for ins in self.units[n].feedthrough.values() for p in ins}
        return any(ln.src_unit == n and ln.dst_port in ft for ln in self.links_into[n])

    def _iterate(self, group: list[str], t: float) -> None:
        saved = {n: self.units[n].save() for n in group if self.units[n].can_save()}
        try:
            change = math.inf
            for sweep in range(self.loop_max_iter):
                change = 0.0
                for n in group:
                    if n in saved and sweep:
                        self.units[n].restore(saved[n])
                    old = self.hist[n].values[-1]
                    y = self._evaluate(n, t)
                    for p, v in y.items():
                        change = max(change, float(np.max(np.abs(v - old[p]) / (1.0 + np.abs(v)), initial=0.0)))
                self.loop_sweeps += 1
                if change <= self.loop_tol:
                    return
            loop = self.cycle or [f"{n}" for n in group]
            raise CosimLoopError(f"the algebraic loop {' -> '.join(loop)} did not converge at t = {t:.9g} s in "
                                 f"{self.loop_max_iter} fixed-point sweeps (last change {change:.3g}); the loop gain "
                                 f"may be >= 1: break the loop or raise loop_max_iter.", loop=loop,
                                 block=group[0], residual=change, time=t)
        finally:
            for n, s in saved.items():
                self.units[n].free(s)

    # ------------------------------------------------------------------ stepping
    def _macro(self, t: float, h: float, k: int) -> None:
        """One macro step from ``t``: every unit due steps (Jacobi or Gauss-Seidel), then the point is settled."""
        due = [n for n in self.order if k % self.ratio[n] == 0]
        if self.gauss_seidel:
            for n in due:
                hn = h * self.ratio[n]
                y = self.units[n].step(t, hn, self._input_fns(n, t, hn, True))
                self.hist[n].add(t + hn, y, getattr(self.units[n], "signals", {}).copy())
        else:
            new = {}
            for n in due:
                hn = h * self.ratio[n]
                new[n] = (t + hn, self.units[n].step(t, hn, self._input_fns(n, t, hn, False)))
            for n, (tn, y) in new.items():
                self.hist[n].add(tn, y, getattr(self.units[n], "signals", {}).copy())
        self._settle(t + h)

    def _stopped(self) -> float | None:
        times = [u.stopped_at for u in self.units.values() if u.stopped_at is not None]
        return min(times) if times else None

    def run(self) -> Result:
        wall = _time.perf_counter()
        for n, u in self.units.items():
            if n == "native":
                u.start(self.ctx.params, 0.0)
            else:
                u.start(self.ctx.params.get(n, {}), 0.0)
            self.hist[n].add(0.0, u.evaluate(0.0, {}) if not self.links_into[n] or n != "native"
                             else {p: np.zeros(s) for p, s in u.outputs.items()}, getattr(u, "signals", {}).copy())
        self._settle(0.0, initial=True)
        grid = [0.0]
        status = "ok"
        if self.control is None:
            n_macro = int(round(self.t_final / self.H))
            for k in range(n_macro):
                t = k * self.H
                self._macro(t, self.H, k)
                stop = self._stopped()
                if stop is not None:
                    grid.append(stop)
                    status = "terminated"
                    break
                grid.append((k + 1) * self.H)
        else:
            grid, status = self._adaptive(grid)
        return self._result(grid, status, _time.perf_counter() - wall)

    def _adaptive(self, grid: list[float]) -> tuple[list[float], str]:
        ctl = self.control
        assert ctl is not None
        for n, u in self.units.items():
            if not u.can_save():
                raise CosimError(f"block '{n}': step control rolls steps back, but the FMU does not declare "
                                 f"canGetAndSetFMUstate; run with fixed steps (step_control=None).", block=n)
        order = 1 if any(ln.kind == "constant" for ln in self.c.links) else 2
        if ctl.estimate == "doubling":
            order += 1
        t, h = 0.0, self.H
        while t < self.t_final - self.tol:
            h = min(h, self.t_final - t)
            if self.t_final - (t + h) < ctl.h_min:
                h = self.t_final - t
            saved = {n: u.save() for n, u in self.units.items()}
            marks = {n: len(hs.times) for n, hs in self.hist.items()}
            try:
                points, err = self._trial(t, h, saved, marks)
                if err <= 1.0 or h <= ctl.h_min * (1 + 1e-12):
                    if err > 1.0:
                        raise CosimStepError(f"step control: the error estimate {err:.3g} x tolerance at t = {t:.9g} s "
                                             f"with the smallest step h_min = {ctl.h_min:g} s; loosen rtol/atol or "
                                             f"lower h_min.", time=t,
                                             result=self._result(grid, "error", 0.0))
                    grid += points
                    t = points[-1]
                    stop = self._stopped()
                    if stop is not None:
                        return grid, "terminated"
                else:
                    for n, u in self.units.items():
                        u.restore(saved[n])
                        self.hist[n].truncate(marks[n])
                    self.rejected += 1
                h = max(ctl.h_min, ctl.next_step(h, err, order))
            finally:
                for n, u in self.units.items():
                    u.free(saved[n])
        return grid, "ok"

    def _trial(self, t: float, h: float, saved: dict, marks: dict) -> tuple[list[float], float]:
        ctl = self.control
        assert ctl is not None
        if ctl.estimate == "extrapolation":
            self._macro(t, h, 0)
            used = self.used
            err = 0.0
            for ln in self.c.links:
                if ln.src_unit is None:
                    continue
                actual = self.hist[ln.src_unit].values[-1][ln.src_port]
                guess = np.asarray(used[id(ln)](t + h), dtype=float)
                err = max(err, float(np.max(np.abs(guess - actual) / (ctl.atol + ctl.rtol * np.abs(actual)),
                                            initial=0.0)))
            return [t + h], err
        self._macro(t, h, 0)
        full = {n: dict(self.hist[n].values[-1]) for n in self.units}
        for n, u in self.units.items():
            u.restore(saved[n])
            self.hist[n].truncate(marks[n])
        self._macro(t, 0.5 * h, 0)
        self._macro(t + 0.5 * h, 0.5 * h, 0)
        err = 0.0
        for n in self.units:
            for p, v in self.hist[n].values[-1].items():
                err = max(err, float(np.max(np.abs(v - full[n][p]) / (ctl.atol + ctl.rtol * np.abs(v)), initial=0.0)))
        return [t + 0.5 * h, t + h], err

    # ------------------------------------------------------------------ result
    def _result(self, grid: list[float], status: str, wall: float) -> Result:
        t = np.asarray(grid, dtype=float)
        signals: dict[str, np.ndarray] = {}
        for n, u in self.units.items():
            hs = self.hist[n]
            idx = [hs._upto(s, self.tol) - 1 for s in grid]
            if n == "native":
                for path in (hs.extra[0] if hs.extra else {}):
                    signals[path] = np.array([hs.extra[i][path] for i in idx])
                continue
            for port in u.outputs:
                shape = tuple(u.block.output_ports[port].shape)
                signals[f"{n}.{port}"] = np.array([hs.values[i][port] for i in idx]).reshape((len(grid),) + shape)
        for name, (un, port) in self.c.outputs.items():
            label = self.c.labels.get((un, port), f"{un}.{port}")
            if label in signals:
                signals[name] = signals[label]
        solver = {"master": "fmu.cosimulate", "cosim_order": "gauss_seidel" if self.gauss_seidel else "jacobi",
                  "order": list(self.order), "macro_step": self.H,
                  "steps": {n: self.units[n].step_size * 1 for n in self.units if n != "native"},
                  "extrapolation": {ln.label: ln.kind for ln in self.c.links},
                  "step_control": None if self.control is None else dict(vars(self.control)),
                  "algebraic_loops": self.loops}
        stats = {"steps": len(grid) - 1, "rejected": self.rejected,
                 "do_steps": {n: u.do_steps for n, u in self.units.items()}, "loop_sweeps": self.loop_sweeps,
                 "wall_time": wall}
        return Result(t=t, signals=signals, params=self.ctx.parameter_dict(), solver=solver, context=None,
                      status=status, stats=stats)
