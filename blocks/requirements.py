"""Requirements on a run's signals, for :func:`blocks.optimize`: costs and constraints per sample.

Every requirement reads recorded signals (``y[name]``: one row per sample, one column per entry)
at the sample times ``t`` and returns CasADi expressions, so one definition serves the optimizer
(symbolic, differentiated exactly) and the check of the optimum (numbers):

* objectives (a scalar to minimise): :class:`ISE`, :class:`IAE`, :class:`ITAE`, :class:`Effort`,
  :class:`Track` -- integrals by the trapezoidal rule over the samples;
* constraints (a vector ``g``, met where ``g <= 0``): :class:`StepResponse` (the piecewise envelope of
  Simulink's Check Step Response Characteristics: rise, settling, overshoot, undershoot) and
  :class:`Bound` (a signal between limits over a time window), one entry per sample, or one
  aggregated Kreisselmeier-Steinhauser entry (``aggregate="ks"``).

A requirement's *margin* is ``-max(g)`` in the signal's unit (positive: met with room to spare).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Requirement", "ISE", "IAE", "ITAE", "Effort", "Track", "StepResponse", "Bound", "trapezoid_weights",
           "ks"]


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``sum(w f(t)) = trapz(f, t)``.

    Parameters
    ----------
    t : ndarray
        Sample times [s], increasing, shape (n,).
    """
    t = np.asarray(t, dtype=float)
    w = np.zeros(len(t))
    if len(t) > 1:
        d = np.diff(t)
        w[:-1] += d / 2
        w[1:] += d / 2
    return w


def ks(g: Any, rho: float) -> Any:
    """Kreisselmeier-Steinhauser aggregate ``log(sum(exp(rho g))) / rho`` (>= max g, within log(n)/rho).

    Parameters
    ----------
    g : casadi.MX or casadi.DM
        The constraint entries (column).
    rho : float
        Sharpness [1 / unit of g].
    """
    import casadi as ca
    return ca.log(ca.sum1(ca.exp(rho * g))) / rho


class Requirement:
    """Base class: ``kind`` is ``"objective"`` or ``"constraint"``; :meth:`evaluate` gives its expression.

    Attributes
    ----------
    signals : tuple of str
        The recorded signals it reads.
    kind : str
        ``"objective"`` (a scalar to minimise) or ``"constraint"`` (a vector met where <= 0).
    """

    signals: tuple[str, ...] = ()
    kind = "objective"

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        """The expression: a scalar (objective) or a column (constraint, met where <= 0).

        Parameters
        ----------
        y : dict of str to casadi.MX or casadi.DM
            Each signal of :attr:`signals`, shape (len(t), entries).
        t : ndarray
            Sample times [s].
        """
        raise NotImplementedError

    def describe(self) -> str:
        """One line naming the requirement."""
        return repr(self)


def _reference(ref: Any, y: dict[str, Any], t: np.ndarray) -> Any:
    if isinstance(ref, str):
        return y[ref]
    if callable(ref):
        return np.asarray([ref(ti) for ti in t], dtype=float).reshape(len(t), -1)
    if isinstance(ref, tuple) and len(ref) == 2:
        tr, yr = (np.asarray(a, dtype=float) for a in ref)
        return np.interp(t, tr, yr).reshape(len(t), 1)
    return float(ref)


@dataclass(repr=False)
class _Integral(Requirement):
    signal: str
    reference: Any = 0.0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        self.signals = (self.signal,) + ((self.reference,) if isinstance(self.reference, str) else ())

    def _error(self, y: dict[str, Any], t: np.ndarray) -> tuple[Any, np.ndarray]:
        w = trapezoid_weights(t) * (t >= self.t_start - 1e-12)
        return y[self.signal] - _reference(self.reference, y, t), w

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.signal!r}, reference={self.reference!r})"


