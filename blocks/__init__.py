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


from .symbolic.fusion import fuse, lie_derivative, linearize
from .sweeps.run import SweepTable, sweep
from .compiled.kernel import batch_simulate


def __getattr__(name):  # parts that import heavier dependencies load on first use
    import importlib
    if name == "library":
        return importlib.import_module(".library", __name__)
    raise AttributeError(f"module 'blocks' has no attribute '{name}'")


__all__ = [
    "backend", "errors", "ALL", "Block", "EventSpec", "InputPort", "LocalContext", "OutputPort",
    "ParameterSpec", "PeriodicUpdateSpec", "finite", "nonnegative", "positive", "positive_definite",
    "Context", "Connection", "Diagram", "DiagramBuilder", "EventRecord", "Result", "simulate", "SolverConfig",
    "library", "linearize", "fuse", "lie_derivative", "sweep", "SweepTable", "batch_simulate",
]
