"""blocks: a block-diagram engine with declared ports, a simulator-owned context and a symbolic path.

Typical use: a double integrator under state feedback, ``u = -2 x1 - 3 x2``, whose exact solution is
``x1(t) = 2 e^-t - e^-2t``:

>>> import numpy as np, control as ct, blocks
>>> from blocks import library as L
>>> b = blocks.DiagramBuilder()
>>> plant = b.add(L.StateSpace(ct.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1))),
...                            x0=[1.0, 0.0], name="plant"))
>>> k = b.add(L.Gain(-np.array([[2.0, 3.0]]), name="k"))
>>> b.connect("plant.y", "k.u"); b.connect("k.y", "plant.u")
>>> res = blocks.simulate(b.build(), 2.0, solver="rk45", rtol=1e-10, atol=1e-12)
>>> print(f"{res['plant.y'][-1, 0]:.9f} {2 * np.exp(-2.0) - np.exp(-4.0):.9f}")
0.252354928 0.252354928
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
from .specs import SampleTime
from .sweeps.run import SweepTable, sweep
from .compiled.run import batch_simulate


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
    "SampleTime",
]
