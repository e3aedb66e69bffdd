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

CasADi is a dependency of the package, but the interpreted engine does not need it: without
CasADi, ``import blocks``, ``blocks.library`` and ``blocks.simulate`` (``fused=False``) work, and
the symbolic and compiled parts (``fuse``, ``linearize``, ``lie_derivative``, ``batch_simulate``,
``simulate(..., fused=True)``, ``blocks.symbolic``, ``blocks.compiled``) raise an ``ImportError``
that says so and how to install it. They are loaded on first use.
"""

from importlib import metadata as _metadata

from . import backend, errors

try:
    __version__: str = _metadata.version("bfnn-cosim")  # the installed distribution's, one number to keep
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"
from .block import (ALL, Block, EventSpec, InputPort, LocalContext, OutputPort, ParameterSpec,
                    PeriodicUpdateSpec, StopTimeSpec, finite, nonnegative, positive, positive_definite)
from .checks import reject_unknown
from .context import Context
from .diagram import Connection, Diagram, DiagramBuilder
from .result import EventRecord, Result
from .simulator import simulate
from .solver_config import SolverConfig
from .sweeps.executors import sweep
from .sweeps.table import SweepTable
from .specs import SampleTime

# parts that need CasADi (or heavier imports) load on first use
_LAZY = {"fuse": ".symbolic.fusion", "linearize": ".symbolic.linearization", "lie_derivative": ".symbolic.lyapunov",
         "batch_simulate": ".compiled.kernel_runs"}
_LAZY.update({"loop_transfer": ".symbolic.linearization", "trim": ".symbolic.trim", "OperatingPoint": ".symbolic.trim",
              "frequency_response": ".symbolic.frequency"})
_LAZY.update({"differentiable": ".optim.rollout", "estimate": ".optim.estimate", "Experiment": ".optim.estimate",
              "optimize": ".optim.optimize", "sensitivity": ".optim.sensitivity"})
_SUBPACKAGES = ("library", "symbolic", "compiled", "sweeps", "sim", "optim", "requirements")


def __getattr__(name):
    import importlib
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'blocks' has no attribute '{name}'")


__all__ = [
    "__version__", "backend", "errors", "ALL", "Block", "EventSpec", "InputPort", "LocalContext", "OutputPort",
    "ParameterSpec", "PeriodicUpdateSpec", "StopTimeSpec", "finite", "nonnegative", "positive", "positive_definite",
    "reject_unknown",
    "Context", "Connection", "Diagram", "DiagramBuilder", "EventRecord", "Result", "simulate", "SolverConfig",
    "library", "linearize", "fuse", "lie_derivative", "sweep", "SweepTable", "batch_simulate",
    "SampleTime",
    "loop_transfer", "trim", "OperatingPoint", "frequency_response",
    "differentiable", "estimate", "Experiment", "optimize", "sensitivity",
]
