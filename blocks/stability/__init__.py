"""Proofs of stability for a diagram's closed loop: verdicts, regions of attraction, counterexamples.

* :func:`check`: is ``Vdot < 0`` on the level set ``{0 < V <= rho}``? ``"proven"`` (interval
  branch-and-bound with outward rounding over the whole level set), ``"counterexample"`` (a state, confirmed
  with outward rounding, and a simulation from it) or ``"undecided"``.
* :func:`region_of_attraction`: the largest proven level of V (or of a searched V of higher even degree),
  the equilibria that bound it, its area beside a simulated estimate.
* :func:`evaluate`: any expression of the fused symbols at given states, in one call.

Methods, chosen from what the fused expression contains: sum-of-squares programs with the S-procedure
for polynomial loops (:mod:`.sos`, cvxpy with Clarabel), one condition per region for ``fmin``/``fmax``/
``fabs``/``if_else`` pieces, Taylor models with a rigorous remainder for smooth functions
(:mod:`.polynomial`), and for anything else and as the re-check of every SDP answer, interval
branch-and-bound (:mod:`.bnb`). An SDP's level counts only once branch-and-bound proves it at
``(1 - 1e-6) rho``.
"""

from ..backend import require_casadi

require_casadi("blocks.stability (check, region_of_attraction, evaluate)")

from .roa import RegionOfAttraction, region_of_attraction  # noqa: E402
from .system import evaluate  # noqa: E402
from .verdict import Counterexample, StabilityVerdict, check  # noqa: E402

__all__ = ["check", "region_of_attraction", "evaluate", "StabilityVerdict", "RegionOfAttraction", "Counterexample"]
