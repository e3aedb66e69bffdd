"""One serialisable description of how a run is integrated."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from .errors import SolverConfigError, suggest
from .schemes import ERROR_CONTROLLED, FIXED_STEP, SCHEMES

__all__ = ["SolverConfig", "FIXED_STEP", "ADAPTIVE", "EXPLICIT_ADAPTIVE"]

#: scipy's adaptive and stiff integrators, by the names scipy gives them (lower case)
ADAPTIVE = ("rk45", "dop853", "radau", "bdf", "lsoda")
#: the explicit ones among them (a stiff block makes them crawl)
EXPLICIT_ADAPTIVE = ("rk45", "dop853")
_SCIPY_NAMES = {"rk45": "RK45", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF", "lsoda": "LSODA"}


_FIXED_ONLY = ("dt",)
_ADAPTIVE_ONLY = ("rtol", "atol", "max_step")
_ADAPTIVE_DEFAULTS = {"rtol": 1e-6, "atol": 1e-9, "max_step": float("inf")}


@dataclass(frozen=True)
class SolverConfig:
    """How to integrate a diagram.

    An option that the chosen solver does not use is rejected (``dt`` with ``"rk45"``,
    ``rtol`` with ``"rk4"``), so what a result reports is what was done.

    Parameters
    ----------
    solver : str
        A fixed-step scheme of :data:`blocks.schemes.SCHEMES` (``"euler"``, ``"heun"``,
        ``"rk4"``, ...: our own loop, also fused and in FMUs), or ``"rk45"``,
        ``"dop853"``, ``"radau"``, ``"bdf"``, ``"lsoda"`` (scipy's adaptive and stiff
        integrators, interpreted only).
    dt : float, optional
        Step [s] of the fixed-step solvers (default 1e-3); not taken by adaptive ones.
    rtol, atol : float, optional
        Tolerances of the adaptive solvers (default 1e-6 and 1e-9); not taken by fixed-step ones.
    max_step : float, optional
        Largest step of the adaptive solvers [s] (default: unbounded).
    record_dt : float, optional
        Interval between recorded samples [s]. Fixed step: a multiple of
        ``dt`` (default: every step). Adaptive: the grid ``t0 + k record_dt``
        from dense output (default: the solver's own steps).
    event_tol : float
        Time tolerance of event location [s].
    fused : bool
        Run the whole diagram as one compiled CasADi function (fixed-step schemes only;
        symbolic-capable diagrams only).
    max_steps : int, optional
        Stop with :class:`~blocks.errors.RunLimitError` after this many steps (default: no limit).
    max_wall_time : float, optional
        Stop with :class:`~blocks.errors.RunLimitError` after this much wall-clock time [s]
        (default: no limit). The result so far is attached to the error either way.
    """

    solver: str = "rk4"
    dt: float | None = None
    rtol: float | None = None
    atol: float | None = None
    max_step: float | None = None
    record_dt: float | None = None
    event_tol: float = 1e-12
    fused: bool = False
    max_steps: int | None = None
    max_wall_time: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.solver, str) and self.solver in ERROR_CONTROLLED:
            raise SolverConfigError(
                f"solver {self.solver!r} ({SCHEMES[self.solver].title}) is the error-controlled method inside "
                f"exported FMUs (fmu.export_fmu(method={self.solver!r})); blocks.simulate's adaptive solvers are "
                f"scipy's: choose solver='rk45' (scipy's Dormand-Prince 5(4) with its own step control) or "
                f"another of {', '.join(ADAPTIVE)}", parameter="solver")
        if not isinstance(self.solver, str) or self.solver not in FIXED_STEP + ADAPTIVE:
            raise SolverConfigError(f"unknown solver {self.solver!r}" + suggest(str(self.solver), FIXED_STEP + ADAPTIVE)
                                    + f" (choose from {', '.join(FIXED_STEP + ADAPTIVE)})", parameter="solver")
        for name in ("dt", "rtol", "atol", "max_step", "record_dt", "event_tol", "max_wall_time"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        if self.max_steps is not None:
            n = _number("max_steps", self.max_steps)
            if n != int(n) or not n >= 1:
                raise SolverConfigError(f"max_steps must be a whole number >= 1, got {self.max_steps!r}",
                                        parameter="max_steps")
            object.__setattr__(self, "max_steps", int(n))
        if not isinstance(self.fused, (bool, int)):
            raise SolverConfigError(f"fused must be True or False, got {self.fused!r}", parameter="fused")
        object.__setattr__(self, "fused", bool(self.fused))
        if self.solver in FIXED_STEP:
            for name in _ADAPTIVE_ONLY:
                if getattr(self, name) is not None:
                    raise SolverConfigError(
                        f"{name} is an option of the adaptive solvers ({', '.join(ADAPTIVE)}); solver "
                        f"'{self.solver}' takes fixed steps of dt and would ignore it: remove {name}, or choose "
                        f"an adaptive solver", parameter=name)
            if self.dt is None:
                object.__setattr__(self, "dt", 1e-3)
            if not (self.dt > 0 and math.isfinite(self.dt)):
                raise SolverConfigError(f"dt must be a finite number > 0 [s], got {self.dt}", parameter="dt")
        else:
            if self.dt is not None:
                raise SolverConfigError(
                    f"dt is the step of the fixed-step solvers ({', '.join(FIXED_STEP)}); solver '{self.solver}' "
                    f"chooses its own steps and would ignore it: remove dt (bound the step with max_step, "
                    f"thin the recording with record_dt), or choose solver='rk4'", parameter="dt")
            if self.fused:
                raise SolverConfigError(f"fused=True needs a fixed-step solver ({', '.join(FIXED_STEP)}); "
                                        f"solver {self.solver!r} is scipy's, interpreted only", parameter="fused")
            for name, default in _ADAPTIVE_DEFAULTS.items():
                if getattr(self, name) is None:
                    object.__setattr__(self, name, default)
            for name in ("rtol", "atol"):
                if not getattr(self, name) > 0:
                    raise SolverConfigError(f"{name} must be > 0, got {getattr(self, name)}", parameter=name)
            if not self.max_step > 0:
                raise SolverConfigError(f"max_step must be > 0 [s] (or inf for no bound), got {self.max_step}",
                                        parameter="max_step")
        if not self.event_tol > 0:
            raise SolverConfigError(f"event_tol must be > 0 [s], got {self.event_tol}", parameter="event_tol")
        if self.max_wall_time is not None and not self.max_wall_time > 0:
            raise SolverConfigError(f"max_wall_time must be > 0 [s], got {self.max_wall_time}",
                                    parameter="max_wall_time")
        if self.record_dt is not None and not (self.record_dt > 0 and math.isfinite(self.record_dt)):
            raise SolverConfigError(f"record_dt must be a finite number > 0 [s], got {self.record_dt}",
                                    parameter="record_dt")
        if self.record_dt is not None and self.solver in FIXED_STEP:
            ratio = self.record_dt / self.dt
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise SolverConfigError(f"record_dt ({self.record_dt}) must be a multiple of dt ({self.dt})",
                                        parameter="record_dt")

    @property
    def fixed_step(self) -> bool:
        """True for the fixed-step schemes of :mod:`blocks.schemes` (``euler``, ``rk4``, ...)."""
        return self.solver in FIXED_STEP

    @property
    def scipy_method(self) -> str:
        """scipy's name of an adaptive solver (``"RK45"``, ...)."""
        return _SCIPY_NAMES[self.solver]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``max_step`` infinity as the string ``"inf"``; unused options are ``None``)."""
        d = asdict(self)
        if d["max_step"] == float("inf"):
            d["max_step"] = "inf"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SolverConfig":
        """The configuration :meth:`to_dict` wrote (a result's ``solver`` dict).

        Parameters
        ----------
        d : dict
            Option names and values; ``None`` means "not set".
        """
        if not isinstance(d, dict):
            raise SolverConfigError(f"SolverConfig.from_dict needs a dict, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        bad = set(d) - known
        if bad:
            name = sorted(bad)[0]
            raise SolverConfigError(f"unknown solver option(s) {sorted(bad)}" + suggest(name, known)
                                    + f" (options: {', '.join(sorted(known))})", parameter=name)
        d = {k: v for k, v in d.items() if v is not None}
        if d.get("max_step") == "inf":
            d["max_step"] = float("inf")
        return cls(**d)


def _number(name: str, value: Any) -> float | None:
    """``value`` as a float, or a typed error naming the option (``None`` stays ``None``)."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise SolverConfigError(f"{name} must be a number, got {value!r}", parameter=name)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise SolverConfigError(f"{name} must be a number, got {value!r} ({type(value).__name__})",
                                parameter=name) from None
    if math.isnan(out):
        raise SolverConfigError(f"{name} must be a number, got nan", parameter=name)
    return out
