"""``blocks.simulate``: one entry point for fixed-step, adaptive and fused runs.

Semantics
---------
* Periodic discrete updates fire at ``offset + k period``, the first at
  ``offset`` (0 by default, so at the start time). All updates due at one
  instant see the values from before any of them; outputs are recomputed
  afterwards and the continuous integrator restarts.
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

from typing import Any, Sequence

from .context import Context
from .errors import SolverConfigError
from .result import Result
from .solver_config import SolverConfig

__all__ = ["simulate"]


def simulate(diagram: Any, t_final: float, *, solver: str = "rk4", dt: float | None = None,
             rtol: float = 1e-6, atol: float = 1e-9, max_step: float = float("inf"),
             record: Sequence[str] | None = None, record_dt: float | None = None,
             record_states: bool = False, context: Context | None = None,
             params: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None,
             fused: bool = False, event_tol: float = 1e-12, progress: bool = False,
             config: SolverConfig | None = None) -> Result:
    """Simulate ``diagram`` from the context's time to ``t_final``.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    t_final : float
        End time [s].
    solver : {"rk4", "euler", "rk45", "dop853", "radau", "bdf", "lsoda"}
        Integration method (see :class:`SolverConfig`).
    dt : float, optional
        Fixed step [s] (fixed-step solvers; default 1e-3).
    rtol, atol, max_step : float
        Adaptive-solver controls.
    record : list of str, optional
        Output port paths to keep (``"plant.y"``); default: every output.
        Only recorded signals cost memory.
    record_dt : float, optional
        Sample interval of the recording [s].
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
        Show a progress bar (tqdm).
    config : SolverConfig, optional
        A complete configuration; overrides the solver keywords above.

    Returns
    -------
    Result
        Signals, times, events, final context, parameters and solver settings.

    Raises
    ------
    NonFiniteError, BlockRuntimeError, TerminalEventError
        with ``.result`` holding what was computed.
    """
    cfg = config or SolverConfig(solver=solver, dt=dt, rtol=rtol, atol=atol, max_step=max_step,
                                 record_dt=record_dt, event_tol=event_tol, fused=fused)
    ctx = (context.copy() if context is not None else Context.default(diagram))
    if context is not None and context.diagram is not diagram:
        raise SolverConfigError("the context was created for another diagram", parameter="context")
    for path, value in (params or {}).items():
        ctx.set_parameter(path, value, _reinit=context is None)
    if params:
        ctx.check_parameters()
    if inputs:
        unknown = set(inputs) - set(diagram.input_ports)
        if unknown:
            from .errors import UnknownNameError, suggest
            name = sorted(unknown)[0]
            raise UnknownNameError(f"diagram has no input '{name}'" + suggest(name, diagram.input_ports)
                                   + f" (inputs: {sorted(diagram.input_ports) or 'none'})", port=name)
    t_final = float(t_final)
    if not t_final >= ctx.t:
        raise SolverConfigError(f"t_final ({t_final}) is before the start time ({ctx.t})", parameter="t_final")
    if cfg.fused:
        from .compiled.fused import simulate_fused
        return simulate_fused(diagram, ctx, t_final, cfg, record, record_states, inputs, progress)
    from .sim.adaptive import Adaptive
    from .sim.fixed_step import FixedStep
    runner = FixedStep if cfg.fixed_step else Adaptive
    return runner(diagram, ctx, t_final, cfg, record, record_states, inputs, progress).run()