class ISE(_Integral):
    """Integral of the squared error ``e = signal - reference`` [unit^2 s].

    Parameters
    ----------
    signal : str
        The signal (``"plant.y"``).
    reference : float, str, (t, y) or callable
        A constant, another signal's name, samples ``(t, y)`` or a function of time (default 0).
    t_start : float
        Integrate from this time on [s].
    """

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        import casadi as ca
        e, w = self._error(y, t)
        return ca.sum2(ca.mtimes(ca.DM(w).T, e * e))


class IAE(_Integral):
    """Integral of the absolute error [unit s], ``|e|`` smoothed as ``sqrt(e^2 + eps^2)`` (eps = 1e-6).

    Parameters
    ----------
    signal : str
        The signal.
    reference : float, str, (t, y) or callable
        As for :class:`ISE`.
    t_start : float
        Integrate from this time on [s].
    """

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        import casadi as ca
        e, w = self._error(y, t)
        return ca.sum2(ca.mtimes(ca.DM(w).T, ca.sqrt(e * e + 1e-12)))


class ITAE(_Integral):
    """Integral of time times the absolute error [unit s^2] (smoothed as :class:`IAE`).

    Parameters
    ----------
    signal : str
        The signal.
    reference : float, str, (t, y) or callable
        As for :class:`ISE`.
    t_start : float
        Integrate from this time on [s]; the time weight counts from it.
    """

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        import casadi as ca
        e, w = self._error(y, t)
        return ca.sum2(ca.mtimes(ca.DM(w * np.maximum(t - self.t_start, 0.0)).T, ca.sqrt(e * e + 1e-12)))


class Effort(_Integral):
    """Control effort: the integral of ``signal^2`` [unit^2 s].

    Parameters
    ----------
    signal : str
        The control signal (``"pid.u"``).
    reference : float
        Subtracted first (default 0).
    t_start : float
        Integrate from this time on [s].
    """

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        return ISE.evaluate(self, y, t)  # type: ignore[arg-type]


class Track(_Integral):
    """Tracking of a reference signal: the integral of ``(signal - reference(t))^2`` [unit^2 s].

    Parameters
    ----------
    signal : str
        The signal.
    reference : (t, y), callable or str
        Samples of the reference (interpolated linearly), a function of time, or a signal's name.
    t_start : float
        Integrate from this time on [s].
    """

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        return ISE.evaluate(self, y, t)  # type: ignore[arg-type]


def _aggregate(g: Any, aggregate: str | None, rho: float) -> Any:
    return ks(g, rho) if aggregate == "ks" else g


