"""The CasADi path: a whole diagram fused into one symbolic system (:mod:`.fusion`), its linearization,
Lie derivatives of Lyapunov functions (:mod:`.lyapunov`) and the one-step map that the compiled
paths run (:mod:`.step`)."""

from .fusion import FusedSystem, fuse, lie_derivative, linearize

__all__ = ["FusedSystem", "fuse", "lie_derivative", "linearize"]
