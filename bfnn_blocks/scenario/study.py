r"""The (Gamma, delta) study: the Section IV scenario over a grid of adaptation gains, in one batch.

:func:`run_study` runs :func:`bfnn_blocks.paper_diagram` once per point of a grid over the
adaptation gain Gamma of (26) and the sigma-modification delta (both set on all three networks),
through one compiled kernel (:func:`blocks.sweep` with ``executor="batch"``), and reduces each run
to the figures of merit of :func:`study_metrics`. delta is swept as a scale ``s`` of the paper's
values: ``delta_D = delta_C = 1.5 s``, ``delta_G = 2.0 s`` [1/s], so ``s = 1`` with ``Gamma = 1`` is
the paper's point and ``s = 0`` is no sigma-modification.

Where the paper's qualitative claims hold (:class:`Claims`): Section IV says the arm tracks "the
desired trajectory in free space perfectly", that "a few oscillations" occur when it starts to
touch the wall and converge fast, and that the control signal is bounded. As thresholds (all
four must hold; each is a keyword of :class:`Claims` and an option of ``bfnn study``):

- free-space RMS error against x_d (t >= 2 s) <= 5 mm;
- contact RMS error against the impedance reference x_r <= 5 mm (the oscillation has died out);
- at most 5 force oscillations per contact: peaks of the wall force with a prominence of at least
  1 N, counted in each interval where x_d is beyond the wall, the worst interval taken;
- joint-torque peak (either joint, whole run) <= 300 N m.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from blocks.errors import ParameterError
from blocks.files import atomic_write, ensure_folder

__all__ = ["Claims", "PAPER_DELTA", "GAMMA_GRID", "DELTA_SCALE_GRID", "STUDY_RECORD", "study_metrics",
           "study_points", "run_study", "StudyResult", "read_study_csv"]

PAPER_DELTA = {"D": 1.5, "C": 1.5, "G": 2.0}
"""The paper's sigma-modification gains delta [1/s] of the three networks (scale 1)."""

GAMMA_GRID = (10.0 ** (np.arange(-4, 12) / 4.0)).tolist()
"""Default Gamma values: 16 quarter decades from 0.1 to 562 (1, 10 and 100 exactly among them)."""

DELTA_SCALE_GRID = [0.0] + (10.0 ** (np.arange(-10, 5) / 4.0)).tolist()
"""Default delta scales: 0 and 15 quarter decades from 0.0032 to 10 (1, the paper's, exactly among them)."""

STUDY_RECORD = ["arm.x", "arm.q", "traj.x_d", "imp.x_r", "wall.f", "ctrl.tau_x", "blf.z1",
                "est_D.nodes", "est_C.nodes", "est_G.nodes"]
"""Signals each run records (the same as ``bfnn paper``'s, so both share one compiled kernel)."""

SETTLE_S = 2.0
"""Samples before this time [s] are the start-up transient (as for the free-space error)."""

PEAK_PROMINENCE_N = 1.0
"""A wall-force maximum counts as an oscillation when it stands out by at least this much [N]."""


@dataclass(frozen=True)
class Claims:
    """Thresholds under which a run shows the paper's qualitative claims (all must hold).

    Attributes
    ----------
    max_free_mm : float
        Free-space RMS tracking error against x_d, t >= 2 s [mm] ("tracks ... perfectly").
    max_contact_mm : float
        Contact RMS error against the impedance reference x_r [mm] ("fast convergence").
    max_force_peaks : float
        Wall-force oscillations in the worst contact interval ("a few oscillations").
    max_torque_Nm : float
        Joint-torque peak of either joint over the run [N m] ("bounded" control torque).
    """

    max_free_mm: float = 5.0
    max_contact_mm: float = 5.0
    max_force_peaks: float = 5.0
    max_torque_Nm: float = 300.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"Claims: '{name}' must be a positive finite number, got {value!r}",
                                     parameter=name)

    def hold(self, m: dict[str, float]) -> dict[str, bool]:
        """Which claims one run's :func:`study_metrics` satisfy (a missing value, NaN, fails).

        Parameters
        ----------
        m : dict
            The run's metrics.

        Returns
        -------
        dict
            ``free``, ``contact``, ``oscillations``, ``torque`` and ``all`` -> bool.
        """
        def le(key: str, bound: float) -> bool:
            v = m.get(key, math.nan)
            return bool(math.isfinite(v) and v <= bound)
        out = {"free": le("free_rms_mm", self.max_free_mm), "contact": le("contact_rms_xr_mm", self.max_contact_mm),
               "oscillations": le("contact_force_peaks", self.max_force_peaks),
               "torque": le("torque_peak_Nm", self.max_torque_Nm)}
        out["all"] = all(out.values())
        return out


def _force_peaks(t: np.ndarray, f: np.ndarray, beyond: np.ndarray) -> float:
    """Most wall-force maxima of prominence >= :data:`PEAK_PROMINENCE_N` in one interval of ``beyond``."""
    from scipy.signal import find_peaks
    from .metrics import contact_phases
    counts = [len(find_peaks(f[a:b], prominence=PEAK_PROMINENCE_N)[0]) for a, b in contact_phases(t, beyond)]
    return float(max(counts)) if counts else math.nan


