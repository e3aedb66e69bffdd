r"""Barrier Lyapunov function (18)-(19) and the virtual control (20) of the BLF backstepping.

Per component ``i`` with barrier ``mu_i`` (``|z1_i| < mu_i``) and
``u_i = pi z1_i^2 / mu_i^2``:

* BLF (18): ``V_i = mu_i^2/pi tan(u_i/2)``; ``dV_i/dz1_i = rho_i``.
* ``rho_i = z1_i / cos^2(u_i/2)`` (the term ``-rho`` of (21)).
* ``phi_i = mu_i^2/(2 pi z1_i) sin(u_i) = (z1_i/2) sinc(u_i)`` with
  ``sinc(u) = sin(u)/u``; the removable singularity at ``z1_i = 0`` is
  handled by a Taylor series of sinc for ``|u| < 0.1`` (error below 1e-17),
  so there is no division by zero on either backend, ``phi(0) = 0`` exactly and
  ``dphi/dz1 = cos(u) - sinc(u)/2`` (= 1/2 at 0).
* Identities: ``rho_i phi_i = mu_i^2/pi tan(u_i/2) = V_i`` and, as
  ``mu -> inf``, ``V_i -> z1_i^2/2`` (19), ``phi_i -> z1_i/2``, ``rho_i -> z1_i``.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Sequence

import numpy as np

from blocks import Block, LocalContext, positive

from . import matrix2x2 as m2
from .backend_arrays import scalar_ns
from .checks import diagonal_positive

__all__ = ["sinc", "blf_value", "blf_phi", "blf_phi_derivative", "blf_rho", "BLFVirtualControl"]

_SERIES_LIMIT = 0.1


def sinc(xp: Any, u: Any) -> Any:
    """``sin(u)/u`` with value 1 at 0, singularity-free on numpy and CasADi (also under differentiation).

    Scalar ``u`` (float or CasADi SX scalar).
    """
    xp = scalar_ns(xp)
    small = xp.abs(u) < _SERIES_LIMIT
    u2 = u * u
    series = 1.0 - u2 / 6.0 * (1.0 - u2 / 20.0 * (1.0 - u2 / 42.0 * (1.0 - u2 / 72.0)))
    safe = xp.where(small, 1.0, u)
    return xp.where(small, series, xp.sin(safe) / safe)


def blf_value(xp: Any, z: Any, mu: Any) -> Any:
    """BLF (18) of one component: ``mu^2/pi tan(pi z^2 / (2 mu^2))``."""
    xp = scalar_ns(xp)
    return mu * mu / xp.pi * xp.tan(xp.pi * z * z / (2.0 * mu * mu))


def blf_phi(xp: Any, z: Any, mu: Any) -> Any:
    """``phi = mu^2/(2 pi z) sin(pi z^2/mu^2)`` of (20), computed as ``(z/2) sinc(pi z^2/mu^2)``."""
    return 0.5 * z * sinc(xp, xp.pi * z * z / (mu * mu))


def blf_phi_derivative(xp: Any, z: Any, mu: Any) -> Any:
    """``dphi/dz = cos(u) - sinc(u)/2`` with ``u = pi z^2/mu^2``."""
    s = scalar_ns(xp)
    u = s.pi * z * z / (mu * mu)
    return s.cos(u) - 0.5 * sinc(xp, u)


def blf_rho(xp: Any, z: Any, mu: Any) -> Any:
    """``rho = z / cos^2(pi z^2/(2 mu^2))`` of (21) (= dV/dz of (18))."""
    s = scalar_ns(xp)
    c = s.cos(s.pi * z * z / (2.0 * mu * mu))
    return z / (c * c)


class BLFVirtualControl(Block):
    r"""Tracking errors and the virtual control (15), (16), (20) for the reference ``x_r``.

    ``z1 = x - x_r`` (15, tracking the compliant reference of (5)),
    ``alpha1 = -K1 Phi(z1) + xdot_r`` (20), ``z2 = xdot - alpha1`` (16), and
    analytically ``alpha1dot = -K1 diag(dphi/dz1) (xdot - xdot_r) + xddot_r``.

    Parameters
    ----------
    K1 : (2, 2) array_like
        Diagonal positive gain [1/s] (paper: diag(40, 60)).
    mu : (2,) array_like
        Barrier widths ``mu_i > 0`` [m] (paper: [0.5, 0.5]).
    name : str, optional

    Ports
    -----
    inputs ``x``, ``xdot``, ``x_r``, ``xdot_r``, ``xddot_r`` (each (2,));
    outputs ``z1`` [m], ``z2`` [m/s], ``alpha1`` [m/s], ``alpha1dot`` [m/s^2],
    ``phi`` [m], ``rho`` [m] (each (2,), direct feedthrough).

    Events
    ------
    ``barrier_x``, ``barrier_y``: terminal with a
    :class:`~blocks.errors.TerminalEventError`, guard ``mu_i^2 - z1_i^2``
    falling through zero, i.e. ``|z1_i|`` reached ``mu_i`` (the BLF is infinite there).
    """

    def __init__(self, *, K1: Any = np.diag([40.0, 60.0]), mu: Sequence[float] = (0.5, 0.5),
                 name: str | None = None) -> None:
        super().__init__(name)
        self.declare_parameter("K1", K1, shape=(2, 2), check=diagonal_positive, doc="virtual-control gain [1/s]")
        self.declare_parameter("mu", mu, shape=(2,), check=positive, doc="barrier widths [m]")
        for port in ("x", "xdot", "x_r", "xdot_r", "xddot_r"):
            self.declare_input(port, 2)
        self.declare_cache("terms", self.barrier_terms, depends_on=("x", "x_r"))
        self.declare_output("z1", 2, self.calc_z1, feedthrough=("x", "x_r"))
        self.declare_output("phi", 2, self.calc_phi, feedthrough=("x", "x_r"))
        self.declare_output("rho", 2, self.calc_rho, feedthrough=("x", "x_r"))
        self.declare_output("alpha1", 2, self.calc_alpha1, feedthrough=("x", "x_r", "xdot_r"))
        self.declare_output("z2", 2, self.calc_z2, feedthrough=("x", "xdot", "x_r", "xdot_r"))
        self.declare_output("alpha1dot", 2, self.calc_alpha1dot)
        for i, axis in enumerate("xy"):
            self.declare_event(
                f"barrier_{axis}", functools.partial(self.barrier_guard, i), direction=-1,
                error=(f"barrier constraint reached: |z1_{axis}| = mu_{axis} (the tracking error of eq. (15) hit "
                       f"the barrier of the BLF (18)); increase mu or the gains K1, Kp, or start closer to x_r"))

    @staticmethod
    def barrier_guard(i: int, ctx: LocalContext) -> Any:
        """Guard of ``barrier_x`` (i = 0) / ``barrier_y`` (i = 1): ``mu_i^2 - z1_i^2``."""
        z = ctx.u["x"][i] - ctx.u["x_r"][i]
        mu = ctx.p["mu"][i]
        return mu * mu - z * z

    @staticmethod
    def _z1(ctx: LocalContext) -> tuple:
        x0, x1 = m2.vec(ctx.xp, ctx.u["x"])
        r0, r1 = m2.vec(ctx.xp, ctx.u["x_r"])
        return (x0 - r0, x1 - r1)

    # The functions below write the 2x2 arithmetic out on scalars (floats on numpy, SX on CasADi):
    # they run four times per RK4 step, and the tuple helpers cost more calls than the math.
    def barrier_terms(self, ctx: LocalContext) -> tuple:
        """Cache ``terms``: ``(z1, phi, dphi/dz1, rho, K1)`` as 2-tuples (K1 a row-major 4-tuple).

        Computed once per evaluation (it depends on ``x`` and ``x_r`` only, so
        every output can read it): each output used to redo the trigonometry.
        """
        xp = ctx.xp
        z1 = self._z1(ctx)
        mu0, mu1 = m2.vec(xp, ctx.p["mu"])
        p0, d0, h0 = _barrier_axis(xp, z1[0], mu0)
        p1, d1, h1 = _barrier_axis(xp, z1[1], mu1)
        return z1, (p0, p1), (d0, d1), (h0, h1), m2.mat(xp, ctx.p["K1"])

    def _terms(self, ctx: LocalContext) -> tuple:
        # outside an engine evaluation (a direct call) there is no cache: compute, never store
        return ctx.cache.get("terms") or self.barrier_terms(ctx)

    def _alpha1(self, ctx: LocalContext, terms: tuple) -> tuple:
        """``xdot_r - K1 phi`` (20)."""
        v0, v1 = m2.vec(ctx.xp, ctx.u["xdot_r"])
        k, (f0, f1) = terms[4], terms[1]
        return (v0 - (k[0] * f0 + k[1] * f1), v1 - (k[2] * f0 + k[3] * f1))

    def calc_z1(self, ctx: LocalContext) -> Any:
        return ctx.xp.stack(self._terms(ctx)[0])

    def calc_phi(self, ctx: LocalContext) -> Any:
        return ctx.xp.stack(self._terms(ctx)[1])

    def calc_rho(self, ctx: LocalContext) -> Any:
        return ctx.xp.stack(self._terms(ctx)[3])

    def calc_alpha1(self, ctx: LocalContext) -> Any:
        return ctx.xp.stack(self._alpha1(ctx, self._terms(ctx)))

    def calc_z2(self, ctx: LocalContext) -> Any:
        """``z2 = xdot - alpha1`` (16)."""
        a0, a1 = self._alpha1(ctx, self._terms(ctx))
        v0, v1 = m2.vec(ctx.xp, ctx.u["xdot"])
        return ctx.xp.stack((v0 - a0, v1 - a1))

    def calc_alpha1dot(self, ctx: LocalContext) -> Any:
        """``xddot_r - K1 diag(dphi/dz1) (xdot - xdot_r)``."""
        xp, u = ctx.xp, ctx.u
        terms = self._terms(ctx)
        d0, d1 = terms[2]
        k = terms[4]
        v0, v1 = m2.vec(xp, u["xdot"])
        w0, w1 = m2.vec(xp, u["xdot_r"])
        a0, a1 = m2.vec(xp, u["xddot_r"])
        e0, e1 = d0 * (v0 - w0), d1 * (v1 - w1)
        return xp.stack((a0 - (k[0] * e0 + k[1] * e1), a1 - (k[2] * e0 + k[3] * e1)))


def _barrier_axis(xp: Any, z: Any, mu: Any) -> tuple:
    """``(phi, dphi/dz, rho)`` of one component, with ``u`` and ``sinc(u)`` computed once.

    The same arithmetic as :func:`blf_phi`, :func:`blf_phi_derivative` and
    :func:`blf_rho` (so the values are identical); on numpy the series/direct
    branch of :func:`sinc` is taken instead of evaluating both.
    """
    s = scalar_ns(xp)
    mu2 = mu * mu
    u = s.pi * z * z / mu2
    if xp.symbolic:
        sc = sinc(xp, u)
    elif abs(u) < _SERIES_LIMIT:
        u2 = u * u
        sc = 1.0 - u2 / 6.0 * (1.0 - u2 / 20.0 * (1.0 - u2 / 42.0 * (1.0 - u2 / 72.0)))
    else:
        sc = math.sin(u) / u
    c = s.cos(s.pi * z * z / (2.0 * mu2))
    return 0.5 * z * sc, s.cos(u) - 0.5 * sc, z / (c * c)