@dataclass(repr=False)
class StepResponse(Requirement):
    """A step response inside the envelope of Simulink's Check Step Response Characteristics.

    With ``A = final - initial`` and ``s = t - step_time``, for every sample with ``s >= 0``:
    below ``initial + A (1 + overshoot/100)`` until ``settling_time``, within ``final +- A
    settling/100`` from ``settling_time`` on, above ``initial - A undershoot/100`` until
    ``rise_time`` and above ``initial + A rise/100`` from ``rise_time`` to ``settling_time``.

    Parameters
    ----------
    signal : str
        The response (``"plant.y"``).
    final, initial : float
        Final and initial values of the step (signal unit).
    step_time : float
        Time of the step [s].
    rise_time : float, optional
        Time [s] after the step by which the response is above ``rise`` percent.
    rise : float
        Percent of the step reached at ``rise_time`` (Simulink's default 80).
    settling_time : float, optional
        Time [s] after the step from which the response stays within ``settling`` percent.
    settling : float
        Settling band, percent of the step (default 2).
    overshoot : float, optional
        Largest overshoot, percent of the step.
    undershoot : float, optional
        Largest undershoot (opposite to the step), percent of the step.
    aggregate : {None, "ks"}
        One constraint per sample, or one Kreisselmeier-Steinhauser aggregate.
    rho : float
        Sharpness of the aggregate [1 / signal unit].
    """

    signal: str
    final: float = 1.0
    initial: float = 0.0
    step_time: float = 0.0
    rise_time: float | None = None
    rise: float = 80.0
    settling_time: float | None = None
    settling: float = 2.0
    overshoot: float | None = None
    undershoot: float | None = None
    aggregate: str | None = None
    rho: float = 200.0

    kind = "constraint"

    def __post_init__(self) -> None:
        self.signals = (self.signal,)

    def envelope(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds at times ``t`` (-inf / +inf where none applies).

        Parameters
        ----------
        t : ndarray
            Times [s].
        """
        t = np.asarray(t, dtype=float)
        A, s = self.final - self.initial, t - self.step_time
        lo, hi = np.full(len(t), -np.inf), np.full(len(t), np.inf)  # in fractions of the step
        after = s >= -1e-12
        none = np.zeros(len(t), bool)
        settled = after & (s >= self.settling_time - 1e-12) if self.settling_time is not None else none
        risen = after & (s >= self.rise_time - 1e-12) & ~settled if self.rise_time is not None else none
        if self.overshoot is not None:
            hi[after & ~settled] = 1 + self.overshoot / 100
        if self.undershoot is not None:
            lo[after & ~settled & ~risen] = -self.undershoot / 100
        lo[risen] = self.rise / 100
        hi[settled] = 1 + self.settling / 100
        lo[settled] = 1 - self.settling / 100
        if A < 0:  # a downward step: the fractions' bounds swap
            lo, hi = hi, lo
        with np.errstate(invalid="ignore"):
            return self.initial + A * lo, self.initial + A * hi

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        import casadi as ca
        lo, hi = self.envelope(t)
        v = y[self.signal][:, 0]
        parts = []
        i_hi, i_lo = np.flatnonzero(np.isfinite(hi)), np.flatnonzero(np.isfinite(lo))
        if len(i_hi):
            parts.append(v[i_hi.tolist()] - ca.DM(hi[i_hi]))
        if len(i_lo):
            parts.append(ca.DM(lo[i_lo]) - v[i_lo.tolist()])
        g = ca.vertcat(*parts) if parts else ca.DM(0, 1)
        return _aggregate(g, self.aggregate, self.rho)

    def __repr__(self) -> str:
        spec = ", ".join(f"{k}={getattr(self, k)}" for k in ("rise_time", "settling_time", "overshoot", "undershoot")
                         if getattr(self, k) is not None)
        return f"StepResponse({self.signal!r}, {spec})"


@dataclass(repr=False)
class Bound(Requirement):
    """A signal between limits over a time window (every entry of it).

    Parameters
    ----------
    signal : str
        The signal (``"pid.u"``).
    lower, upper : float, optional
        Limits (signal unit).
    t_start, t_end : float, optional
        The window [s] (default: the whole run).
    aggregate : {None, "ks"}
        One constraint per sample, or one Kreisselmeier-Steinhauser aggregate.
    rho : float
        Sharpness of the aggregate [1 / signal unit].
    """

    signal: str
    lower: float | None = None
    upper: float | None = None
    t_start: float | None = None
    t_end: float | None = None
    aggregate: str | None = None
    rho: float = 50.0

    kind = "constraint"

    def __post_init__(self) -> None:
        self.signals = (self.signal,)

    def evaluate(self, y: dict[str, Any], t: np.ndarray) -> Any:
        import casadi as ca
        t = np.asarray(t, dtype=float)
        keep = np.ones(len(t), bool)
        if self.t_start is not None:
            keep &= t >= self.t_start - 1e-12
        if self.t_end is not None:
            keep &= t <= self.t_end + 1e-12
        rows = np.flatnonzero(keep).tolist()
        v = ca.vec(y[self.signal][rows, :])
        parts = []
        if self.upper is not None:
            parts.append(v - self.upper)
        if self.lower is not None:
            parts.append(self.lower - v)
        g = ca.vertcat(*parts) if parts else ca.DM(0, 1)
        return _aggregate(g, self.aggregate, self.rho)

    def __repr__(self) -> str:
        return f"Bound({self.signal!r}, lower={self.lower}, upper={self.upper})"
