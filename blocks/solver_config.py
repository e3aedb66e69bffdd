"""One serialisable description of how a run is integrated."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from .errors import SolverConfigError, suggest

__all__ = ["SolverConfig", "FIXED_STEP", "ADAPTIVE"]

FIXED_STEP = ("euler", "rk4")
ADAPTIVE = ("rk45", "dop853", "radau", "bdf", "lsoda")
_SCIPY_NAMES = {"rk45": "RK45", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF", "lsoda": "LSODA"}


@dataclass(frozen=True)
class SolverConfig:
    """How to integrate a diagram.

    Parameters
    ----------
    solver : str
        ``"euler"`` or ``"rk4"`` (fixed step, our own loop), or ``"rk45"``,
        ``"dop853"``, ``"radau"``, ``"bdf"``, ``"lsoda"`` (scipy's adaptive
        and stiff integrators).
    dt : float, optional
        Step [s] for fixed-step solvers (required there; default 1e-3).
    rtol, atol : float
        Tolerances of adaptive solvers.
    max_step : float
        Largest step of adaptive solvers [s] (default: unbounded).
    record_dt : float, optional
        Interval between recorded samples [s]. Fixed step: a multiple of
        ``dt`` (default: every step). Adaptive: the grid ``t0 + k record_dt``
        from dense output (default: the solver's own steps).
    event_tol : float
        Time tolerance of event location [s].
    fused : bool
        Run the whole diagram as one compiled CasADi function (``rk4``/``euler``
        only; symbolic-capable diagrams only).
    """

    solver: str = "rk4"
    dt: float | None = None
    rtol: float = 1e-6
    atol: float = 1e-9
    max_step: float = float("inf")
    record_dt: float | None = None
    event_tol: float = 1e-12
    fused: bool = False

    def __post_init__(self) -> None:
        if self.solver not in FIXED_STEP + ADAPTIVE:
            raise SolverConfigError(f"unknown solver '{self.solver}'" + suggest(self.solver, FIXED_STEP + ADAPTIVE)
                                    + f" (choose from {', '.join(FIXED_STEP + ADAPTIVE)})", parameter="solver")
        if self.solver in FIXED_STEP:
            if self.dt is None:
                object.__setattr__(self, "dt", 1e-3)
            if not (self.dt > 0):
                raise SolverConfigError(f"dt must be > 0, got {self.dt}", parameter="dt")
        elif self.fused:
            raise SolverConfigError("fused=True needs a fixed-step solver ('rk4' or 'euler')", parameter="fused")
        for name in ("rtol", "atol", "event_tol"):
            if not getattr(self, name) > 0:
                raise SolverConfigError(f"{name} must be > 0, got {getattr(self, name)}", parameter=name)
        if self.record_dt is not None and not self.record_dt > 0:
            raise SolverConfigError(f"record_dt must be > 0, got {self.record_dt}", parameter="record_dt")
        if self.record_dt is not None and self.solver in FIXED_STEP:
            ratio = self.record_dt / self.dt
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                raise SolverConfigError(f"record_dt ({self.record_dt}) must be a multiple of dt ({self.dt})",
                                        parameter="record_dt")

    @property
    def fixed_step(self) -> bool:
        return self.solver in FIXED_STEP

    @property
    def scipy_method(self) -> str:
        return _SCIPY_NAMES[self.solver]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``max_step`` infinity as the string ``"inf"``)."""
        d = asdict(self)
        if d["max_step"] == float("inf"):
            d["max_step"] = "inf"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SolverConfig":
        known = {f.name for f in fields(cls)}
        bad = set(d) - known
        if bad:
            raise SolverConfigError(f"unknown solver option(s) {sorted(bad)}" + suggest(sorted(bad)[0], known))
        d = dict(d)
        if d.get("max_step") == "inf":
            d["max_step"] = float("inf")
        return cls(**d)
