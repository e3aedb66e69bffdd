"""The Section IV scenario's figures of merit, from a result: tracking errors, contact phases and impulses,
joint torques, node counts (:func:`paper_metrics`), and the signals a run records for them (:data:`RECORD`)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

import blocks

from ..arm_model import TABLE_I, jacobian_terms

__all__ = ["paper_metrics", "contact_phases", "joint_torques", "RECORD", "NODES"]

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
    j11, j12, j21, j22 = jacobian_terms(_SERIES, q[:, 0], q[:, 1], link)
    return np.column_stack([j11 * tau_x[:, 0] + j21 * tau_x[:, 1], j12 * tau_x[:, 0] + j22 * tau_x[:, 1]])


def paper_metrics(res: blocks.Result, params: dict[str, Any], settle: float = 2.0) -> dict[str, Any]:
    """The scenario's figures of merit (defined in the guide page "Section IV reproduced").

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
