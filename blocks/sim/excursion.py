"""A guard that goes through zero and back within one step: the test both solver paths apply.

The sign test at the ends of a step cannot see such an excursion (a ball grazing a wall, a threshold
overshot and recovered). The interpreted drivers (:mod:`blocks.sim.fixed_step`, :mod:`blocks.sim.adaptive`)
confirm a candidate on the trajectory; the compiled paths (:mod:`blocks.compiled.kernel_runs` and the C driver's
``bfnn_excursion``, the same rule in C) take the parabola's roots as the event times, as they interpolate
ordinary crossings.

>>> import numpy as np
>>> g = lambda t: np.array([0.1 - 1e3 * (t - 3.025) ** 2])   # positive for |t - 3.025| < 0.01 only
>>> float(round(excursion_time(2.95, g(2.95), 3.0, g(3.0), 3.05, g(3.05)), 12))
3.025
>>> sign_changed(g(3.0), g(3.025))
[0]
>>> t = np.array([2.95, 3.0, 3.05]); [(i, round(a, 12), round(b, 12), d) for i, a, b, d in excursions(t, g(t)[0])]
[(1, 3.015, 3.035, 1)]
"""

from __future__ import annotations

import numpy as np

__all__ = ["excursion_time", "excursions", "sign_changed"]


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


def excursions(t: np.ndarray, g: np.ndarray) -> list[tuple[int, float, float, int]]:
    """Steps ``i -> i + 1`` of a sampled guard ``g`` (at times ``t``) in which it went through zero and back.

    :func:`excursion_time`'s rule over a whole run at once, for one guard: the parabola through samples
    ``i - 1, i, i + 1``. The compiled paths take its two roots as the event times (they interpolate every
    crossing), so the roots are returned too.

    Returns
    -------
    list of (int, float, float, int)
        ``(i, first root, second root, direction of the first crossing)`` per step found.
    """
    if len(t) < 3:
        return []
    ga, gb, gc, ta, tb, tc = g[:-2], g[1:-1], g[2:], t[:-2], t[1:-1], t[2:]
    with np.errstate(all="ignore"):
        s1, s0 = (gc - gb) / (tc - tb), (gb - ga) / (tb - ta)
        b2 = (s1 - s0) / (tc - ta)
        ts = 0.5 * (tb + tc) - s1 / (2.0 * b2)
        p = gb + s1 * (ts - tb) + b2 * (ts - tb) * (ts - tc)
        ok = ((gb != 0) & (gc != 0) & ((gb > 0) == (gc > 0)) & (b2 != 0) & ((b2 > 0) == (gb > 0))
              & (tb < ts) & (ts < tc) & ((p > 0) != (gb > 0)))
    out = []
    for j in np.flatnonzero(ok):
        # p(tb + u) = b2 u^2 + (s1 - b2 (tc - tb)) u + gb: its two roots lie inside the step
        B = s1[j] - b2[j] * (tc[j] - tb[j])
        r = float(np.sqrt(max(B * B - 4.0 * b2[j] * gb[j], 0.0)))
        u1, u2 = sorted(((-B - r) / (2.0 * b2[j]), (-B + r) / (2.0 * b2[j])))
        out.append((int(j) + 1, float(tb[j] + u1), float(tb[j] + u2), 1 if gb[j] < 0 else -1))
    return out
