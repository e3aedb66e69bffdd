"""The heat maps of the (Gamma, delta) study: one panel per figure of merit, the claims region outlined."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from blocks.files import atomic_write

__all__ = ["study_figure"]

# (column, title, colour scale); errors and torques span decades, so their colours are logarithmic
PANELS = [("free_rms_mm", "free-space RMS error vs $x_d$ [mm]", "log"),
          ("contact_rms_xr_mm", "contact RMS error vs $x_r$ [mm]", "log"),
          ("contact_force_peak_N", "contact-force peak [N]", "lin"),
          ("torque_peak_Nm", "joint-torque peak [N m]", "log"),
          ("nodes_total", "nodes at the end, D + C + G", "lin")]
CLAIM_LETTERS = {"free": "F", "contact": "C", "oscillations": "O", "torque": "T"}


def _ticks(values: list[float]) -> list[str]:
    return ["0" if v == 0 else f"{v:.2g}" for v in values]


def _outline(ax, mask: np.ndarray, **style: Any) -> None:
    """Draw the boundary of the cells where ``mask`` is true (cell (i, j) spans j +- 0.5, i +- 0.5)."""
    m = np.pad(mask.astype(bool), 1)
    for i in range(m.shape[0] - 1):
        for j in range(m.shape[1] - 1):
            if m[i, j] != m[i + 1, j]:  # a horizontal edge between row i-1 and row i (original indices)
                ax.plot([j - 1.5, j - 0.5], [i - 0.5, i - 0.5], **style)
            if m[i, j] != m[i, j + 1]:
                ax.plot([j - 0.5, j - 0.5], [i - 1.5, i - 0.5], **style)


def _index(values: list[float], target: float) -> int | None:
    hits = [k for k, v in enumerate(values) if math.isclose(v, target, rel_tol=1e-9, abs_tol=1e-12)]
    return hits[0] if hits else None


def _marks(ax, result: Any) -> None:
    """The paper's point (Gamma = 1, delta scale 1) and the guide's learning point (Gamma = 100, delta = 0)."""
    for (g, s), style, label in (((1.0, 1.0), dict(marker="*", ms=13, mfc="white", mec="black"), "paper"),
                                 ((100.0, 0.0), dict(marker="o", ms=8, mfc="none", mec="white", mew=2),
                                  "Γ = 100, δ = 0")):
        j, i = _index(result.gammas, g), _index(result.delta_scales, s)
        if i is not None and j is not None:
            ax.plot(j, i, ls="none", label=label, **style)


def study_figure(result: Any, path: str | Path) -> Path:
    """Write the heat maps of a :class:`~bfnn_blocks.scenario.study.StudyResult` as one PNG.

    Parameters
    ----------
    result : StudyResult
        The study's grid.
    path : path
        The PNG to write (atomically).

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize

    ng, ns = len(result.gammas), len(result.delta_scales)
    hold = result.grid("claims_all") > 0.5
    failed = np.isnan(result.grid("free_rms_mm")) & np.isnan(result.grid("torque_peak_Nm"))
    count = sum((result.grid(f"claims_{k}") > 0.5).astype(int) for k in CLAIM_LETTERS)
    fig, axs = plt.subplots(2, 3, figsize=(16, 10), constrained_layout=True)
    c = result.claims
    fig.suptitle(f"Section IV over (Γ, δ), {len(result.rows)} runs of {result.settings['t_final']:g} s "
                 f"(RK4, h = {result.settings['dt']:g} s); δ = s · (1.5, 1.5, 2.0) 1/s for D, C, G; hatched: "
                 f"the run ended with an error (study.csv says which)\nsolid outline: all the paper's claims hold (free ≤ "
                 f"{c.max_free_mm:g} mm, contact ≤ {c.max_contact_mm:g} mm, ≤ {c.max_force_peaks:g} force "
                 f"oscillations per contact, torque ≤ {c.max_torque_Nm:g} N m): {int(hold.sum())} points; "
                 f"dashed: all but one hold", fontsize=10)
    for ax, (name, title, scale) in zip(axs.flat, PANELS):
        z = result.grid(name)
        finite = z[np.isfinite(z)]
        if scale == "log" and finite.size and finite.min() > 0:
            norm = LogNorm(finite.min(), finite.max())
        else:
            norm = Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1))
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap="viridis", norm=norm,
                       interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.9)
        ax.set_title(title)
        _decorate(ax, result, hold, failed, count)
    ax = axs.flat[len(PANELS)]
    im = ax.imshow(np.where(failed, np.nan, count), origin="lower", aspect="auto", cmap="RdYlGn", vmin=0, vmax=4,
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.9, ticks=range(5))
    for i in range(ns):
        for j in range(ng):
            if failed[i, j]:
                continue
            miss = "".join(letter for k, letter in CLAIM_LETTERS.items()
                           if result.grid(f"claims_{k}")[i, j] < 0.5)
            ax.text(j, i, miss, ha="center", va="center", fontsize=5.5)
    ax.set_title("claims that hold (of 4); letters: failed\nF free error, C contact error, O oscillations, "
                 "T torque", fontsize=9)
    _decorate(ax, result, hold, failed, count)
    axs.flat[0].legend(loc="upper right", fontsize=8, framealpha=0.8)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
    plt.close(fig)
    return Path(path)


def _decorate(ax, result: Any, hold: np.ndarray, failed: np.ndarray, count: np.ndarray) -> None:
    from matplotlib.patches import Rectangle
    ng, ns = len(result.gammas), len(result.delta_scales)
    for i, j in zip(*np.nonzero(failed)):  # a run that ended with an error: hatched grey
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="lightgrey", edgecolor="grey", hatch="xx", lw=0))
    _outline(ax, (count >= len(CLAIM_LETTERS) - 1) & ~failed, color="black", lw=1.3, ls="--")
    _outline(ax, hold, color="black", lw=2.6)
    _marks(ax, result)
    ax.set_xticks(range(ng), _ticks(result.gammas), rotation=90, fontsize=7)
    ax.set_yticks(range(ns), _ticks(result.delta_scales), fontsize=7)
    ax.set_xlabel("adaptation gain Γ (all three networks)")
    ax.set_ylabel("δ scale s (1 = the paper's)")
    ax.set_xlim(-0.5, ng - 0.5), ax.set_ylim(-0.5, ns - 0.5)
