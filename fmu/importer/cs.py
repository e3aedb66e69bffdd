"""A co-simulation FMU as a discrete block: one ``doStep`` per communication step."""

from __future__ import annotations

import math
import os
from typing import Any, Mapping, Sequence

import numpy as np

from blocks import SampleTime

from .errors import FMUImportError, FMUTerminatedError
from .fast import StepIO, supports
from .archive import FMUArchive
from .base import FMUBlockBase

__all__ = ["CoSimulationFMUBlock", "NO_STOP"]

#: Discrete-state value meaning "the FMU has not ended the simulation".
NO_STOP = 1e300


class CoSimulationFMUBlock(FMUBlockBase):
    """A co-simulation FMU stepped by the diagram with communication step ``h``.

    The block is numeric-only (``symbolic = False``) and discrete, with sample time ``(h, 0)``:
    its outputs are computed at the communication points ``t_k = k h`` and held between them,
    and its update at ``t_k`` advances the FMU by one ``doStep``. The outputs have no direct
    feedthrough, so they never close an algebraic loop.

    Timing, as FMPy's ``simulate_fmu``, OMSimulator and libcosim report it:

    * at ``t_k`` (the recorded sample included) and until ``t_{k+1}``, the output ports show
      ``y_FMU(t_k)``, the outputs the FMU reported at the communication point ``t_k`` (after the
      ``doStep`` that ended there; at ``t_0`` after initialization, read once the inputs
      ``u(t_0)`` are set, as ``simulate_fmu`` sets them before initializing). So
      ``result["fmu.y"][k] == simulate_fmu(...)["y"][k]`` on the same grid, and every block
      downstream, continuous ones included, sees the FMU's output behind a zero-order hold
      (an RK4 stage at ``t_{k+1}`` still reads ``y_FMU(t_k)``, as it reads any discrete block's
      held output before that block's hit);
    * the update at ``t_k`` writes the inputs ``u(t_k)`` (the values of this hit, after the
      outputs of every block at ``t_k``), calls ``doStep(t_k, h)`` and keeps the outputs the FMU
      reports at the end of the step, ``y_FMU(t_{k+1})``, in its discrete state for the hit at
      ``t_{k+1}``.

    Hence blocks updated at the communication points (other FMUs, discrete controllers, a
    native feedback feeding the FMU) see the sequence of a Jacobi master loop:
    ``u(t_k) = C(y_FMU(t_k))``.

    An FMU that ends the simulation itself in ``doStep`` (FMI 2: status Discard with
    ``fmi2Terminated`` true; FMI 3: ``terminateSimulation``) ends the run at its last successful
    time ``t_s``, as ``simulate_fmu`` does: the block's stop time (``declare_stop_time``,
    named ``terminated``) is ``t_s``, the result has status ``"terminated"`` and its last sample,
    at ``t_s``, shows the FMU's outputs at ``t_s``. A Discard without ``fmi2Terminated`` is an
    :class:`~fmu.importer.errors.FMUCallError`.

    Discrete state ``z`` (shape ``(ny + 1,)``): ``[y_FMU(t_{k+1}), t_s]`` (``t_s`` =
    :data:`NO_STOP` while the FMU runs); the outputs held since ``t_k`` are the diagram's
    held outputs of the block (part of the context's ``z`` too).

    Parameters
    ----------
    path : str, os.PathLike or FMUArchive
        The ``.fmu`` file, or an archive :func:`fmu.importer.archive.open_archive` opened.
    name, parameters, outputs, start_values, input_defaults, tolerance, validate, debug_logging
        See :func:`fmu.load_fmu`.
    kind : {"cs"}, optional
        Only ``"cs"`` (or None).
    step : float, optional
        Communication step h [s]; default: the FMU's ``DefaultExperiment stepSize``.
    **unknown
        Rejected with a suggestion.

    Notes
    -----
    A run that starts at the time the previous one ended (continuation with
    :meth:`~fmu.importer.base.FMUBlockBase.set_state` and the previous ``result.context``) does not repeat the
    step the previous run already took at that instant. The FMU's step size on the grid is
    ``t_{k+1} - t_k`` (computed as ``(k + 1) h - t_k``), as in ``simulate_fmu``.
    """

    def __init__(self, path: str | os.PathLike | FMUArchive, *, name: str | None = None, kind: str | None = None,
                 step: float | None = None, parameters: Sequence[str] | None = None,
                 outputs: Sequence[str] | None = None, start_values: Mapping[str, Any] | None = None,
                 input_defaults: bool = False, tolerance: float | None = None, validate: bool = True,
                 debug_logging: bool = False, **unknown: Any) -> None:
        self._setup(path, "cs" if kind is None else kind, name=name, parameters=parameters, outputs=outputs,
                    start_values=start_values, input_defaults=input_defaults, tolerance=tolerance,
                    validate=validate, debug_logging=debug_logging, unknown=unknown)
        self._rebuild = dict(kind=kind, step=step, parameters=parameters, outputs=outputs, start_values=start_values,
                             input_defaults=input_defaults, tolerance=tolerance, validate=validate,
                             debug_logging=debug_logging)  # what a pickled block is rebuilt from
        if self.kind != "cs":
            raise FMUImportError(f"CoSimulationFMUBlock needs kind='cs', got {kind!r}; use fmu.FMUBlock(..., "
                                 f"kind='me') for model exchange.", path=self.archive.path, block=self.name)
        self.step = self._step_size(step)
        ny = self._out_acc.size
        self._ny = ny
        self.declare_sample_time(SampleTime.discrete(self.step, 0.0))
        self.declare_discrete_state((ny + 1,), initial=self._initial_z)
        for g in self.output_groups:
            sl = self._out_slices[g.name]
            self.declare_output(g.name, g.shape, self._make_output(sl, g.shape), feedthrough=(),
                                initial=self._make_initial(sl, g.shape))
        self.declare_update(self._update)
        self.declare_stop_time(lambda ctx: ctx.z[ny], name="terminated")
        self._stopped_at: float | None = None
        self._io: StepIO | None = None
        self._z = np.empty(ny + 1)  # the update's result (the engine copies it into the context)
        self._y0 = np.empty(ny)  # y(t_0) with u(t_0) applied, read at the first hit
        self._t_fmu = 0.0
        self._fresh_run = True
        self._first_step = False
        self._y0_read = False
        self._input_names = list(self._in_acc)

    def _step_size(self, step: float | None) -> float:
        if step is None:
            de = self.archive.md.defaultExperiment
            if de is None or de.stepSize in (None, ""):
                raise FMUImportError(f"block '{self.name}': '{self.archive.path}' declares no DefaultExperiment "
                                     f"stepSize; give the communication step, e.g. FMUBlock(path, step=1e-3).",
                                     path=self.archive.path, block=self.name, parameter="step")
            step = float(de.stepSize)
        h = float(step)
        if not (h > 0 and math.isfinite(h)):
            raise FMUImportError(f"block '{self.name}': communication step must be a finite number > 0, got "
                                 f"{step!r}", path=self.archive.path, block=self.name, parameter="step")
        return h

    def _initial_z(self, p: Mapping[str, Any]) -> np.ndarray:
        return np.concatenate([self._initial_values(p), [NO_STOP]])

    def _make_initial(self, sl: slice, shape: tuple[int, ...]):
        """Held output before the first hit: the outputs after initialization (with the run's parameters)."""
        def initial(p):
            return np.asarray(self._initial_values(p), dtype=float)[sl].reshape(shape)
        return initial

    def _make_output(self, sl: slice, shape: tuple[int, ...]):
        """Port calc at a hit ``t_k``: ``y_FMU(t_k)``, kept in ``z`` by the update at ``t_{k-1}``."""
        if shape == ():
            i = sl.start

            def calc(ctx):
                if self._first_step:
                    return float(self._first_outputs(ctx)[i])
                return ctx.z[i]
        elif len(shape) == 1:  # a slice of z is already of the port's shape
            def calc(ctx):
                if self._first_step:
                    return self._first_outputs(ctx)[sl].copy()
                return ctx.z[sl]
        else:
            def calc(ctx):
                if self._first_step:
                    return self._first_outputs(ctx)[sl].reshape(shape)
                return ctx.z[sl].reshape(shape)
        return calc

    def _first_outputs(self, ctx: Any) -> np.ndarray:
        """``y_FMU(t_0)`` once the inputs ``u(t_0)`` are set (as simulate_fmu sets them before initializing)."""
        if not self._y0_read:
            fmu = self._inst.fmu
            t = float(ctx.t)
            u = ctx.u
            if all(name in u for name in self._input_names):  # the first check of a run may come before them
                io = self._io
                if io is not None:
                    self._check(io.set_inputs(u), io.set_function, t)
                else:
                    for name in self._input_names:
                        self._guard(self._in_acc[name].set, fmu, u[name], what=f"set input '{name}'", time=t)
                self._y0_read = True
            self._y0[:] = self._read_outputs(fmu, t)
        return self._y0

    # ------------------------------------------------------------------ FMU work
    def _after_initialization(self, fmu: Any, t0: float) -> None:
        self._t_fmu = t0
        self._fresh_run = True
        self._first_step = True
        self._y0_read = False
        self._stopped_at = None
        self._io = self._make_io(fmu)

    def _make_io(self, fmu: Any) -> StepIO | None:
        """Direct C calls for the step loop when every input and output is Real / Float64."""
        ins = [(g.name, g.shape, g.variables) for g in self.input_groups]
        outs = [v for g in self.output_groups for v in g.variables]
        if not supports([v for _, _, vs in ins for v in vs] + outs, self.fmi_major):
            return None
        return StepIO(fmu, self.fmi_major, ins, outs, out=self._z[:self._ny])  # outputs land in the new state

    def _read_initial(self) -> np.ndarray:
        return self._guard(self._out_acc.get, self._inst.fmu, what="get outputs", time=0.0)

    def _after_restore(self) -> None:
        self._fresh_run = True
        self._first_step = False

    def _clock(self) -> float:
        return float(self._t_fmu)

    def _set_clock(self, value: float) -> None:
        self._t_fmu = float(value)

    def _do_step(self, fmu: Any, t: float, h: float) -> float | None:
        """``doStep(t, h)``; None, or the time at which the FMU ended the simulation itself."""
        from fmpy.fmi1 import FMICallException

        if self._stopped_at is not None:
            raise FMUTerminatedError(f"block '{self.name}': '{self.archive.path}' ended the simulation at "
                                     f"t = {self._stopped_at:.9g} s and cannot step on; start a new run.",
                                     path=self.archive.path, block=self.name)
        if self._io is not None:
            status, term, last = self._io.do_step(t, h)
            return self._step_outcome(fmu, t, status, term, last)
        status, term, last, exc = 0, False, t + h, None
        try:
            res = fmu.doStep(t, h)
            if self.fmi_major == 3 and res is not None:
                term, last = bool(res[1]), float(res[3])
        except FMICallException as e:
            status, exc = int(e.status), e
        return self._step_outcome(fmu, t, status, term, last, exc)

    def _step_outcome(self, fmu: Any, t: float, status: int, term: bool, last: float,
                      exc: BaseException | None = None) -> float | None:
        """None after a step that went well, the FMU's last time if it ended the simulation; else raise."""
        if status > 1:  # Discard, Error, Fatal
            if status == 2 and self.fmi_major == 2:  # ended by the FMU (fmi2Terminated), or a step it rejects
                t_last = self._fmi2_terminated(fmu)
                if t_last is not None:
                    self._stopped_at = t_last
                    return t_last
            self._check(status, f"fmi{self.fmi_major}DoStep", t, exc)
        if term:
            self._stopped_at = last
            return last
        return None

    @staticmethod
    def _fmi2_terminated(fmu: Any) -> float | None:
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        try:
            if fmu.getBooleanStatus(fmi2Terminated):
                return float(fmu.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:  # an FMU without the status functions did not terminate
            pass
        return None

    def _check(self, status: int, what: str, t: float, exc: BaseException | None = None) -> None:
        """Raise the typed error of a failing status (Discard, Error, Fatal) of FMI function ``what``."""
        if status > 1:
            from fmpy.fmi1 import FMICallException
            raise self._inst.error(exc or FMICallException(function=what, status=status), what, t)

    def _update(self, ctx: Any) -> np.ndarray:
        """Write u(t_k), doStep(t_k, h); new state [y_FMU(t_{k+1}), t_s]."""
        io = self._io
        if io is None or self._fresh_run or self._first_step:
            return self._update_general(ctx)
        t = ctx.t
        if t != self._t_fmu:  # not where the last step ended (exactly, as the grid computes both): the checks
            return self._update_general(ctx)
        t_next = (round(t / self.step) + 1) * self.step
        # the step loop's usual case in as few Python operations as it takes: this is the coupling's cost
        status = io.set_inputs(ctx.u)
        if status > 1:
            self._check(status, io.set_function, t)
        status, term, last = io.do_step(t, t_next - t)
        t_stop = self._step_outcome(self._inst.fmu, t, status, term, last) if status > 1 or term else None
        return self._finish(self._z, t, t_next, t_stop)

    def _update_general(self, ctx: Any) -> np.ndarray:
        """The update in every case: fresh and continued runs, the first step, off-grid times, other types."""
        t = float(ctx.t)
        h = self.step
        k = round(t / h)
        t_next = (k + 1) * h
        if abs(k * h - t) > 1e-9 * max(1.0, abs(t)):  # an off-grid start: step to the next grid point
            t_next = (math.floor(t / h) + 1) * h
        tol = 1e-9 * max(1.0, abs(t))
        fresh, self._fresh_run = self._fresh_run, False
        if fresh and abs(self._t_fmu - t_next) <= tol:
            return np.array(ctx.z, dtype=float, copy=True)  # this step was taken at the end of the previous run
        if abs(self._t_fmu - t) > tol:
            why = ("a co-simulation FMU cannot go back in time: restore an earlier state with set_state()"
                   if self._t_fmu > t else
                   f"the run started off the communication grid: start at a multiple of h = {h:g} s")
            raise FMUImportError(f"block '{self.name}': the FMU is at t = {self._t_fmu:.9g} s but the diagram "
                                 f"asks for a step from t = {t:.9g} s; {why}.", path=self.archive.path,
                                 block=self.name)
        fmu = self._inst.fmu
        io = self._io
        if io is not None:
            self._check(io.set_inputs(ctx.u), io.set_function, t)
        else:
            for name in self._input_names:
                self._guard(self._in_acc[name].set, fmu, ctx.u[name], what=f"set input '{name}'", time=t)
        self._first_step = False
        return self._finish(self._z, t, t_next, self._do_step(fmu, t, t_next - t))

    def _finish(self, z: np.ndarray, t: float, t_next: float, t_stop: float | None) -> np.ndarray:
        """The new state after the step from ``t``: the outputs at its end (or where the FMU stopped), the stop time."""
        ny = self._ny
        if t_stop is not None:  # the FMU ended the simulation at t_stop: the run ends there with these outputs
            t_next = t_stop
            z[ny] = t_stop
        else:
            z[ny] = NO_STOP
        self._t_fmu = t_next
        io = self._io
        if io is not None:  # StepIO reads into z[:ny]
            status = io.get_outputs()
            if status > 1:
                self._check(status, io.get_function, t_next)
        else:
            z[:ny] = self._read_outputs(self._inst.fmu, t_next)
        return z

    def _read_outputs(self, fmu: Any, t: float) -> np.ndarray:
        io = self._io
        if io is None:
            return self._guard(self._out_acc.get, fmu, what="get outputs", time=t)
        self._check(io.get_outputs(), io.get_function, t)
        return io.y.copy()
