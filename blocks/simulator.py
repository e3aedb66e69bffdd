"""``blocks.simulate``: one entry point for fixed-step, adaptive and fused runs.

Semantics
---------
* Sample times follow Simulink's rules (:class:`blocks.SampleTime`): a discrete
  block computes its outputs only at its hits ``offset + k period`` (the first
  at ``offset``) and holds them. At an instant, every output runs in the one
  sorted order (the hitting blocks' from this hit's inputs), then every due
  update, from the values of that pass; outputs are recomputed afterwards
  and the continuous integrator restarts.
* Events are zero crossings of a block's guard in the declared direction,
  located to ``event_tol`` by root finding. An event with a reset map or
  marked terminal ends the step at the event time (fixed-step solvers split
  the step there and return to their grid); an event without either is a
  witness: its time is recorded and the trajectory is not changed.
* Recorded samples are taken after the updates at their instant.
* A non-finite state stops the run with :class:`NonFiniteError` naming the
  block; a block function that raises stops it with :class:`BlockRuntimeError`.
  Either way the result so far is attached to the error as ``err.result``.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

from .context import Context
from .errors import ArgumentTypeError, SolverConfigError
from .keywords import reject_unknown_keywords
from .result import Result
from .solver_config import SolverConfig

__all__ = ["simulate"]


def _meaning(key: str) -> str:
    """The keyword a common name from other tools stands for (``tolerance``, ``step_size``, ``method``)."""
    k = key.lower()
    if "tol" in k:
        return (" Did you mean 'rtol' or 'atol' (tolerances of the adaptive solvers), or 'event_tol' "
                "(event location)?")
    if "step" in k or k in ("h", "dt_max", "hmax"):
        return (" Did you mean 'dt' (the step of the fixed-step solvers) or 'max_step' (the largest step of an "
                "adaptive solver)?")
    if k in ("method", "integrator", "scheme"):
        return " Did you mean 'solver'?"
    return ""


@reject_unknown_keywords(meaning=_meaning)
def simulate(diagram: Any, t_final: float, *, solver: str = "rk4", dt: float | None = None,
             rtol: float | None = None, atol: float | None = None, max_step: float | None = None,
             record: Sequence[str] | None = None, record_dt: float | None = None,
             record_states: bool = False, context: Context | None = None,
             params: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None,
             fused: bool = False, event_tol: float = 1e-12, progress: bool = False,
             max_steps: int | None = None, max_wall_time: float | None = None,
             config: SolverConfig | None = None) -> Result:
    """Simulate ``diagram`` from the context's time to ``t_final``.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    t_final : float
        End time [s].
    solver : str
        Integration method (see :class:`SolverConfig`): a fixed-step scheme of
        :data:`blocks.schemes.SCHEMES` (``"rk4"``, ``"euler"``, ``"heun"``, ...) or one of scipy's
        ``"rk45"``, ``"dop853"``, ``"radau"``, ``"bdf"``, ``"lsoda"``.
    dt : float, optional
        Fixed step [s] of the fixed-step schemes (default 1e-3). Rejected with an adaptive solver.
    rtol, atol, max_step : float, optional
        Adaptive-solver controls (defaults 1e-6, 1e-9, unbounded [s]). Rejected with a
        fixed-step solver, which would ignore them.
    record : list of str, optional
        Output port paths to keep (``"plant.y"``); default: every output.
        Only recorded signals cost memory.
    record_dt : float, optional
        Sample interval of the recording [s]. A long run recorded at every step can
        need more memory than the machine has: ``record_dt`` or ``record=`` bound it.
    record_states : bool
        Also keep the flat state vectors (``result.x``, ``result.z``).
    context : Context, optional
        Start from this context (time, states, parameters); default: the
        diagram's default context. It is not modified.
    params : dict, optional
        Parameter overrides ``{"plant.k": 2.0}`` applied to a copy of the context.
    inputs : dict, optional
        Values of top-level diagram inputs: constants or functions of time.
    fused : bool
        Run through one compiled CasADi function (fixed step only, symbolic blocks only).
    event_tol : float
        Event location tolerance [s].
    progress : bool
        Show a progress bar (tqdm) with the simulated time and the steps taken.
    max_steps : int, optional
        Stop with :class:`~blocks.errors.RunLimitError` after this many steps.
    max_wall_time : float, optional
        Stop with :class:`~blocks.errors.RunLimitError` after this much wall-clock time [s].
    config : SolverConfig, optional
        A complete configuration; overrides the solver keywords above.

    Returns
    -------
    Result
        Signals, times, events, final context, parameters and solver settings.

    Raises
    ------
    NonFiniteError, BlockRuntimeError, TerminalEventError, ZenoError, RunLimitError, SolverFailureError
        with ``.result`` holding what was computed.
    SimulationInterrupted
        on Ctrl-C (a ``KeyboardInterrupt``), with ``.result`` holding the run so far.
    UnknownKeywordError
        for a keyword ``simulate`` does not take, naming the closest one.
    """
    from .diagram import Diagram, DiagramBuilder
    if not isinstance(diagram, Diagram):
        if isinstance(diagram, DiagramBuilder):
            raise ArgumentTypeError("simulate() needs a built Diagram, got a DiagramBuilder: call build() on it "
                                    "first (d = builder.build(); blocks.simulate(d, ...))")
        raise ArgumentTypeError(f"simulate() needs a Diagram, got {type(diagram).__name__}: add the block(s) to a "
                                f"DiagramBuilder and call build()")
    t_final = _time_argument(t_final)
    cfg = config or SolverConfig(solver=solver, dt=dt, rtol=rtol, atol=atol, max_step=max_step,
                                 record_dt=record_dt, event_tol=event_tol, fused=fused, max_steps=max_steps,
                                 max_wall_time=max_wall_time)
    ctx = (context.copy() if context is not None else Context.default(diagram))
    if context is not None and context.diagram is not diagram:
        raise SolverConfigError("the context was created for another diagram", parameter="context")
    for path, value in (params or {}).items():
        ctx.set_parameter(path, value, reset_states=context is None)
    if params:
        ctx.check_parameters()
    if inputs:
        unknown = set(inputs) - set(diagram.input_ports)
        if unknown:
            from .errors import UnknownNameError, suggest
            name = sorted(unknown)[0]
            raise UnknownNameError(f"diagram has no input '{name}'" + suggest(name, diagram.input_ports)
                                   + f" (inputs: {sorted(diagram.input_ports) or 'none'})", port=name)
    if not t_final >= ctx.t:
        raise SolverConfigError(f"t_final ({t_final}) is before the start time ({ctx.t})", parameter="t_final")
    if cfg.fused:
        from .compiled.fused import simulate_fused
        return simulate_fused(diagram, ctx, t_final, cfg, record, record_states, inputs, progress)
    from .sim.adaptive import Adaptive
    from .sim.fixed_step import FixedStep
    runner = FixedStep if cfg.fixed_step else Adaptive
    return runner(diagram, ctx, t_final, cfg, record, record_states, inputs, progress).run()




def _time_argument(t_final: Any) -> float:
    """``t_final`` as a finite float, or a typed error saying what to pass."""
    try:
        value = float(t_final)
    except (TypeError, ValueError):
        raise SolverConfigError(f"t_final must be a number of seconds, got {t_final!r}", parameter="t_final") from None
    if math.isnan(value):
        raise SolverConfigError("t_final is nan: give the end time of the run in seconds", parameter="t_final")
    if math.isinf(value):
        raise SolverConfigError(f"t_final is {value}: a run needs a finite end time [s]; to run until something "
                                f"happens, give a generous t_final and a terminal event "
                                f"(declare_event(..., terminal=True))", parameter="t_final")
    return value
