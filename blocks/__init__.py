"""blocks: a block-diagram engine with declared ports, a simulator-owned context and a symbolic path."""

from . import backend, errors
from .block import (ALL, Block, EventSpec, InputPort, LocalContext, OutputPort, ParameterSpec,
                    PeriodicUpdateSpec, finite, nonnegative, positive, positive_definite)

__all__ = [
    "backend", "errors", "ALL", "Block", "EventSpec", "InputPort", "LocalContext", "OutputPort",
    "ParameterSpec", "PeriodicUpdateSpec", "finite", "nonnegative", "positive", "positive_definite",
]
