"""An FMI 3 Scheduled Execution FMU as a discrete block: its model partitions run at their clocks' ticks.

A Scheduled Execution FMU has no ``doStep``: the importer activates each model partition (one per
input clock) at the ticks of its clock with ``fmi3ActivateModelPartition``. This block is discrete
with a base period ``step`` (default: the FMU's ``DefaultExperiment stepSize``); every tick must lie
on that grid. At a hit ``t`` it

1. sets the inputs of this hit (``Float64``, ``Int32`` and ``Boolean`` inputs, as floats);
2. activates, in the order of the clocks' ``priority`` (smaller first, as FMI 3 ranks them), the
   partitions whose clocks tick at ``t``:

   * a clock of constant or fixed interval (``intervalDecimal``, ``shiftDecimal``) ticks at
     ``shift + k interval``: a discrete rate of the engine;
   * a triggered input clock ticks at the times given in ``ticks={"clock": [t0, t1, ...]}`` (the
     events of the importing system that trigger it);
   * a countdown clock ticks ``interval`` after the FMU announced it (``fmi3GetIntervalDecimal``
     with qualifier "changed", read after every activation), at the same instant for an interval 0,
     after the partitions of higher priority;
3. reads the outputs; an output clock (``fmi3GetClock``, read after every activation that called
   the FMU's clock-update callback) shows 1.0 at the hits where it ticked and 0.0 elsewhere.

The outputs are those after the hit's activations (so every output port has direct feedthrough
from every input: wiring an output back to an input is an algebraic loop) and are held until the
next hit. The FMU runs
its partitions one at a time in this process (no preemption; the lock callbacks do nothing).
"""

from __future__ import annotations

import math
import os
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

import blocks
from blocks import SampleTime

from .errors import FMUCallError, FMUImportError, UnsupportedFMUError

__all__ = ["ScheduledFMUBlock"]

_TYPES = ("Float64", "Int32", "Boolean")


class _Clock:
    """A Clock variable with the attributes FMPy does not read (interval, shift, priority)."""

    def __init__(self, v: Any, attrib: Mapping[str, str]) -> None:
        self.name, self.valueReference, self.causality = v.name, v.valueReference, v.causality
        self.intervalVariability = attrib.get("intervalVariability", v.intervalVariability)
        self.intervalDecimal = float(attrib["intervalDecimal"]) if "intervalDecimal" in attrib else None
        self.shiftDecimal = float(attrib.get("shiftDecimal", "0"))
        self.priority = int(attrib.get("priority", "0"))


def _clock_attributes(path: str, variables: Sequence[Any]) -> list[tuple[Any, dict[str, str]]]:
    import zipfile
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    attrib = {el.get("name"): dict(el.attrib) for el in root.iter("Clock")}
    return [(v, attrib.get(v.name, {})) for v in variables if v.type == "Clock"]


