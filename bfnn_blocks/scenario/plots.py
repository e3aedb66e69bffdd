"""The figures of Section IV (Figs. 5-7) and the contact force, from a scenario result."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from blocks.files import atomic_write

from ..arm_model import TABLE_I
from .metrics import NODES, contact_phases, joint_torques

__all__ = ["paper_figures"]


def _shade_contact(ax, t, touching) -> None:
    for a, b in contact_phases(t, touching):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="tab:orange", alpha=0.12, lw=0)


def _save(fig, path: Path) -> None:
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=120))  # never a half-written figure


def paper_figures(res: Any, params: dict[str, Any], out: Path) -> list[Path]:
    """Write ``fig5_path.png``, ``fig6_tracking.png``, ``fig7_nodes.png``, ``contact_force.png`` into ``out``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    t = res.t
    x, xd, xr, f = res["arm.x"], res["traj.x_d"], res["imp.x_r"], res["wall.f"]
    x_w = float(params["x_w"])
    touching = f[:, 0] > 0.0
    files = []

    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(xd[:, 0], xd[:, 1], "k--", lw=1, label="desired $x_d$ (33)")
    ax.plot(xr[:, 0], xr[:, 1], color="tab:green", lw=1, label="impedance reference $x_r$ (5)")
    ax.plot(x[:, 0], x[:, 1], color="tab:blue", lw=1.4, label="end effector $x$")
    ax.axvline(x_w, color="tab:red", lw=2, label=f"wall $x_w$ = {x_w} m")
    ax.plot(x[0, 0], x[0, 1], "o", color="tab:blue", ms=4)
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_aspect("equal")
    ax.set_title("Fig. 5: Cartesian path")
    ax.legend(loc="lower left", fontsize="small")
    fig.tight_layout()
    files.append(out / "fig5_path.png"); _save(fig, files[-1]); plt.close(fig)

    link = {k: float(params[k]) for k in TABLE_I}
    tau = joint_torques(res["arm.q"], res["ctrl.tau_x"], link)
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, lab in enumerate("xy"):
        axs[0].plot(t, (x[:, i] - xd[:, i]) * 1e3, lw=1, label=f"${lab} - {lab}_d$")
        axs[0].plot(t, (x[:, i] - xr[:, i]) * 1e3, lw=1, ls="--", label=f"${lab} - {lab}_r$")
    axs[0].set_ylabel("tracking error [mm]"), axs[0].set_title("Fig. 6(a): tracking errors (contact shaded)")
    axs[0].legend(ncol=4, fontsize="small")
    for i in range(2):
        axs[1].plot(t, tau[:, i], lw=1, label=f"$\\tau_{i + 1}$")
    axs[1].set_ylabel("joint torque [N m]"), axs[1].set_xlabel("t [s]")
    axs[1].set_title("Fig. 6(b): control torques $J^T \\tau_x$")
    axs[1].legend(fontsize="small")
    for a in axs:
        _shade_contact(a, t, touching)
    fig.tight_layout()
    files.append(out / "fig6_tracking.png"); _save(fig, files[-1]); plt.close(fig)

    if all(n in res for n in NODES):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for key, name in zip(("$\\hat D_x$", "$\\hat C_x$", "$\\hat G_x$"), NODES):
            ax.step(t, res[name], where="post", label=key)
        ax.set_xlabel("t [s]"), ax.set_ylabel("membership nodes")
        ax.set_title("Fig. 7: nodes of the BFNN estimators")
        ax.legend()
        fig.tight_layout()
        files.append(out / "fig7_nodes.png"); _save(fig, files[-1]); plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, f[:, 0], lw=1, label="$f_{wx}$ (32)")
    kw, gm = float(params["k_w"]), float(np.atleast_1d(params["G_m"]).ravel()[0])
    ideal = gm * kw * np.maximum(xd[:, 0] - x_w, 0.0) / (gm + kw)
    ax.plot(t, ideal, "k--", lw=1, label="quasi-static admittance $G_m k_w (x_d - x_w)/(G_m + k_w)$")
    _shade_contact(ax, t, touching)
    ax.set_xlabel("t [s]"), ax.set_ylabel("contact force [N]"), ax.legend(fontsize="small")
    ax.set_title("Contact force")
    fig.tight_layout()
    files.append(out / "contact_force.png"); _save(fig, files[-1]); plt.close(fig)
    return files
