"""The fused simulation path: the whole fixed-step loop compiled to C, one run from a context.

The step of :func:`blocks.symbolic.fuse`'s closed loop (:func:`blocks.symbolic.step.step_function`:
discrete updates due at the step's start, then one step of a fixed-step scheme of :mod:`blocks.schemes`) is generated as C by
CasADi and compiled, with a plain C loop over the steps, into the scalar kernel of
:mod:`blocks.compiled.kernel`, run by :mod:`blocks.compiled.kernel_runs`; the library is cached on disk
under a hash of the source, so a second run (another process, another parameter set) only loads it. Parameters are inputs of the compiled
code: a new value needs no recompilation (what depends on parameters alone is computed once per
run). Only the recorded signals are computed.

Differences from the interpreted path (documented, tested):
* events with a reset map are not supported (:class:`SymbolicUnsupportedError`);
* terminal events and non-finite states are detected at step resolution; witness events are
  located by linear interpolation of the guard between steps;
* update periods must lie on the step grid.

What is the same: ``record_dt`` keeps the interpreted fixed-step driver's samples (the grid
``t0 + k record_dt`` and the final instant; every step is still computed), ``max_steps`` and
``max_wall_time`` stop the run with :class:`~blocks.errors.RunLimitError` and the result so far.
"""

from __future__ import annotations

import time as _time

from ..errors import SymbolicUnsupportedError
from ..result import Result

__all__ = ["simulate_fused"]


def simulate_fused(diagram, ctx, t_final, cfg, record, record_states, inputs, progress) -> Result:
    """Run the fused path (called by :func:`blocks.simulate` with ``fused=True``)."""
    from .kernel import batch_kernel
    from .kernel_runs import run_context
    if inputs:
        bad = [k for k, v in inputs.items() if callable(v)]
        if bad:
            raise SymbolicUnsupportedError(f"diagram input '{bad[0]}' is a function of time; the fused path takes "
                                           f"constant inputs (use a source block inside the diagram)", port=bad[0])
        ctx.inputs.update(inputs)
    started = _time.perf_counter()
    kernel = batch_kernel(diagram, cfg.solver, record, simd=False)
    res = run_context(kernel, diagram, ctx, t_final, cfg, record_states=record_states, progress=bool(progress))
    out = res.result if isinstance(res, BaseException) else res  # an error (or Ctrl-C) carries the run so far
    out.stats["wall_time_s"] = _time.perf_counter() - started
    out.stats["setup_s"] = out.stats["wall_time_s"] - out.stats["run_s"]  # fusion, compile or load, assembly
    if isinstance(res, BaseException):
        raise res
    return res
