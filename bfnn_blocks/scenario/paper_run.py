"""The Section IV scenario: simulate, measure and plot the paper's closed loop.

:func:`run_paper` builds :func:`bfnn_blocks.paper_diagram`, simulates it
(20 s by default, RK4 with h = 1 ms), and writes into one folder the figures
of the paper (Fig. 5 path, Fig. 6 tracking errors and torques, Fig. 7
membership nodes) plus the contact force, ``signals.csv`` and
``metrics.json`` (with every parameter and the solver configuration).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

import blocks
from blocks.files import atomic_write, ensure_folder
from blocks.schemes import FIXED_STEP

from ..arm_model import TABLE_I
from ..diagram import PAPER_DEFAULTS, paper_diagram
from .metrics import NODES, RECORD, joint_torques, paper_metrics

__all__ = ["run_paper"]


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def run_paper(out: str | Path, *, t_final: float = 20.0, solver: str = "rk4", dt: float = 1e-3,
              fused: bool = True, progress: bool = True, plots: bool = True,
              **overrides: Any) -> dict[str, Any]:
    """Simulate Section IV and write figures, ``signals.csv`` and ``metrics.json`` into ``out``.

    Parameters
    ----------
    out : path
        Output folder (created). Every file is written atomically (:func:`blocks.files.atomic_write`):
        an interrupted run leaves complete files or none.
    t_final : float
        Simulated time [s].
    solver, dt : str, float
        Integration method and step [s].
    fused : bool
        Run through the compiled fused path (default) instead of the interpreted engine.
    **overrides
        :func:`paper_diagram` parameters (``k_w``, ``sign``, ``eps``, ``gamma``, ``model``, ...).

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.
    """
    out = ensure_folder(out)  # before the run: a bad folder is reported at once, not after 20 s
    params = {**PAPER_DEFAULTS, **overrides}
    d = paper_diagram(**overrides)
    record = RECORD + (NODES if params["model"] == "bfnn" else [])
    t0 = time.perf_counter()
    step = {"dt": dt} if solver in FIXED_STEP else {}  # adaptive solvers choose their own steps
    res = blocks.simulate(d, t_final, solver=solver, **step, record=record, fused=fused and solver in FIXED_STEP,
                          progress=progress)
    runtime = time.perf_counter() - t0
    metrics = paper_metrics(res, params)
    metrics["runtime_s"] = runtime
    metrics["compile_s"] = float(res.stats.get("compile_s", 0.0))  # one-time, part of runtime_s
    metrics["engine"] = "fused" if fused else "interpreted"
    metrics["status"] = res.status
    metrics["events"] = [e.to_dict() for e in res.events]
    metrics["scenario"] = _json_ready({k: v for k, v in params.items()})
    metrics["parameters"] = res.params
    metrics["solver"] = res.solver
    _write_signals(out / "signals.csv", res, params)
    atomic_write(out / "metrics.json", lambda fh: fh.write(json.dumps(_json_ready(metrics), indent=2).encode()))
    if plots:
        from .plots import paper_figures
        paper_figures(res, params, out)
    return metrics


def _write_signals(path: Path, res: blocks.Result, params: dict[str, Any]) -> None:
    link = {k: float(params[k]) for k in TABLE_I}
    tau = joint_torques(res["arm.q"], res["ctrl.tau_x"], link)
    cols = [res.t, res["arm.x"][:, 0], res["arm.x"][:, 1], res["traj.x_d"][:, 0], res["traj.x_d"][:, 1],
            res["imp.x_r"][:, 0], res["imp.x_r"][:, 1], res["wall.f"][:, 0], tau[:, 0], tau[:, 1]]
    names = ["t", "x", "y", "x_d", "y_d", "x_r", "y_r", "f_x", "tau_1", "tau_2"]
    for key, name in zip("DCG", NODES):
        names.append(f"nodes_{key}")
        cols.append(res[name] if name in res else np.zeros_like(res.t))
    data = np.column_stack(cols)

    def write(fh):
        fh.write((",".join(names) + "\n").encode())
        np.savetxt(fh, data, delimiter=",", fmt="%.10g")

    atomic_write(path, write)