def study_metrics(res: Any) -> dict[str, float]:
    """Figures of merit of one run: those of ``bfnn sweep`` plus the study's own.

    Parameters
    ----------
    res : Result
        A paper-scenario run recorded with :data:`STUDY_RECORD`.

    Returns
    -------
    dict
        :func:`bfnn_blocks.cli.sweep.paper_sweep_metrics` (``free_rms_mm``, ``contact_rms_xr_mm``,
        ``contact_force_peak_N`` [N], ``torque_peak_Nm_1``, ``nodes_final_D`` ...) and
        ``torque_peak_Nm`` (either joint) [N m], ``torque_peak_settled_Nm`` (the same for t >= 2 s),
        ``nodes_total`` (the three networks at the end),
        ``contact_force_peaks`` (wall-force oscillations in the worst contact interval, see
        :class:`Claims`); NaN where the run has no such phase.
    """
    from ..cli.sweep import paper_sweep_metrics
    m = paper_sweep_metrics(res)
    m["torque_peak_Nm"] = max(m["torque_peak_Nm_1"], m["torque_peak_Nm_2"])
    # the start-up transient (t < 2 s) apart: with fast learning the whole-run peak is in the first 0.1 s
    from ..arm_model import TABLE_I
    from .metrics import joint_torques
    late = res.t >= SETTLE_S
    tau = joint_torques(res["arm.q"][late], res["ctrl.tau_x"][late],
                        {k: float(res.params[f"arm.{k}"]) for k in TABLE_I})
    m["torque_peak_settled_Nm"] = float(np.abs(tau).max()) if tau.size else math.nan
    m["nodes_total"] = m["nodes_final_D"] + m["nodes_final_C"] + m["nodes_final_G"]
    x_w = float(res.params["wall.x_w"])
    m["contact_force_peaks"] = _force_peaks(res.t, res["wall.f"][:, 0], res["traj.x_d"][:, 0] > x_w)
    return m


def study_points(gammas: Sequence[float], delta_scales: Sequence[float]) -> list[dict[str, float]]:
    """Parameter overrides of the grid, Gamma slowest: one dict of ``est_*.Gamma``, ``est_*.delta`` per point.

    Parameters
    ----------
    gammas : sequence of float
        Adaptation gains Gamma (> 0), set on the three networks.
    delta_scales : sequence of float
        Scales s >= 0 of :data:`PAPER_DELTA`.

    Returns
    -------
    list of dict
        ``len(gammas) * len(delta_scales)`` points.

    Raises
    ------
    ParameterError
        For an empty list, a Gamma <= 0 or a scale < 0 (or not finite).
    """
    for name, values, ok, what in (("gamma", gammas, lambda v: v > 0, "> 0"),
                                   ("delta_scale", delta_scales, lambda v: v >= 0, ">= 0")):
        if len(values) == 0:
            raise ParameterError(f"study: no {name} values given", parameter=name)
        bad = [v for v in values if not (math.isfinite(v) and ok(v))]
        if bad:
            raise ParameterError(f"study: {name} values must be finite and {what}, got {bad[0]!r}", parameter=name)
    return [{**{f"est_{k}.Gamma": float(g) for k in "DCG"},
             **{f"est_{k}.delta": float(s) * PAPER_DELTA[k] for k in "DCG"}}
            for g in gammas for s in delta_scales]


@dataclass
class StudyResult:
    """The grid's metrics, as arrays over (delta scale, Gamma).

    Attributes
    ----------
    gammas, delta_scales : list of float
        The grid's axes.
    rows : list of dict
        One per run, Gamma slowest: the CSV's rows.
    claims : Claims
        The thresholds of the claims region.
    settings : dict
        Solver settings, horizon, executor and the diagram's parameters (the JSON sidecar).
    """

    gammas: list[float]
    delta_scales: list[float]
    rows: list[dict[str, Any]]
    claims: Claims
    settings: dict[str, Any]

    def grid(self, name: str) -> np.ndarray:
        """Column ``name`` as an array of shape (len(delta_scales), len(gammas)); NaN for failed runs.

        Parameters
        ----------
        name : str
            A metric or a ``claims_*`` flag.

        Returns
        -------
        numpy.ndarray
            Row i is delta scale i, column j is Gamma j.
        """
        v = np.array([float(r.get(name, math.nan)) if r.get(name) not in (None, "") else math.nan
                      for r in self.rows], dtype=float)
        return v.reshape(len(self.gammas), len(self.delta_scales)).T


def _row(point: dict, table_row: dict, claims: Claims, metric_names: list[str], settings: dict) -> dict[str, Any]:
    m = {k: table_row[k] for k in metric_names if k in table_row}
    ok = table_row["status"] == "ok"
    row = {"run": table_row["run"], "gamma": point["est_D.Gamma"],
           "delta_scale": point["est_D.delta"] / PAPER_DELTA["D"],
           **{f"delta_{k}": point[f"est_{k}.delta"] for k in "DCG"},
           "solver": settings["solver"], "dt": settings["dt"], "t_final": settings["t_final"],
           "status": table_row["status"], "error": table_row["error"]}
    row.update({k: m.get(k, math.nan) for k in metric_names})
    hold = claims.hold(m) if ok else dict.fromkeys(("free", "contact", "oscillations", "torque", "all"), False)
    row.update({f"claims_{k}": int(v) for k, v in hold.items()})
    return row


