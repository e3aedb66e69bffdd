"""The CasADi path: a whole diagram fused into one symbolic system (:mod:`.fusion`), its linearization,
Lie derivatives of Lyapunov functions (:mod:`.lyapunov`) and the one-step map that the compiled
paths run (:mod:`.step`)."""

from ..backend import require_casadi

require_casadi("blocks.symbolic (fuse, linearize, lie_derivative, FMU export)")

from .fusion import FusedSystem, fuse, linearize
from .lyapunov import lie_derivative

__all__ = ["FusedSystem", "fuse", "lie_derivative", "linearize"]
