"""bfnn_blocks: the broad fuzzy neural impedance controller of the paper as reusable blocks.

Blocks: :class:`TwoLinkArm` (plant, Table I), :class:`Wall` (32),
:class:`DesiredTrajectory` (33), :class:`FixedTarget`,
:class:`ImpedanceReference` (5), :class:`BLFVirtualControl` (15)-(20),
:class:`InertiaEstimator`, :class:`CoriolisEstimator`,
:class:`GravityEstimator` (10)-(14), (22), (26), :class:`ControlLaw` (21).
Pure model functions in :mod:`bfnn_blocks.arm_model`, BLF functions in
:mod:`bfnn_blocks.blf`, network functions in :mod:`bfnn_blocks.bfnn`.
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