def run_study(out: str | Path, *, gammas: Sequence[float] = tuple(GAMMA_GRID),
              delta_scales: Sequence[float] = tuple(DELTA_SCALE_GRID), t_final: float = 20.0, dt: float = 1e-3,
              executor: str = "batch", workers: int | None = None, claims: Claims | None = None,
              progress: bool = True, plots: bool = True) -> StudyResult:
    """Run the grid and write ``study.csv``, ``study.json`` and the heat maps ``study.png`` into ``out``.

    Parameters
    ----------
    out : path
        Output folder (created first, so a bad folder is reported before the runs). Every file is
        written atomically.
    gammas : sequence of float
        Adaptation gains Gamma of (26), on the three networks.
    delta_scales : sequence of float
        Scales of the paper's sigma-modification gains (:data:`PAPER_DELTA`).
    t_final : float
        Simulated time per run [s].
    dt : float
        RK4 step [s].
    executor : {"batch", "serial"}
        One compiled batch kernel for all runs, or the fused path run after run (the same numbers
        to 1e-9 relative).
    workers : int, optional
        Threads of the batch kernel (default: the CPU count).
    claims : Claims, optional
        Thresholds of the claims region (default :class:`Claims`).
    progress : bool
        Show a progress bar over runs.
    plots : bool
        Write ``study.png``.

    Returns
    -------
    StudyResult
        The rows written to ``study.csv`` and the settings written to ``study.json``.

    Raises
    ------
    ParameterError
        For bad grid values, ``t_final`` or ``dt`` not positive, or an unknown executor.
    """
    import time

    from blocks.sweeps.executors import sweep

    from ..cli.sweep import paper_factory
    from ..diagram import PAPER_DEFAULTS
    claims = claims or Claims()
    points = study_points(gammas, delta_scales)
    for name, v in (("t_final", t_final), ("dt", dt)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"study: {name} must be a positive number of seconds, got {v!r}", parameter=name)
    if executor not in ("batch", "serial"):
        raise ParameterError(f"study: executor must be 'batch' or 'serial', got {executor!r}", parameter="executor")
    out = ensure_folder(out)
    sim: dict[str, Any] = {"solver": "rk4", "dt": float(dt), "record": STUDY_RECORD}
    if executor == "serial":
        sim["fused"] = True
    t0 = time.perf_counter()
    table = sweep(paper_factory, points, metrics=study_metrics, t_final=t_final, executor=executor,
                  workers=workers, progress=progress, simulate_kwargs=sim)
    wall_s = time.perf_counter() - t0
    from blocks.context import Context
    from blocks.sweeps.executors import sweep_diagram
    defaults = Context.default(sweep_diagram(paper_factory, {})).parameter_dict()  # the diagram the runs used
    settings = {"solver": "rk4", "dt": float(dt), "t_final": float(t_final), "engine": "fused (compiled RK4)",
                "executor": executor, "workers": workers, "record": STUDY_RECORD, "runs": len(points),
                "wall_time_s": wall_s, "claims": asdict(claims), "peak_prominence_N": PEAK_PROMINENCE_N,
                "paper_delta": PAPER_DELTA, "scenario": _jsonable(PAPER_DEFAULTS),
                "parameters": _jsonable(defaults),
                "grid": {"gamma": [float(g) for g in gammas], "delta_scale": [float(s) for s in delta_scales]}}
    rows = [_row(p, r, claims, table.metric_names, settings) for p, r in zip(points, table.rows)]
    result = StudyResult([float(g) for g in gammas], [float(s) for s in delta_scales], rows, claims, settings)
    _write_csv(out / "study.csv", rows)
    atomic_write(out / "study.json", lambda fh: fh.write(json.dumps(settings, indent=2).encode()))
    if plots:
        from .study_plots import study_figure
        study_figure(result, out / "study.png")
    return result


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def _cell(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace('"', '""') + '"' if any(c in v for c in ',"\n') else v
    if isinstance(v, (bool, int, np.integer)):
        return str(int(v))
    return repr(float(v))  # repr: the double read back exactly


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    names = list(rows[0]) if rows else []
    for r in rows:
        names += [k for k in r if k not in names]
    text = ",".join(names) + "\n" + "".join(",".join(_cell(r.get(k, math.nan)) for k in names) + "\n" for r in rows)
    atomic_write(path, lambda fh: fh.write(text.encode()))


def read_study_csv(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``study.csv`` (numbers as float, ``status`` and ``error`` as text).

    Parameters
    ----------
    path : path
        The file :func:`run_study` wrote.

    Returns
    -------
    list of dict
        One per run.
    """
    import csv
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    text = {"status", "error", "solver"}
    return [{k: (v if k in text else float(v)) for k, v in r.items()} for r in rows]
