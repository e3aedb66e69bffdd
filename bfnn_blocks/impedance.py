r"""Target impedance (5) as a reference generator: the compliant reference x_r."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from blocks import Block, LocalContext, finite, positive_definite

from . import matrix2x2 as m2
from .checks import symmetric_psd

__all__ = ["ImpedanceReference"]


class ImpedanceReference(Block):
    r"""Integrates the target impedance (5) driven by the measured contact force.

    Eq. (5) of the paper relates the desired trajectory x_d, the motion and
    the contact force. Written for the reference ``x_r`` that the controller
    tracks, it is the admittance::

        D_m (xddot_r - xddot_d) + C_m (xdot_r - xdot_d) + G_m (x_r - x_d) = -f_e

    Sign: ``f_e`` is the force the end effector presses on the environment
    (the :class:`~bfnn_blocks.wall.Wall` output, positive along +x into a wall
    at ``x_w``). The reference must *yield* to it, i.e. move against ``f_e``,
    hence ``-f_e`` on the right. At rest against a wall of stiffness ``k_w``
    with perfect tracking (``x = x_r``), ``f_e = k_w (x_r - x_w)`` and
    ``G_m (x_r - x_d) = -k_w (x_r - x_w)``, so::

        x_r = (G_m x_d + k_w x_w) / (G_m + k_w)
        f_e = G_m k_w (x_d - x_w) / (G_m + k_w)

    (per axis, diagonal G_m): a spring G_m in series with the wall. With the
    opposite sign the reference would push further into the wall and the
    contact would diverge for ``k_w > G_m``. The paper's form (5) with ``x``
    in place of ``x_r`` is this same relation multiplied by -1.

    Parameters
    ----------
    D_m : (2, 2) array_like
        Target inertia [kg], symmetric positive definite (paper: 0.1 I).
    C_m : (2, 2) array_like
        Target damping [N s/m], symmetric positive semi-definite (paper: 20 I).
    G_m : (2, 2) array_like
        Target stiffness [N/m], symmetric positive semi-definite (paper: 100 I).
    x_r0 : (2,) array_like
        Initial reference [m]. Use ``x_d(0)`` (the design choice here: a
        parameter, because an initial state cannot read an input); for the
        circle (33) that is ``[0.7, 1.0]``, the default.
    xdot_r0 : (2,) array_like
        Initial reference velocity [m/s]; ``xdot_d(0)`` = ``[0, 0.3]`` for (33), the default.
        With both equal to x_d(0), xdot_d(0), x_r = x_d exactly while f_e = 0.
    name : str, optional

    Ports
    -----
    inputs ``f_e`` (2,) [N], ``x_d`` (2,) [m], ``xdot_d`` (2,) [m/s], ``xddot_d`` (2,) [m/s^2];
    outputs ``x_r`` (2,) [m], ``xdot_r`` (2,) [m/s] (state only), ``xddot_r`` (2,) [m/s^2]
    (feedthrough from every input). State ``[x_r, xdot_r]`` (4,).
    """

    def __init__(self, *, D_m: Any = 0.1 * np.eye(2), C_m: Any = 20.0 * np.eye(2), G_m: Any = 100.0 * np.eye(2),
                 x_r0: Sequence[float] = (0.7, 1.0), xdot_r0: Sequence[float] = (0.0, 0.3),
                 name: str | None = None) -> None:
        super().__init__(name)
        self.declare_parameter("D_m", D_m, shape=(2, 2), check=positive_definite, doc="target inertia [kg]")
        self.declare_parameter("C_m", C_m, shape=(2, 2), check=symmetric_psd, doc="target damping [N s/m]")
        self.declare_parameter("G_m", G_m, shape=(2, 2), check=symmetric_psd, doc="target stiffness [N/m]")
        self.declare_parameter("x_r0", x_r0, shape=(2,), check=finite, doc="initial reference [m]")
        self.declare_parameter("xdot_r0", xdot_r0, shape=(2,), check=finite, doc="initial reference velocity [m/s]")
        self.declare_state(4, initial=self._initial_state)
        for port in ("f_e", "x_d", "xdot_d", "xddot_d"):
            self.declare_input(port, 2)
        self.declare_output("x_r", 2, self.calc_x_r, feedthrough=())
        self.declare_output("xdot_r", 2, self.calc_xdot_r, feedthrough=())
        # the acceleration is needed by the output and the derivatives: computed once per evaluation
        self.declare_cache("xddot_r", self._xddot_r, depends_on=("f_e", "x_d", "xdot_d", "xddot_d"))
        self.declare_output("xddot_r", 2, self.calc_xddot_r)

    @staticmethod
    def _initial_state(p: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([p["x_r0"], p["xdot_r0"]])

    def calc_x_r(self, ctx: LocalContext) -> Any:
        return ctx.x[0:2]

    def calc_xdot_r(self, ctx: LocalContext) -> Any:
        return ctx.x[2:4]

    def calc_xddot_r(self, ctx: LocalContext) -> Any:
        """``xddot_r = xddot_d - D_m^-1 (f_e + C_m (xdot_r - xdot_d) + G_m (x_r - x_d))``."""
        return m2.to_vec(ctx.xp, ctx.cache.get("xddot_r") or self._xddot_r(ctx))

    def _xddot_r(self, ctx: LocalContext) -> tuple:
        # the arithmetic of the matrix2x2 helpers (mv, minv, vadd, vsub) written out on scalars: this runs
        # four times per RK4 step and the helper calls cost more than the math
        xp, u, p = ctx.xp, ctx.u, ctx.p
        x0, x1, v0, v1 = (ctx.x[0], ctx.x[1], ctx.x[2], ctx.x[3]) if xp.symbolic else ctx.x.tolist()
        d0, d1 = m2.vec(xp, u["x_d"])
        e0, e1 = x0 - d0, x1 - d1
        d0, d1 = m2.vec(xp, u["xdot_d"])
        g0, g1 = v0 - d0, v1 - d1
        c, k, m = m2.mat(xp, p["C_m"]), m2.mat(xp, p["G_m"]), m2.mat(xp, p["D_m"])
        f0, f1 = m2.vec(xp, u["f_e"])
        r0 = (f0 + (c[0] * g0 + c[1] * g1)) + (k[0] * e0 + k[1] * e1)
        r1 = (f1 + (c[2] * g0 + c[3] * g1)) + (k[2] * e0 + k[3] * e1)
        det = m[0] * m[3] - m[1] * m[2]
        i0, i1, i2, i3 = m[3] / det, -m[1] / det, -m[2] / det, m[0] / det
        a0, a1 = m2.vec(xp, u["xddot_d"])
        return (a0 - (i0 * r0 + i1 * r1), a1 - (i2 * r0 + i3 * r1))

    def derivatives(self, ctx: LocalContext) -> Any:
        a = ctx.cache.get("xddot_r") or self._xddot_r(ctx)
        return ctx.xp.stack([ctx.x[2], ctx.x[3], a[0], a[1]])
