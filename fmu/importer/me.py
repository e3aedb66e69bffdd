"""A model-exchange FMU as a continuous block: the diagram's solver integrates the FMU's states."""

from __future__ import annotations

import ctypes
import os
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import FMUImportError, FMUTerminatedError, UnsupportedFMUError
from .archive import FMUArchive
from .base import FMUBlockBase
from .variables import Accessor

__all__ = ["ModelExchangeFMUBlock", "NO_TIME_EVENT"]

#: Discrete-state value meaning "the FMU announced no time event".
NO_TIME_EVENT = 1e300

_MAX_EVENT_ITERATIONS = 1000
_UNSET = object()


class ModelExchangeFMUBlock(FMUBlockBase):
    """A model-exchange FMU as a continuous block.

    * Continuous state: the FMU's continuous states (shape ``(nx,)``), initial values from
      initializing the FMU with the context's parameters.
    * ``derivatives(ctx)``: ``setTime(t)``, ``setContinuousStates(x)``, the inputs, then
      ``getDerivatives`` (FMI 3: ``getContinuousStateDerivatives``).
    * Output ports: the FMU outputs at ``(t, x, u)``, with direct feedthrough exactly from the
      inputs listed in the output's ``ModelStructure`` dependencies (an output without a
      ``dependencies`` attribute, or not listed, depends on all inputs). A feedthrough output
      wired back to its own input is an algebraic loop the builder reports; a state output
      is not.
    * Events: each event indicator ``z_i`` is an engine event ``indicator<i>`` (guard
      ``getEventIndicators()[i]``, both directions). The reset runs the FMI event iteration
      (``enterEventMode``, ``newDiscreteStates``/``updateDiscreteStates`` until no further
      update is needed, ``enterContinuousTimeMode``) and returns the FMU's new continuous
      states. Time events: the discrete state ``z = [t_next]`` holds the next time event the
      FMU announced (:data:`NO_TIME_EVENT` if none); event ``time_event`` has guard
      ``t - t_next`` and the same reset.
    * An FMU that asks to terminate in an event iteration (``terminateSimulation``) ends the run
      there, as ``simulate_fmu`` does: its values are frozen and the terminal event
      ``terminated`` fires a picosecond later; the result has status ``"terminated"``.
    * Discrete-variability inputs (``variability="discrete"``, and every Integer, Boolean and
      Enumeration input) are set in event mode, as the standard requires: when such an input
      shows a new value (at t = 0, or at a hit of the discrete block feeding it), the block
      enters event mode, sets it and runs the event iteration there; continuous inputs are set
      in continuous-time mode. A discrete input fed by a continuous signal makes every
      evaluation an event (it belongs behind a ``ZeroOrderHold``).

    Parameters
    ----------
    path : str, os.PathLike or FMUArchive
        The ``.fmu`` file, or an archive :func:`fmu.importer.archive.open_archive` opened.
    name, parameters, outputs, start_values, input_defaults, tolerance, validate, debug_logging
        See :func:`fmu.load_fmu`.
    kind : {"me"}, optional
    step : None
        Not used for model exchange (passing a value is an error).
    **unknown
        Rejected with a suggestion.

    Notes
    -----
    Not supported: step events (``completedIntegratorStep`` asking for event mode; the
    engine has no per-step hook, so the function is not called — FMUs with
    ``completedIntegratorStepNotNeeded="false"`` that rely on it will miss such events), and
    state nominals. After an event the state the engine located may still lie just before
    the crossing; if the event iteration changed nothing there, the block integrates the
    FMU's states a tiny step further (past the indicator's zero) and runs the iteration
    again, so the FMU sees the crossing (a shift of at most the event tolerance).
    """

    def __init__(self, path: str | os.PathLike | FMUArchive, *, name: str | None = None, kind: str | None = None,
                 step: float | None = None, parameters: Sequence[str] | None = None,
                 outputs: Sequence[str] | None = None, start_values: Mapping[str, Any] | None = None,
                 input_defaults: bool = False, tolerance: float | None = None, validate: bool = True,
                 debug_logging: bool = False, **unknown: Any) -> None:
        self._setup(path, "me" if kind is None else kind, name=name, parameters=parameters, outputs=outputs,
                    start_values=start_values, input_defaults=input_defaults, tolerance=tolerance,
                    validate=validate, debug_logging=debug_logging, unknown=unknown)
        self._rebuild = dict(kind=kind, step=step, parameters=parameters, outputs=outputs, start_values=start_values,
                             input_defaults=input_defaults, tolerance=tolerance, validate=validate,
                             debug_logging=debug_logging)  # what a pickled block is rebuilt from
        if self.kind != "me":
            raise FMUImportError(f"ModelExchangeFMUBlock needs kind='me', got {kind!r}.", path=self.archive.path,
                                 block=self.name)
        if step is not None:
            raise FMUImportError(f"block '{self.name}': step applies to co-simulation; this is a model-exchange "
                                 f"block whose states the diagram's solver integrates (choose dt/rtol in "
                                 f"blocks.simulate instead).", path=self.archive.path, block=self.name,
                                 parameter="step")
        md = self.archive.md
        self.nx = int(md.numberOfContinuousStates)
        self.nz = int(md.numberOfEventIndicators)
        three = self.fmi_major == 3
        pre = "fmi3" if three else "fmi2"
        self._fn = {"time": f"{pre}SetTime", "set_x": f"{pre}SetContinuousStates",
                    "get_x": f"{pre}GetContinuousStates",
                    "dx": "fmi3GetContinuousStateDerivatives" if three else "fmi2GetDerivatives",
                    "z": f"{pre}GetEventIndicators"}
        self._buf_x = np.zeros(self.nx)
        self._buf_dx = np.zeros(self.nx)
        self._buf_z = np.zeros(self.nz)
        self._ptr = {k: v.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
                     for k, v in (("x", self._buf_x), ("dx", self._buf_dx), ("z", self._buf_z))}
        self._invalidate()
        self.crossing_nudges = 0

        if self.nx:
            self.declare_state((self.nx,), initial=lambda p: self._initial_values(p)[0])
        self.declare_discrete_state((1,), initial=lambda p: self._initial_values(p)[1])
        self._input_names = list(self._in_acc)
        # discrete-variability inputs may change only in event mode (FMI 2 4.2.4, FMI 3 3.2.1): the block
        # sets them in an event iteration of their own when their value changes
        self._discrete_inputs = {g.name for g in self.input_groups if any(
            v.variability != "continuous" or v.type not in ("Real", "Float32", "Float64") for v in g.variables)}
        ft = self._feedthrough()
        for g in self.output_groups:
            self.declare_output(g.name, g.shape, self._make_output(g.name, g.shape, ft[g.name]),
                                feedthrough=ft[g.name])
        for i in range(self.nz):
            self.declare_event(f"indicator{i}", self._make_guard(i), direction=0, reset=self._event_reset)
        self.declare_event("time_event", self._time_guard, direction=1, reset=self._event_reset)
        self.declare_event("terminated", self._stop_guard, direction=1, terminal=True)

    # ------------------------------------------------------------------ structure
    def _feedthrough(self) -> dict[str, tuple[str, ...]]:
        """Output port -> input ports it depends on directly, from ModelStructure/Outputs."""
        port_of = {id(v): g.name for g in self.input_groups for v in g.variables}
        listed = {id(u.variable): u for u in self.archive.md.outputs}
        out = {}
        for g in self.output_groups:
            deps: set[str] = set()
            for v in g.variables:
                unknown = listed.get(id(v))
                if unknown is None or unknown.dependencies is None:
                    deps.update(self._input_names)
                else:
                    deps.update(port_of[id(d)] for d in unknown.dependencies if id(d) in port_of)
            out[g.name] = tuple(n for n in self._input_names if n in deps)
        return out

    def _make_output(self, name: str, shape: tuple[int, ...], inputs: tuple[str, ...]):
        group = next(g for g in self.output_groups if g.name == name)
        acc = Accessor(group.variables, self.fmi_major)
        what = f"get output '{name}'"

        def calc(ctx):
            self._sync(ctx, inputs)
            v = self._guard(acc.get, self._inst.fmu, what=what, time=ctx.t)
            return float(v[0]) if shape == () else v.reshape(shape)
        return calc

    def _make_guard(self, i: int):
        def guard(ctx):
            self._sync(ctx, self._input_names)
            return self._indicators(ctx.t)[i]
        return guard

    def _stop_guard(self, ctx) -> float:
        # crosses just after the instant at which the FMU asked to end the simulation (the event that
        # asked cannot itself stop the run: a reset never does)
        if self._stop_at is None:
            return -1.0
        return ctx.t - (self._stop_at + 1e-12 * max(1.0, abs(self._stop_at)))

    def _time_guard(self, ctx) -> float:
        # an input event may have moved the FMU's next time event since the last reset wrote z
        return ctx.t - (ctx.z[0] if self._input_event_next is None else self._input_event_next)

    # ------------------------------------------------------------------ setting (t, x, u) with caching
    def _invalidate(self) -> None:
        self._t_set: float | None = None
        self._x_key = b""
        self._u_set: dict[str, Any] = {}
        self._version = 0
        self._z_version = -1
        self._input_event_next: float | None = None
        self._terminated = False
        self._stop_at: float | None = None

    def _raw(self, key: str, *args: Any, time: float | None = None) -> None:
        fmu = self._inst.fmu
        try:
            getattr(fmu, self._fn[key])(fmu.component, *args)
        except Exception as exc:
            raise self._inst.error(exc, self._fn[key], time) from None

    def _sync(self, ctx: Any, inputs: Sequence[str]) -> None:
        if self._terminated:  # the FMU ended the simulation: it keeps its last values until the run stops
            return
        t = float(ctx.t)
        if t != self._t_set:
            self._raw("time", t, time=t)
            self._t_set = t
            self._version += 1
        if self.nx:
            x = ctx.x
            if x.tobytes() != self._x_key:
                self._buf_x[:] = x
                self._x_key = self._buf_x.tobytes()
                self._raw("set_x", self._ptr["x"], self.nx, time=t)
                self._version += 1
        events = None
        for name in inputs:
            u = ctx.u[name]
            key = u if isinstance(u, float) else np.asarray(u, dtype=float).tobytes()
            if self._u_set.get(name, _UNSET) != key:
                if name in self._discrete_inputs:
                    events = (events or []) + [name]
                    continue
                self._guard(self._in_acc[name].set, self._inst.fmu, u, what=f"set input '{name}'", time=t)
                self._u_set[name] = key
                self._version += 1
        if events:
            self._input_event(ctx, t, events)

    def _input_event(self, ctx: Any, t: float, names: list[str]) -> None:
        """Discrete inputs ``names`` changed: set them in event mode and run the event iteration.

        Continuous states the FMU changes in that iteration cannot reach the solver from here (an
        evaluation returns no state), so such an FMU is refused with a typed error.
        """
        self._inst.call("enterEventMode", time=t)
        for name in names:
            u = ctx.u[name]
            self._guard(self._in_acc[name].set, self._inst.fmu, u, what=f"set discrete input '{name}'", time=t)
            self._u_set[name] = u if isinstance(u, float) else np.asarray(u, dtype=float).tobytes()
        x_before = self._buf_x.copy()
        changed, next_time = self._event_iteration(t, enter=False)
        self._input_event_next = next_time
        if changed and self.nx and not np.array_equal(self._read_states(t), x_before):
            raise UnsupportedFMUError(
                f"block '{self.name}': '{self.archive.path}' re-initialized its continuous states in the event "
                f"its discrete input(s) {', '.join(names)} caused at t = {t:.9g} s; the block takes such events "
                f"only from its own event indicators and time events. Use the FMU as co-simulation "
                f"(kind='cs') instead.", path=self.archive.path, block=self.name)

    def _set_states(self, x: np.ndarray, t: float) -> None:
        self._buf_x[:] = x
        self._x_key = self._buf_x.tobytes()
        self._raw("set_x", self._ptr["x"], self.nx, time=t)
        self._version += 1

    def _indicators(self, t: float) -> np.ndarray:
        if self._z_version != self._version:
            self._raw("z", self._ptr["z"], self.nz, time=t)
            self._z_version = self._version
        return self._buf_z

    def derivatives(self, ctx: Any) -> np.ndarray:
        """``getDerivatives`` at (t, x, u)."""
        self._sync(ctx, self._input_names)
        if self._terminated:
            return np.zeros(self.nx)
        self._raw("dx", self._ptr["dx"], self.nx, time=ctx.t)
        return self._buf_dx.copy()

    # ------------------------------------------------------------------ events
    def _event_iteration(self, t: float, enter: bool = True, initial: bool = False) -> tuple[bool, float]:
        """enterEventMode, discrete-state iteration, enterContinuousTimeMode; (values changed, next time event).

        ``enter=False`` when the FMU is in event mode already (after ``exitInitializationMode``,
        ``initial=True``). An FMU that asks to terminate (``terminateSimulation``) stays in event mode
        with its values frozen, and the run ends at ``t`` through the event ``terminated``, as
        ``simulate_fmu`` ends it.
        """
        inst = self._inst
        if enter:
            inst.call("enterEventMode", time=t)
        changed = False
        next_time = NO_TIME_EVENT
        update = "updateDiscreteStates" if self.fmi_major == 3 else "newDiscreteStates"
        for _ in range(_MAX_EVENT_ITERATIONS):
            need, terminate, _, values_changed, defined, t_next = inst.call(update, time=t)
            changed = changed or bool(values_changed)
            next_time = float(t_next) if defined else NO_TIME_EVENT
            if terminate and initial:  # there is no run to end yet
                raise FMUTerminatedError(f"block '{self.name}': '{self.archive.path}' asked to terminate the "
                                         f"simulation at t = {t:.9g} s.", path=self.archive.path, block=self.name)
            if terminate:
                self._terminated, self._stop_at = True, t
                self._version += 1
                return changed, NO_TIME_EVENT
            if not need:
                break
        else:
            raise FMUImportError(f"block '{self.name}': the event iteration of '{self.archive.path}' did not "
                                 f"converge in {_MAX_EVENT_ITERATIONS} iterations at t = {t:.9g} s.",
                                 path=self.archive.path, block=self.name)
        inst.call("enterContinuousTimeMode", time=t)
        self._version += 1
        return changed, next_time

    def _read_states(self, t: float) -> np.ndarray:
        if self.nx:
            self._raw("get_x", self._ptr["x"], self.nx, time=t)
            self._x_key = self._buf_x.tobytes()
        return self._buf_x.copy()

    def _event_reset(self, ctx: Any) -> tuple[np.ndarray | None, np.ndarray]:
        t = float(ctx.t)
        self._sync(ctx, self._input_names)
        z_before = self._indicators(t).copy() if self.nz else None
        changed, next_time = self._event_iteration(t)
        if not changed and self.nz and self.nx and not self._terminated:
            changed, next_time = self._cross_and_retry(ctx, t, z_before, next_time)
        x_new = self._read_states(t)
        self._input_event_next = None  # the iteration just run gave the FMU's next time event
        return (x_new if self.nx else None), np.array([next_time])

    def _cross_and_retry(self, ctx: Any, t: float, z: np.ndarray, next_time: float) -> tuple[bool, float]:
        """The located point lies just before an indicator's zero: step the states across it and iterate again.

        An FMU detects a crossing by the sign of its indicator (``z <= 0`` vs ``z > 0``). A
        root finder returns a point within its tolerance on either side, so the FMU may not
        see the crossing there. An Euler step of the states just long enough for the closest
        indicator to change sign makes it visible; the shift is of the order of the event
        tolerance.
        """
        self._raw("dx", self._ptr["dx"], self.nx, time=t)
        dx = self._buf_dx.copy()
        x0 = np.array(ctx.x, dtype=float)
        eps = 1e-9
        self._set_states(x0 + eps * dx, t)
        z1 = self._indicators(t).copy()
        rate = (z1 - z) / eps
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where((rate != 0) & (np.sign(z) == -np.sign(rate)), -z / rate, np.inf)
        if not np.isfinite(dt).any() or dt.min() > 1e-6:
            self._set_states(x0, t)
            return False, next_time
        # A root located to the last bits (DOP853) gives a dt whose shift of the states is below one unit
        # in their last place: they would not move and the event would fire again at the same point. The
        # shift is doubled, from at least the step that moves some state by one ulp, until an indicator
        # changes sign, within the same 1e-6 s bound.
        with np.errstate(divide="ignore", invalid="ignore"):
            ulp_step = np.where(dx != 0, np.spacing(np.abs(x0)) / np.abs(dx), np.inf)
        tau = max(2.0 * float(dt[np.isfinite(dt)].min()) + 1e-15, float(np.min(ulp_step)))
        sign0 = np.sign(z)
        while tau <= 1e-6:
            self._set_states(x0 + tau * dx, t)
            if np.any(np.sign(self._indicators(t)) != sign0):
                break
            tau *= 2.0
        else:
            self._set_states(x0, t)
            return False, next_time
        self.crossing_nudges += 1
        return self._event_iteration(t)

    # ------------------------------------------------------------------ initialization
    def _after_initialization(self, fmu: Any, t0: float) -> None:
        self._invalidate()
        changed, next_time = self._event_iteration(t0, enter=False, initial=True)
        self._next_time0 = next_time
        self._invalidate()

    def _read_initial(self) -> tuple[np.ndarray, np.ndarray]:
        x0 = self._read_states(0.0)
        self._x_key = b""  # the context's x will be set explicitly
        return x0, np.array([self._next_time0])

    def _after_restore(self) -> None:
        self._invalidate()
