"""Draws docs/figures/stability_regions.png: certified level sets over the simulated region of attraction.

Run: python docs/stability_figure.py [OUT_DIR]   (default docs/figures)

Three loops of the stability guide: reverse-time Van der Pol (quadratic V and a searched quartic V), the cubic
loop, and the inverted pendulum under saturated PD control. Grey dots: initial states whose simulation
converges to the equilibrium (fixed-step RK4, a sample of the true region); coloured curves: the level sets
``{V = rho}`` that ``blocks.stability.region_of_attraction`` proves.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from blocks.stability import region_of_attraction  # noqa: E402
from tests.stability._systems import cubic, diagram, pendulum_field, saturated_pendulum, vdp  # noqa: E402


def converged(f, X, t_final=20.0, h=0.01):
    E = X.T.copy()
    with np.errstate(all="ignore"):
        for _ in range(int(t_final / h)):
            k1 = np.array(f(np, *E), dtype=float)
            k2 = np.array(f(np, *(E + 0.5 * h * k1)), dtype=float)
            k3 = np.array(f(np, *(E + 0.5 * h * k2)), dtype=float)
            k4 = np.array(f(np, *(E + h * k3)), dtype=float)
            E = np.where(np.abs(E) > 1e3, np.nan, E + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.all(np.isfinite(E), axis=0) & (np.linalg.norm(E, axis=0) < 1e-3)


def panel(ax, title, f, regions, half):
    g = [np.linspace(-h, h, 121) for h in half]
    X = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 2)
    ok = converged(f, X)
    ax.scatter(X[ok, 0], X[ok, 1], s=1.5, c="0.75", label="simulated: converges")
    G = [np.linspace(-h, h, 400) for h in half]
    XX, YY = np.meshgrid(*G, indexing="ij")
    for (label, roa), colour in zip(regions, ("C0", "C3", "C2")):
        Z = roa.V_at(np.c_[XX.ravel(), YY.ravel()]).reshape(XX.shape)
        ax.contour(XX, YY, Z, levels=[roa.rho], colors=colour)
        ax.plot([], [], color=colour, label=f"{label}: rho = {roa.rho:.6g}, area {roa.area:.3g}")
    ax.set_title(title)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.legend(loc="lower left", fontsize=7)


def main(out: str = str(ROOT / "docs" / "figures")) -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    dv = diagram(vdp)
    panel(axes[0], "reverse-time Van der Pol", vdp,
          [("quadratic V", region_of_attraction(dv, simulate_grid=0, equilibria=False)),
           ("searched quartic V", region_of_attraction(dv, degree=4, iterations=5, simulate_grid=0,
                                                       equilibria=False))], (3.0, 3.0))
    panel(axes[1], "cubic loop", cubic,
          [("quadratic V", region_of_attraction(diagram(cubic), simulate_grid=0, equilibria=False))], (6.0, 6.0))
    panel(axes[2], "inverted pendulum, saturated PD (theta, omega)", pendulum_field,
          [("quadratic V", region_of_attraction(saturated_pendulum(), simulate_grid=0, equilibria=False))],
          (1.2, 1.5))
    fig.tight_layout()
    path = Path(out) / "stability_regions.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
