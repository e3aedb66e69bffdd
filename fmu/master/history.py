"""The outputs each unit reported at its communication points, and the input functions built from them.

A consumer stepping over ``[t, t + h]`` reads a source's output as a function of time:

* Jacobi (``ahead=False``), or a source that has not reached ``t + h``: extrapolated from the
  source's points up to ``t`` (Jacobi) or all its points (Gauss-Seidel): ``constant`` holds
  the last one, ``linear`` continues the line through the last two;
* Gauss-Seidel with a source already at ``t + h`` or beyond: interpolated between its points
  (``linear``), or its value at ``t + h`` (``constant``).
"""

from __future__ import annotations

import bisect
from typing import Callable

import numpy as np

__all__ = ["History"]


class History:
    """Points ``(time, {port: value})`` of one unit, in time order."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.values: list[dict[str, np.ndarray]] = []
        self.extra: list[dict[str, np.ndarray]] = []   # recorded signals that are not ports (native blocks)

    def add(self, t: float, values: dict[str, np.ndarray], extra: dict[str, np.ndarray] | None = None) -> None:
        if self.times and abs(self.times[-1] - t) <= 1e-12 * max(1.0, abs(t)):
            self.values[-1] = values                  # the same point, re-evaluated (feedthrough pass)
            self.extra[-1] = extra or {}
            return
        self.times.append(float(t))
        self.values.append(values)
        self.extra.append(extra or {})

    def truncate(self, n: int) -> None:
        del self.times[n:], self.values[n:], self.extra[n:]

    @property
    def last_time(self) -> float:
        return self.times[-1]

    def _upto(self, t: float, tol: float) -> int:
        """Number of points with time <= t (+ tol)."""
        return max(1, bisect.bisect_right(self.times, t + tol))

    def value_at(self, port: str, t: float, tol: float) -> np.ndarray:
        """The value shown at ``t``: the last point at or before ``t`` (held between points)."""
        return self.values[self._upto(t, tol) - 1][port]

    def function(self, port: str, kind: str, t: float, h: float, gauss_seidel: bool,
                 tol: float) -> Callable[[float], np.ndarray]:
        """The input function a consumer stepping over ``[t, t + h]`` reads (see the module docstring)."""
        times, vals = self.times, self.values
        if gauss_seidel and times[-1] >= t + h - tol:
            if kind == "constant":
                v = self._interp(port, t + h, tol)
                return lambda s: v
            return lambda s: self._interp(port, s, tol)
        n = len(times) if gauss_seidel else self._upto(t, tol)
        y1 = vals[n - 1][port]
        if kind == "constant" or n < 2:
            return lambda s: y1
        t0, t1, y0 = times[n - 2], times[n - 1], vals[n - 2][port]
        slope = (y1 - y0) / (t1 - t0)
        return lambda s: y1 + slope * (s - t1)

    def _interp(self, port: str, s: float, tol: float) -> np.ndarray:
        i = self._upto(s, tol)
        if i >= len(self.times) or abs(self.times[i - 1] - s) <= tol:
            return self.values[i - 1][port]
        t0, t1 = self.times[i - 1], self.times[i]
        w = (s - t0) / (t1 - t0)
        return (1.0 - w) * self.values[i - 1][port] + w * self.values[i][port]
