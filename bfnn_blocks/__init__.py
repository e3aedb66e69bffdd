"""bfnn_blocks: the broad fuzzy neural impedance controller of the paper as reusable blocks.

Blocks: :class:`TwoLinkArm` (plant, Table I), :class:`Wall` (32),
:class:`DesiredTrajectory` (33), :class:`FixedTarget`,
:class:`ImpedanceReference` (5), :class:`BLFVirtualControl` (15)-(20),
:class:`InertiaEstimator`, :class:`CoriolisEstimator`,
:class:`GravityEstimator` (10)-(14), (22), (26), :class:`ControlLaw` (21).
Pure model functions in :mod:`bfnn_blocks.arm_model`, BLF functions in
:mod:`bfnn_blocks.blf`, network functions in :mod:`bfnn_blocks.bfnn`;
:func:`paper_diagram` builds the closed loop of Section IV.

Every block function evaluates on numpy and on CasADi SX (``symbolic = True``),
so the closed loop fuses, linearizes and exports. Design decisions, each
documented where it is made:

* eq. (3) as corrected: ``C_x = J^-T (C - D J^-1 Jdot) J^-1`` (:mod:`.arm_model`);
* the controller tracks the compliant reference x_r of the admittance (5)
  ``D_m (xddot_r - xddot_d) + C_m (xdot_r - xdot_d) + G_m (x_r - x_d) = -f_e``,
  giving the static contact force ``G_m k_w (x_d - x_w)/(G_m + k_w)`` (:mod:`.impedance`);
* eq. (12): a new node sits at the current input with weight equal to the
  current output, so the estimate is continuous in time at insertion; the
  capacity is fixed (``N_max``), overflow raises :class:`NodeCapacityError`
  unless ``capacity_policy="saturate"`` (:mod:`.bfnn`, :mod:`.estimator`);
* adaptive law (26) in index form ``d/dt W_j = -Gamma (vartheta_j vec(z2 a^T) + delta W_j)``,
  which cancels the coupling term of (25) exactly (:mod:`.estimator`);
* phi of (20) as ``(z/2) sinc(pi z^2/mu^2)`` with a series near 0 (:mod:`.blf`).
"""

from . import arm_model, bfnn, blf
from .arm import PAPER_Q0, TwoLinkArm
from .blf import BLFVirtualControl
from .control_law import ControlLaw
from .errors import NodeCapacityError
from .estimator import BFNNEstimator, CoriolisEstimator, GravityEstimator, InertiaEstimator
from .impedance import ImpedanceReference
from .trajectory import DesiredTrajectory, FixedTarget
from .wall import Wall

__all__ = [
    "arm_model", "bfnn", "blf", "PAPER_Q0", "TwoLinkArm", "BLFVirtualControl", "ControlLaw",
    "NodeCapacityError", "BFNNEstimator", "CoriolisEstimator", "GravityEstimator", "InertiaEstimator",
    "ImpedanceReference", "DesiredTrajectory", "FixedTarget", "Wall",
]
from .diagram import PAPER_DEFAULTS, paper_diagram  # noqa: E402

__all__ += ["PAPER_DEFAULTS", "paper_diagram"]
