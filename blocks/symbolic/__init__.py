"""The CasADi path: a whole diagram fused into one symbolic system (:mod:`.fusion`), its linearization,
Lie derivatives of Lyapunov functions (:mod:`.lyapunov`) and the one-step map that the compiled
paths run (:mod:`.step`)."""

from ..backend import require_casadi

require_casadi("blocks.symbolic (fuse, linearize, trim, lie_derivative, FMU export)")

from .fusion import FusedSystem, fuse
from .lyapunov import lie_derivative
from .linearization import linearize, loop_transfer
from .trim import OperatingPoint, trim
from .frequency import frequency_response

__all__ = ["FusedSystem", "fuse", "lie_derivative", "linearize", "loop_transfer", "OperatingPoint", "trim",
           "frequency_response"]
