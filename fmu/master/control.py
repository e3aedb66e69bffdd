"""Step-size control of the co-simulation master (:class:`StepControl`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import CosimError

__all__ = ["StepControl", "ESTIMATES"]

ESTIMATES = ("extrapolation", "doubling")


@dataclass(frozen=True)
class StepControl:
    """Communication-step control with rollback (FMU state get/set), as OMSimulator and libcosim's ECCO do.

    After each trial step the master estimates the coupling error; a step whose error exceeds the
    tolerance is rolled back (every unit restored to its state at the step's start) and retried
    with a smaller step, an accepted one sets the next step from the same estimate.

    Parameters
    ----------
    rtol : float
        Relative tolerance on the coupling signals (FMU inputs and outputs).
    atol : float
        Absolute tolerance on them [the signals' units].
    estimate : {"extrapolation", "doubling"}
        ``"extrapolation"``: the difference, at the end of the step, between the extrapolated
        input each unit was given and the value its source actually reached (OMSimulator's
        estimate; costs nothing extra). ``"doubling"``: the step repeated as two half steps from
        the restored state, the outputs compared (Richardson); the half-step result is kept.
    initial : float, optional
        First step [s]; default: the smallest communication step of the FMU blocks.
    h_min : float
        Smallest step [s]; below it the run stops with :class:`~fmu.master.errors.CosimStepError`.
    h_max : float
        Largest step [s].
    safety : float
        Factor on the step the error estimate proposes (0 < safety <= 1).
    grow : float
        Largest growth of the step from one step to the next (> 1).

    Examples
    --------
    >>> from fmu import StepControl
    >>> StepControl(rtol=1e-4, atol=1e-6).estimate
    'extrapolation'
    """

    rtol: float = 1e-4
    atol: float = 1e-6
    estimate: str = "extrapolation"
    initial: float | None = None
    h_min: float = 1e-9
    h_max: float = math.inf
    safety: float = 0.9
    grow: float = 2.0

    def __post_init__(self) -> None:
        if self.estimate not in ESTIMATES:
            raise CosimError(f"StepControl: estimate must be one of {ESTIMATES}, got {self.estimate!r}",
                             parameter="estimate")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise CosimError(f"StepControl: {name} must be a finite number >= 0, got {v!r}", parameter=name)
        if self.rtol == 0 and self.atol == 0:
            raise CosimError("StepControl: rtol and atol are both 0; give a tolerance > 0", parameter="rtol")
        if self.initial is not None and not (self.initial > 0 and math.isfinite(self.initial)):
            raise CosimError(f"StepControl: initial must be a finite step > 0, got {self.initial!r}",
                             parameter="initial")
        if not (0 < self.h_min <= self.h_max):
            raise CosimError(f"StepControl: need 0 < h_min <= h_max, got h_min={self.h_min!r}, h_max={self.h_max!r}",
                             parameter="h_min")
        if not (0 < self.safety <= 1):
            raise CosimError(f"StepControl: safety must be in (0, 1], got {self.safety!r}", parameter="safety")
        if not (self.grow > 1):
            raise CosimError(f"StepControl: grow must be > 1, got {self.grow!r}", parameter="grow")

    def next_step(self, h: float, err: float, order: int) -> float:
        """The step to try after one of size ``h`` (the usual controller ``h (safety / err)^(1/order)``, bounded).

        Parameters
        ----------
        h : float
            The step just taken or rejected [s].
        err : float
            Its error estimate scaled by the tolerance (1 = at tolerance).
        order : int
            The estimate grows as ``h**order``.

        Returns
        -------
        float
            The next step [s], at most ``h_max`` and ``grow`` times ``h``, at least ``h / 5``.
        """
        if err <= 0 or not math.isfinite(err):
            fac = self.grow if err <= 0 else 0.2
        else:
            fac = min(self.grow, max(0.2, self.safety * err ** (-1.0 / order)))
        return min(self.h_max, h * fac)
