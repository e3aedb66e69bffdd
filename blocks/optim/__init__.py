"""Exact derivatives through a simulation: differentiable runs, estimation, optimization, sensitivities.

* :func:`differentiable` (:mod:`.rollout`): the fused path's fixed-step run as a CasADi function;
* :func:`estimate` (:mod:`.estimate`): parameters and initial states from measured signals;
* :func:`optimize` (:mod:`.optimize`): parameters that meet :mod:`blocks.requirements`;
* :func:`sensitivity` (:mod:`.sensitivity`): local (exact) and sampled global sensitivities.
"""

from .rollout import Rollout, SwitchingParameterWarning, differentiable
from .estimate import Estimate, Experiment, estimate
from .optimize import Design, optimize
from .sensitivity import GlobalSensitivity, LocalSensitivity, sensitivity

__all__ = ["Rollout", "SwitchingParameterWarning", "differentiable", "Estimate", "Experiment", "estimate", "Design",
           "optimize", "GlobalSensitivity", "LocalSensitivity", "sensitivity"]
