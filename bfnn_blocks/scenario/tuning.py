r"""The paper's adaptation gains tuned: least free-space error under the study's torque and oscillation limits.

:func:`tune_adaptation` minimises the free-space RMS tracking error (t >= 2 s) of the Section IV
scenario over (log10 Gamma, s), Gamma set on the three networks and delta the scale s of the paper's
values (:data:`~bfnn_blocks.scenario.study.PAPER_DELTA`), subject to the study's limits: joint-torque
peak <= 300 N m and at most 5 wall-force oscillations per contact (:class:`~.study.Claims`),
starting from the paper's point (Gamma, s) = (1, 1).

The metrics are not smooth in the gains (a count of force maxima, a peak over the run), and the
loop's step has call nodes (the networks' active slots), so the search is derivative-free: a
compass search whose trial points of each iteration (one step up and down per coordinate) run in
one compiled batch (:func:`blocks.sweep`, ``executor="batch"``). A trial point is taken when it
lowers the violation of the limits (their relative excess), or keeps it at 0 and lowers the error;
an iteration that takes none halves the steps. ``python -m bfnn_blocks.scenario.tuning`` runs it, and the study's grid for
the comparison with its best cell.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from .study import PAPER_DELTA, STUDY_RECORD, Claims, study_metrics

__all__ = ["tune_adaptation", "evaluate_points"]


def evaluate_points(points: list[tuple[float, float]], t_final: float = 20.0, dt: float = 1e-3) -> list[dict]:
    """Study metrics of the runs at ``(Gamma, s)`` points, in one batch.

    Parameters
    ----------
    points : list of (float, float)
        Adaptation gain Gamma (> 0) and delta scale s (>= 0).
    t_final, dt : float
        Horizon and RK4 step [s].
    """
    from blocks.sweeps.run import sweep

    from ..cli.sweep import paper_factory
    grid = [{**{f"est_{k}.Gamma": float(g) for k in "DCG"}, **{f"est_{k}.delta": float(s) * PAPER_DELTA[k]
                                                               for k in "DCG"}} for g, s in points]
    table = sweep(paper_factory, grid, metrics=study_metrics, t_final=t_final, executor="batch", progress=False,
                  simulate_kwargs={"solver": "rk4", "dt": float(dt), "record": STUDY_RECORD})
    return [dict(r) for r in table.rows]


def _merit(row: dict, claims: Claims) -> tuple[float, float]:
    """(violation, free-space error): the violation is the relative excess over the two limits (0: feasible)."""
    if row["status"] != "ok":
        return math.inf, math.inf
    v = (max(0.0, row["torque_peak_Nm"] / claims.max_torque_Nm - 1.0)
         + max(0.0, (row["contact_force_peaks"] - claims.max_force_peaks) / claims.max_force_peaks))
    return v, float(row["free_rms_mm"])


def tune_adaptation(start: tuple[float, float] = (1.0, 1.0), *, step: tuple[float, float] = (0.5, 0.75),
                    min_step: tuple[float, float] = (0.02, 0.01), max_iter: int = 40,
                    claims: Claims | None = None, t_final: float = 20.0, dt: float = 1e-3,
                    log: Any = None) -> dict[str, Any]:
    """The least free-space error over (Gamma, s) under the torque and oscillation limits.

    Parameters
    ----------
    start : (float, float)
        Starting (Gamma, s); the paper's point by default.
    step : (float, float)
        First steps in log10 Gamma and in s.
    min_step : (float, float)
        Stop when both steps are below these.
    max_iter : int
        Iterations at most (each one batch of up to 4 runs).
    claims : Claims, optional
        The limits (``max_torque_Nm``, ``max_force_peaks``); default the study's.
    t_final, dt : float
        Horizon and RK4 step [s].
    log : callable, optional
        ``log(text)`` for one line per iteration.

    Returns
    -------
    dict
        ``gamma``, ``delta_scale``, ``row`` (the study metrics there), ``start_row``, ``iterations``,
        ``runs`` and ``history`` (one entry per iteration).
    """
    claims = claims or Claims()
    lo, hi = np.array([-1.0, 0.0]), np.array([2.75, 10.0])
    x = np.array([math.log10(start[0]), start[1]])
    h = np.array(step, dtype=float)
    (row,) = evaluate_points([(10 ** x[0], x[1])], t_final, dt)
    start_row = row
    merit = _merit(row, claims)
    runs, history, it = 1, [], 0
    for it in range(1, max_iter + 1):
        trials = []
        for j in range(2):
            for sgn in (1.0, -1.0):
                y = x.copy()
                y[j] = float(np.clip(y[j] + sgn * h[j], lo[j], hi[j]))
                if not np.array_equal(y, x) and not any(np.array_equal(y, t) for t in trials):
                    trials.append(y)
        rows = evaluate_points([(10 ** y[0], y[1]) for y in trials], t_final, dt) if trials else []
        runs += len(rows)
        best = None
        for y, r in zip(trials, rows):
            m = _merit(r, claims)
            # the smaller violation wins (a feasible point beats an infeasible one); then the lower error
            if m < merit and (best is None or m < best[1]):
                best = (y, m, r)
        if best is not None:
            x, merit, row = best
        else:
            h = h / 2
        f = merit[1]
        history.append({"iteration": it, "gamma": 10 ** x[0], "delta_scale": x[1], "free_rms_mm": f,
                        "violation": merit[0], "step": h.tolist()})
        if log:
            log(f"iteration {it}: Gamma = {10 ** x[0]:.4g}, s = {x[1]:.4g}, free-space RMS {f:.3f} mm, "
                f"torque peak {row['torque_peak_Nm']:.1f} N m, force oscillations {row['contact_force_peaks']:.0f}")
        if np.all(h < np.array(min_step)):
            break
    return {"gamma": 10 ** x[0], "delta_scale": float(x[1]), "row": row, "start_row": start_row,
            "iterations": it, "runs": runs, "history": history, "feasible": merit[0] == 0.0}


def main(argv: list[str] | None = None) -> int:
    """Tune from the paper's point, then run the study's grid and print its best feasible cell beside it."""
    import argparse
    import time

    from .study import DELTA_SCALE_GRID, GAMMA_GRID
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--no-grid", action="store_true", help="skip the 256-run grid")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = tune_adaptation(log=print)
    tune_s = time.perf_counter() - t0
    r, s0 = res["row"], res["start_row"]
    print(f"paper's point (Gamma, s) = (1, 1): free-space RMS {s0['free_rms_mm']:.2f} mm, torque peak "
          f"{s0['torque_peak_Nm']:.1f} N m, force oscillations {s0['contact_force_peaks']:.0f}")
    print(f"tuned: Gamma = {res['gamma']:.4g}, s = {res['delta_scale']:.4g}: free-space RMS {r['free_rms_mm']:.2f} mm, "
          f"torque peak {r['torque_peak_Nm']:.1f} N m, force oscillations {r['contact_force_peaks']:.0f}, contact "
          f"RMS {r['contact_rms_xr_mm']:.2f} mm ({res['iterations']} iterations, {res['runs']} runs, {tune_s:.0f} s)")
    if not args.no_grid:
        points = [(g, s) for g in GAMMA_GRID for s in DELTA_SCALE_GRID]
        rows = evaluate_points(points)
        claims = Claims()
        best = min(((p, row) for p, row in zip(points, rows) if _merit(row, claims)[0] == 0.0),
                   key=lambda pr: pr[1]["free_rms_mm"], default=None)
        if best is not None:
            (g, s), row = best
            print(f"best feasible cell of the {len(points)}-point grid: Gamma = {g:.4g}, s = {s:.4g}: free-space "
                  f"RMS {row['free_rms_mm']:.2f} mm, torque peak {row['torque_peak_Nm']:.1f} N m, force "
                  f"oscillations {row['contact_force_peaks']:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
