"""A co-simulation master for several FMUs (and native blocks) wired directly in one diagram.

:func:`cosimulate` steps every co-simulation FMU block of a diagram with its own communication
step (Jacobi or Gauss-Seidel order), extrapolates inputs per connection (constant or linear),
solves algebraic loops of direct-feedthrough outputs by fixed-point iteration with state
rollback, and optionally controls the communication step with rollback (:class:`StepControl`).
"""

from .control import StepControl
from .errors import CosimError, CosimLoopError, CosimStepError
from .master import cosimulate

__all__ = ["cosimulate", "StepControl", "CosimError", "CosimLoopError", "CosimStepError"]