class ScheduledFMUBlock(blocks.Block):
    """An FMI 3 Scheduled Execution FMU driven at its clocks' ticks.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file (FMI 3.0 with ``<ScheduledExecution>``).
    name : str, optional
        Block name (default: the model name).
    step : float, optional
        Base period of the block's hits [s] (default: ``DefaultExperiment stepSize``); every tick
        must be a multiple of it.
    ticks : mapping of str to sequence of float, optional
        The tick times [s] of each triggered input clock, by clock name. A triggered input clock
        without ticks never ticks.
    start_values : mapping of str to float, optional
        Values set before initialization (by variable name).

    Ports
    -----
    One scalar input per ``Float64``/``Int32``/``Boolean`` input variable and one scalar output per
    output variable of those types and per output clock (1.0 at a tick), named after the variables.
    Sample time: discrete ``(step, 0)``.

    Raises
    ------
    UnsupportedFMUError
        The FMU is not an FMI 3 Scheduled Execution FMU, or a tick is off the grid of ``step``.
    FMUImportError
        Unknown clock names in ``ticks``, unknown keywords.
    """

    symbolic = False

    def __init__(self, path: str | os.PathLike, *, name: str | None = None, step: float | None = None,
                 ticks: Mapping[str, Sequence[float]] | None = None,
                 start_values: Mapping[str, float] | None = None, **unknown: Any) -> None:
        from fmpy import read_model_description

        self.path = str(path)
        if not Path(self.path).is_file():
            raise FMUImportError(f"FMU file '{self.path}' does not exist; check the path.", path=self.path)
        md = read_model_description(self.path)
        super().__init__(name or md.modelName)
        if unknown:
            raise FMUImportError(f"ScheduledFMUBlock '{self.name}': unknown keyword(s) {sorted(unknown)}; it takes "
                                 f"name, step, ticks, start_values.", path=self.path, block=self.name)
        if not md.fmiVersion.startswith("3") or md.scheduledExecution is None:
            raise UnsupportedFMUError(f"'{self.path}' is not an FMI 3 Scheduled Execution FMU; use fmu.load_fmu "
                                      f"for co-simulation and model exchange.", path=self.path)
        self.md = md
        de = md.defaultExperiment
        if step is None:
            if de is None or not de.stepSize:
                raise FMUImportError(f"block '{self.name}': '{self.path}' declares no DefaultExperiment stepSize; "
                                     f"give the base period, e.g. step=0.01.", path=self.path, block=self.name,
                                     parameter="step")
            step = float(de.stepSize)
        self.step = float(step)
        if not (self.step > 0 and math.isfinite(self.step)):
            raise FMUImportError(f"block '{self.name}': step must be finite and > 0, got {step!r}.",
                                 path=self.path, block=self.name, parameter="step")
        variables = md.modelVariables
        self._clocks = [_Clock(v, attrib) for v, attrib in _clock_attributes(self.path, variables)]
        self._in_clocks = sorted((v for v in self._clocks if v.causality == "input"),
                                 key=lambda v: (v.priority, v.valueReference))
        self._out_clocks = [v for v in self._clocks if v.causality == "output"]
        ticks = dict(ticks or {})
        names = {v.name for v in self._in_clocks}
        bad = sorted(set(ticks) - names)
        if bad:
            raise FMUImportError(f"block '{self.name}': ticks given for {bad}, which are not input clocks of "
                                 f"'{self.path}' (its input clocks: {sorted(names)}).", path=self.path,
                                 block=self.name, parameter="ticks")
        self._ticks = {k: sorted(float(t) for t in v) for k, v in ticks.items()}
        for clock, times in self._ticks.items():
            for t in times:
                self._on_grid(t, f"tick {t!r} of clock '{clock}'")
        for v in self._in_clocks:
            if v.intervalVariability in ("constant", "fixed"):
                if v.intervalDecimal is None:
                    raise UnsupportedFMUError(f"clock '{v.name}' of '{self.path}' has no intervalDecimal.",
                                              path=self.path)
                self._on_grid(v.intervalDecimal, f"interval of clock '{v.name}'")
                self._on_grid(v.shiftDecimal, f"shift of clock '{v.name}'")
            elif v.intervalVariability not in ("triggered", "countdown"):
                raise UnsupportedFMUError(f"clock '{v.name}' of '{self.path}' has interval variability "
                                          f"'{v.intervalVariability}'; ScheduledFMUBlock drives constant, fixed, "
                                          f"triggered and countdown clocks.", path=self.path)
        self._in_vars = [v for v in variables if v.causality == "input" and v.type in _TYPES]
        self._out_vars = [v for v in variables if v.causality == "output" and v.type in _TYPES]
        self._start_values = dict(start_values or {})
        # every output has feedthrough from every input: a hit sets all inputs, then runs the partitions
        # due, whose results any output may show (ModelStructure names only direct dependencies)
        inputs = tuple(v.name for v in self._in_vars)
        for v in self._in_vars:
            self.declare_input(v.name, (), default=float(v.start) if v.start not in (None, "") else 0.0)
        for k, v in enumerate(self._out_vars):
            self.declare_output(v.name, (), self._calc(k), feedthrough=inputs)
        for k, v in enumerate(self._out_clocks):
            self.declare_output(v.name, (), self._calc(len(self._out_vars) + k), feedthrough=inputs)
        self.declare_sample_time(SampleTime.discrete(self.step, 0.0))
        self._fmu: Any = None
        self._unzip: str | None = None
        self._last_t: float | None = None
        self._values = np.zeros(len(self._out_vars) + len(self._out_clocks))
        self._countdown: dict[int, float] = {}
        self._clock_update = False
        #: (time, clock name) of every partition activation of the last run, in order
        self.activations: list[tuple[float, str]] = []

    # ------------------------------------------------------------------ helpers
    def _on_grid(self, t: float, what: str) -> None:
        k = round(t / self.step)
        if abs(k * self.step - t) > 1e-9 * max(1.0, abs(t)):
            raise UnsupportedFMUError(f"block '{self.name}': {what} is not a multiple of step={self.step!r}; give "
                                      f"a step that divides every tick (e.g. step={float(Fraction(t).limit_denominator(10**6) if t else self.step)!r}"
                                      f").", path=self.path)

    def _due(self, clock: Any, t: float) -> bool:
        tol = 1e-9 * max(1.0, abs(t))
        if clock.intervalVariability in ("constant", "fixed"):
            period, shift = clock.intervalDecimal, clock.shiftDecimal
            k = round((t - shift) / period)
            return k >= 0 and abs(shift + k * period - t) <= tol
        if clock.intervalVariability == "triggered":
            return any(abs(s - t) <= tol for s in self._ticks.get(clock.name, []))
        return False

    def _call(self, what: str, fn: Any, *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            raise FMUCallError(f"block '{self.name}': {what} of '{self.path}' failed: {exc}", path=self.path,
                               block=self.name) from exc

    # ------------------------------------------------------------------ FMU life cycle
    def _start(self, t0: float) -> None:
        from fmpy import extract
        from fmpy.fmi3 import (FMU3ScheduledExecution, fmi3Boolean, fmi3ClockUpdateCallback, fmi3InstanceEnvironment,
                               fmi3LockPreemptionCallback, fmi3LogMessageCallback, fmi3UnlockPreemptionCallback)

        if self._fmu is None:
            self._unzip = extract(self.path)
            fmu = FMU3ScheduledExecution(guid=self.md.guid, unzipDirectory=self._unzip,
                                         modelIdentifier=self.md.scheduledExecution.modelIdentifier,
                                         instanceName=self.name)

            def clock_update(env: Any) -> None:
                self._clock_update = True

            def log(env: Any, status: int, category: bytes, message: bytes) -> None:
                self._log.append((status, message.decode(errors="replace")))

            def noop() -> None:
                pass

            self._log: list[tuple[int, str]] = []
            self._callbacks = (fmi3LogMessageCallback(log), fmi3ClockUpdateCallback(clock_update),
                               fmi3LockPreemptionCallback(noop), fmi3UnlockPreemptionCallback(noop))
            resources = os.path.join(self._unzip, "resources") + os.path.sep
            fmu.component = fmu.fmi3InstantiateScheduledExecution(
                self.name.encode(), self.md.guid.encode(), resources.encode(), fmi3Boolean(False),
                fmi3Boolean(False), fmi3InstanceEnvironment(), *self._callbacks)
            if not fmu.component:
                raise FMUCallError(f"block '{self.name}': fmi3InstantiateScheduledExecution of '{self.path}' "
                                   f"failed.", path=self.path, block=self.name)
            self._fmu = fmu
        else:
            self._call("fmi3Reset", self._fmu.reset)
        fmu = self._fmu
        self._call("fmi3EnterInitializationMode", lambda: fmu.enterInitializationMode(startTime=t0))
        by_name = {v.name: v for v in self.md.modelVariables}
        for name, value in self._start_values.items():
            if name not in by_name:
                raise FMUImportError(f"block '{self.name}': start value for unknown variable '{name}'.",
                                     path=self.path, block=self.name, parameter=name)
            self._set(by_name[name], value)
        self._call("fmi3ExitInitializationMode", fmu.exitInitializationMode)
        self._countdown = {}
        self.activations = []

    def _set(self, v: Any, value: float) -> None:
        fmu = self._fmu
        if v.type == "Float64":
            self._call(f"set '{v.name}'", fmu.setFloat64, [v.valueReference], [float(value)])
        elif v.type == "Int32":
            self._call(f"set '{v.name}'", fmu.setInt32, [v.valueReference], [int(round(float(value)))])
        else:
            self._call(f"set '{v.name}'", fmu.setBoolean, [v.valueReference], [bool(float(value) != 0.0)])

    def _get(self, v: Any) -> float:
        fmu = self._fmu
        get = {"Float64": fmu.getFloat64, "Int32": fmu.getInt32, "Boolean": fmu.getBoolean}[v.type]
        return float(self._call(f"get '{v.name}'", get, [v.valueReference])[0])

    def _activate(self, clock: Any, t: float, ticked: np.ndarray) -> None:
        import ctypes

        from fmpy.fmi3 import fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

        self._clock_update = False
        self._call(f"fmi3ActivateModelPartition of clock '{clock.name}' at t = {t:.9g} s",
                   self._fmu.activateModelPartition, clock.valueReference, t)
        self.activations.append((t, clock.name))
        countdown = [c for c in self._in_clocks if c.intervalVariability == "countdown"]
        if countdown:
            n = len(countdown)
            vrs = (fmi3ValueReference * n)(*[c.valueReference for c in countdown])
            intervals, qualifiers = (fmi3Float64 * n)(), (fmi3IntervalQualifier * n)()
            self._call("fmi3GetIntervalDecimal", self._fmu.getIntervalDecimal, vrs, intervals, qualifiers)
            for c, interval, q in zip(countdown, intervals, qualifiers):
                if int(q) == 2:  # fmi3IntervalChanged: the clock ticks interval after now
                    self._countdown[c.valueReference] = t + float(interval)
        if self._clock_update and self._out_clocks:
            values = self._call("fmi3GetClock", self._fmu.getClock, [c.valueReference for c in self._out_clocks])
            ticked |= np.array([bool(x) for x in values])
        del ctypes

    def _hit(self, t: float, u: Mapping[str, Any]) -> None:
        if self._fmu is None or self._last_t is None or t < self._last_t:
            self._start(t)
        for v in self._in_vars:
            if v.name in u:
                self._set(v, float(u[v.name]))
        ticked = np.zeros(len(self._out_clocks), dtype=bool)
        tol = 1e-9 * max(1.0, abs(t))
        done: set[int] = set()
        pending = True
        while pending:  # countdown clocks announced at this instant (interval 0) tick after what is due
            pending = False
            for clock in self._in_clocks:
                vr = clock.valueReference
                if vr in done:
                    continue
                due = self._due(clock, t) or (vr in self._countdown and self._countdown[vr] <= t + tol)
                if due:
                    self._countdown.pop(vr, None)
                    done.add(vr)
                    self._activate(clock, t, ticked)
                    pending = True
                    break  # re-scan from the highest priority: an activation may have made another clock due
        for k, v in enumerate(self._out_vars):
            self._values[k] = self._get(v)
        self._values[len(self._out_vars):] = ticked
        self._last_t = t

    def _calc(self, k: int):
        def calc(ctx: Any) -> float:
            t = float(ctx.t)
            if self._last_t is None or t != self._last_t:
                self._hit(t, ctx.u)
            return float(self._values[k])
        return calc

    def close(self) -> None:
        """Terminate and free the FMU instance (a new run instantiates it again)."""
        if self._fmu is not None:
            try:
                self._fmu.terminate()
            finally:
                self._fmu.freeInstance()
                self._fmu, self._last_t = None, None
