"""A guard that goes through zero and back within one step: the test both solver paths apply.

The sign test at the ends of a step cannot see such an excursion (a ball grazing a wall, a threshold
overshot and recovered). The interpreted drivers (:mod:`blocks.sim.fixed_step`, :mod:`blocks.sim.adaptive`)
confirm a candidate on the trajectory; the compiled paths (:mod:`blocks.compiled.run` and the C driver's
``bfnn_excursion``, the same rule in C) take the parabola's roots as the event times, as they interpolate
ordinary crossings.

>>> import numpy as np
>>> g = lambda t: np.array([0.1 - 1e3 * (t - 3.025) ** 2])   # positive for |t - 3.025| < 0.01 only
>>> float(round(excursion_time(2.95, g(2.95), 3.0, g(3.0), 3.05, g(3.05)), 12))
3.025
>>> sign_changed(g(3.0), g(3.025))
[0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["excursion_time", "sign_changed"]


def excursion_time(t_a: float, g_a: np.ndarray, t_b: float, g_b: np.ndarray, t_c: float,
                   g_c: np.ndarray) -> float | None:
    """The earliest time in (t_b, t_c) where a guard may have gone through zero and back, or None.

    A solver's sign test at the ends of a step cannot see a guard that crosses zero and comes back
    within the step (a ball grazing a wall, a threshold overshot and recovered). For each guard
    with the same sign at ``t_b`` and ``t_c``, the parabola through its values at ``t_a < t_b <
    t_c`` is looked at: if its extremum lies inside the step on the other side of zero, its time
    is a candidate. The caller confirms it with the trajectory itself (a parabola is a guess).
    """
    if not (t_a < t_b < t_c):
        return None
    found = None
    for k in range(len(g_c)):
        gb, gc = g_b[k], g_c[k]
        if gb == 0.0 or gc == 0.0 or (gb > 0.0) != (gc > 0.0):
            continue
        # p(t) = gb + s1 (t - t_b) + b2 (t - t_b) (t - t_c), through (t_a, ga), (t_b, gb), (t_c, gc)
        s1 = (gc - gb) / (t_c - t_b)
        s0 = (gb - g_a[k]) / (t_b - t_a)
        b2 = (s1 - s0) / (t_c - t_a)
        if b2 == 0.0 or (b2 > 0.0) != (gb > 0.0):  # opens away from zero: no extremum across it
            continue
        t_star = 0.5 * (t_b + t_c) - s1 / (2.0 * b2)
        if not (t_b < t_star < t_c):
            continue
        p = gb + s1 * (t_star - t_b) + b2 * (t_star - t_b) * (t_star - t_c)
        if (p > 0.0) != (gb > 0.0) and (found is None or t_star < found):
            found = t_star
    return found


def sign_changed(g_a: np.ndarray, g_b: np.ndarray) -> list[int]:
    """Guards whose sign differs between ``g_a`` and ``g_b`` (a zero at ``g_b`` counts)."""
    return [k for k, (a, b) in enumerate(zip(g_a, g_b)) if a != 0.0 and ((b > 0.0) != (a > 0.0) or b == 0.0)]
