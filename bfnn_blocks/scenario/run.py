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
from types import SimpleNamespace
from typing import Any

import numpy as np

import blocks
from blocks.files import atomic_write, ensure_folder

from ..arm_model import TABLE_I, arm_terms
from ..diagram import PAPER_DEFAULTS, paper_diagram

__all__ = ["run_paper", "paper_metrics", "contact_phases", "RECORD"]

RECORD = ["arm.x", "arm.q", "traj.x_d", "imp.x_r", "wall.f", "ctrl.tau_x", "blf.z1"]
NODES = ["est_D.nodes", "est_C.nodes", "est_G.nodes"]


def contact_phases(t: np.ndarray, in_contact: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of consecutive samples in contact."""
    edges = np.diff(np.concatenate([[0], in_contact.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), stops.tolist()))


# element-wise numpy math for the model's scalar formulas, applied to whole time series at once
_SERIES = SimpleNamespace(symbolic=True, sin=np.sin, cos=np.cos, tan=np.tan, tanh=np.tanh, exp=np.exp,
                          sqrt=np.sqrt, abs=np.abs, where=np.where, sign=np.sign, maximum=np.maximum,
                          minimum=np.minimum, pi=np.pi)


def joint_torques(q: np.ndarray, tau_x: np.ndarray, link: dict[str, float]) -> np.ndarray:
    """Joint torques ``J(q)^T tau_x`` of the Cartesian control force [N m], shape (n, 2)."""
    zero = np.zeros(len(q))
    j11, j12, j21, j22 = arm_terms(_SERIES, (q[:, 0], q[:, 1]), (zero, zero), link, scalars=True).J
    return np.column_stack([j11 * tau_x[:, 0] + j21 * tau_x[:, 1], j12 * tau_x[:, 0] + j22 * tau_x[:, 1]])


def paper_metrics(res: blocks.Result, params: dict[str, Any], settle: float = 2.0) -> dict[str, Any]:
    """The scenario's figures of merit (see the README for definitions).

    Parameters
    ----------
    res : Result
        A run recorded with :data:`RECORD` (and :data:`NODES` in BFNN mode).
    params : dict
        The :func:`paper_diagram` values used.
    settle : float
        Samples before this time [s] are excluded from the error statistics.
    """
    t = res.t
    x, xd, xr = res["arm.x"], res["traj.x_d"], res["imp.x_r"]
    f = res["wall.f"]
    x_w = float(params["x_w"])
    late = t >= settle
    free = late & (xd[:, 0] <= x_w) & (x[:, 0] <= x_w)
    contact = late & (xd[:, 0] > x_w) & (x[:, 0] > x_w)
    e_free = np.linalg.norm(x - xd, axis=1)[free] * 1e3
    e_contact = np.linalg.norm(x - xr, axis=1)[contact] * 1e3
    touching = f[:, 0] > 0.0
    phases = contact_phases(t, touching)
    dt = np.diff(t)
    impulses = []
    for a, b in phases:
        seg = slice(a, min(b + 1, len(t)))
        ff = f[seg, 0]
        impulses.append(float(np.sum(0.5 * (ff[1:] + ff[:-1]) * dt[a:a + len(ff) - 1])) if len(ff) > 1 else 0.0)
    link = {k: float(params[k]) for k in TABLE_I}
    tau = joint_torques(res["arm.q"], res["ctrl.tau_x"], link)
    z1 = res["blf.z1"]
    m: dict[str, Any] = {
        "free_rms_mm": float(np.sqrt(np.mean(e_free ** 2))) if e_free.size else None,
        "free_max_mm": float(e_free.max()) if e_free.size else None,
        "contact_rms_xr_mm": float(np.sqrt(np.mean(e_contact ** 2))) if e_contact.size else None,
        "contact_max_xr_mm": float(e_contact.max()) if e_contact.size else None,
        "max_abs_z1": np.abs(z1).max(axis=0).tolist(),
        "mu": list(np.broadcast_to(np.asarray(params["mu"], dtype=float), (2,))),
        "first_contact_s": float(t[phases[0][0]]) if phases else None,
        "contact_phases": len(phases),
        "contact_force_peak_N": float(f[:, 0].max()),
        "contact_impulse_Ns": impulses,
        "torque_peak_Nm": np.abs(tau).max(axis=0).tolist(),
    }
    if all(n in res for n in NODES):
        finals, last = {}, {}
        for key, name in zip("DCG", NODES):
            n = res[name]
            finals[key] = int(round(float(n[-1])))
            grew = np.flatnonzero(np.diff(n) > 0.5)
            last[key] = float(t[grew[-1] + 1]) if grew.size else None
        m["nodes_final"], m["nodes_last_added_s"] = finals, last
    return m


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
    step = {"dt": dt} if solver in ("rk4", "euler") else {}  # adaptive solvers choose their own steps
    res = blocks.simulate(d, t_final, solver=solver, **step, record=record, fused=fused and solver in ("rk4", "euler"),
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
