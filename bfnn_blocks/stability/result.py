"""The structured outcome of one stability check (:class:`CheckResult`) and helpers to fill it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["CheckResult", "KINDS", "worst_of"]

KINDS = ("property", "paper", "corrected", "assumption")
"""``property``: must hold for a correct model and implementation (a failure is an error of ours);
``paper``: a claim as the paper prints it (a failure is reported, not an error);
``corrected``: our corrected form of a paper claim that still rests on a hypothesis a run may violate
(the proof's ``K_r > |E_x|``, no jumps of V1 at node insertion); a failure is reported with the cause;
``assumption``: a hypothesis of the proof that a given run may or may not satisfy (reported)."""


@dataclass
class CheckResult:
    """One claim and what the machine found.

    Attributes
    ----------
    name : str
        Short identifier (``"skew_cartesian"``).
    claim : str
        The claim in words, with the equation number.
    kind : {"property", "paper", "corrected", "assumption"}
        See :data:`KINDS`.
    holds : bool
        Whether the claim holds on every point checked.
    margin : float
        Worst margin over the points checked, in the units of ``details["margin_units"]``;
        ``>= 0`` (or ``>= -tolerance``) where the claim holds, negative where it fails.
    where : dict
        Where the worst margin occurs (time [s], state, point index ...).
    details : dict
        Constants, tolerances, counts, the corrected form of a failed paper claim.
    """

    name: str
    claim: str
    kind: str
    holds: bool
    margin: float
    where: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            from blocks.errors import ParameterError
            raise ParameterError(f"kind must be one of {KINDS}, got {self.kind!r}", parameter="kind")
        self.holds = bool(self.holds)
        self.margin = float(self.margin)

    @property
    def is_error(self) -> bool:
        """A failed ``property``: the model or the implementation is wrong."""
        return self.kind == "property" and not self.holds

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "claim": self.claim, "kind": self.kind, "holds": self.holds,
                "margin": _jsonable(self.margin), "where": _jsonable(self.where),
                "details": _jsonable(self.details)}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if np.isfinite(f) else str(f)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def worst_of(margins: np.ndarray) -> tuple[float, int]:
    """``(min margin, index)`` of a margin array (NaN counts as the worst: -inf)."""
    m = np.asarray(margins, dtype=float).ravel()
    m = np.where(np.isnan(m), -np.inf, m)
    i = int(np.argmin(m))
    return float(m[i]), i
