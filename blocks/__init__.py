"""blocks: a block-diagram engine with declared ports, a simulator-owned context and a symbolic path.

Typical use::

    import blocks
    from blocks import library as L
    b = blocks.DiagramBuilder()
    ...
    res = blocks.simulate(b.build(), 10.0, solver="rk45")
"""

from . import backend, errors
from .block import (ALL, Block, EventSpec, InputPort, LocalContext, OutputPort, ParameterSpec,
                    PeriodicUpdateSpec, finite, nonnegative, positive, positive_definite)
from .context import Context
from .diagram import Connection, Diagram, DiagramBuilder
from .result import EventRecord, Result
from .simulator import simulate
from .solver_config import SolverConfig


def __getattr__(name):  # heavy or optional parts load on first use
    if name == "library":
        from . import library
        return library
    if name in ("symbolic", "linearize", "fuse", "lyapunov"):
        from . import symbolic
        return symbolic if name == "symbolic" else getattr(symbolic, name)
    if name == "sweep":
        from .sweep import sweep
        return sweep
    raise AttributeError(f"module 'blocks' has no attribute '{name}'")


__all__ = [
    "backend", "errors", "ALL", "Block", "EventSpec", "InputPort", "LocalContext", "OutputPort",
    "ParameterSpec", "PeriodicUpdateSpec", "finite", "nonnegative", "positive", "positive_definite",
    "Context", "Connection", "Diagram", "DiagramBuilder", "EventRecord", "Result", "simulate", "SolverConfig",
    "library", "symbolic", "linearize", "fuse", "sweep",
]
