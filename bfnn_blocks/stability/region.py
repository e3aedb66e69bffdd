"""A certified region of attraction of the paper's loop, regulating to a fixed point, by :mod:`blocks.stability`.

The loop: the arm (1) under control law (21) with the exact model (``model="true"``), the BLF virtual
control (15)-(20) tracking a fixed target ``x_d = x(q*)`` directly (no wall, so no impedance reference:
``x_r = x_d``, ``xdot_r = xddot_r = 0``), the switching term as ``tanh(z2 / eps)``. Its state is the arm's
``(q, qdot)``; the equilibrium is ``(q*, 0)`` exactly. :func:`certified_region` proves ``Vdot < 0`` on a
level set of the Lyapunov function of the linearization (A'P + PA = -I) by interval branch-and-bound and
bounds the Cartesian tracking error ``|z1|`` over it, to compare with what the barrier (18)-(20) promises:
``|z1_i| < mu_i`` at all times for every start inside the barrier.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import blocks
from blocks import library as L

from ..arm import PAPER_Q0, TwoLinkArm
from ..arm_model import TABLE_I, forward_kinematics
from ..blf import BLFVirtualControl
from ..control_law import ControlLaw
from ..trajectory import FixedTarget

__all__ = ["regulation_diagram", "kinematic_diagram", "barrier_V", "certified_region", "CertifiedRegion"]


def regulation_diagram(*, q_star: Sequence[float] = PAPER_Q0, K1: Sequence[float] = (40.0, 60.0),
                       Kp: Sequence[float] = (80.0, 80.0), Kr: Sequence[float] = (20.0, 20.0),
                       mu: Sequence[float] = (0.5, 0.5), eps: float = 1.0) -> blocks.Diagram:
    """The arm under (21) with the exact model, regulating to ``x(q*)``, without the wall.

    Parameters
    ----------
    q_star : (2,) [rad]
        Joint angles of the set point (the arm starts there: the default context is the equilibrium).
    K1, Kp, Kr : (2,)
        Diagonal gains [1/s], [N s/m], [N] (the paper's by default).
    mu : (2,) [m]
        Barrier widths.
    eps : float [m/s]
        Boundary layer of ``tanh(z2 / eps)`` (the paper gives none; 1 m/s keeps the loop's slowest and fastest
        rates within a factor of 5).

    Returns
    -------
    blocks.Diagram
        Blocks ``traj``, ``arm``, ``blf``, ``ctrl``, ``zero``; 4 continuous states ``arm.x``.
    """
    link = dict(TABLE_I)
    q = np.asarray(q_star, dtype=float)
    x_d = np.asarray(forward_kinematics(blocks.backend.NUMPY, q, link), dtype=float).ravel()
    b = blocks.DiagramBuilder(name="regulation")
    b.add(FixedTarget(point=tuple(x_d), name="traj"))
    b.add(TwoLinkArm(q0=q, qdot0=(0.0, 0.0), name="arm", **link))
    b.add(BLFVirtualControl(K1=np.diag(K1), mu=tuple(mu), name="blf"))
    b.add(ControlLaw(Kp=np.diag(Kp), Kr=np.diag(Kr), eps=eps, sign="tanh", model="true", name="ctrl", **link))
    b.add(L.Constant(np.zeros(2), name="zero"))
    for src, dst in (("traj.x_d", "blf.x_r"), ("traj.xdot_d", "blf.xdot_r"), ("traj.xddot_d", "blf.xddot_r"),
                     ("arm.x", "blf.x"), ("arm.xdot", "blf.xdot"), ("blf.rho", "ctrl.rho"), ("blf.z2", "ctrl.z2"),
                     ("blf.alpha1", "ctrl.alpha1"), ("blf.alpha1dot", "ctrl.alpha1dot"), ("zero.y", "ctrl.tau_e"),
                     ("ctrl.tau_x", "arm.tau_x"), ("arm.q", "ctrl.q"), ("arm.qdot", "ctrl.qdot")):
        b.connect(src, dst)
    return b.build()


def kinematic_diagram(*, target: Sequence[float] = (1.0, 1.0), K1: Sequence[float] = (40.0, 60.0),
                      mu: Sequence[float] = (0.5, 0.5)) -> blocks.Diagram:
    """The outer loop of the backstepping design with an ideal inner loop: ``xdot = alpha1`` of (20).

    An integrator holds the end-effector position ``x`` (started at the target); the BLF block
    (15)-(20) computes ``alpha1 = xdot_r - K1 phi(z1)`` with ``z1 = x - x_d``; ``z2 = 0``. Per axis
    ``z1' = -k1 phi(z1)`` with ``phi = mu^2 / (2 pi z) sin(pi z^2 / mu^2)``: decreasing inside the barrier
    ``|z1_i| < mu_i``, at rest on it.

    Returns
    -------
    blocks.Diagram
        Blocks ``traj``, ``pos`` (2 states: x [m]), ``blf``.
    """
    b = blocks.DiagramBuilder(name="kinematic")
    b.add(FixedTarget(point=tuple(target), name="traj"))
    b.add(L.Integrator(x0=np.asarray(target, dtype=float), name="pos"))
    b.add(BLFVirtualControl(K1=np.diag(K1), mu=tuple(mu), name="blf"))
    for src, dst in (("traj.x_d", "blf.x_r"), ("traj.xdot_d", "blf.xdot_r"), ("traj.xddot_d", "blf.xddot_r"),
                     ("pos.y", "blf.x"), ("blf.alpha1", "blf.xdot"), ("blf.alpha1", "pos.u")):
        b.connect(src, dst)
    return b.build()


def barrier_V(mu: Sequence[float] = (0.5, 0.5), target: Sequence[float] = (1.0, 1.0)):
    """The BLF (18), ``sum_i mu_i^2 / pi tan(pi z1_i^2 / (2 mu_i^2))``, as a function of the position state."""
    def V(x: Any) -> Any:
        import casadi as ca
        return sum(m * m / np.pi * ca.tan(np.pi * (x[i] - target[i]) ** 2 / (2 * m * m)) for i, m in enumerate(mu))
    return V


@dataclass
class CertifiedRegion:
    """What :func:`certified_region` found.

    Attributes
    ----------
    kinematic : blocks.stability.RegionOfAttraction
        The proven region of the outer loop (:func:`kinematic_diagram`) with the quadratic V of its
        linearization.
    barrier : blocks.stability.StabilityVerdict
        ``check`` of the BLF (18) itself as V on the outer loop, at level ``barrier_rho``.
    barrier_rho : float
    barrier_reach : ndarray
        ``|z1_i|`` where the BLF's level set meets each axis [m].
    arm : blocks.stability.StabilityVerdict or None
        ``check`` of the full arm loop (:func:`regulation_diagram`, 4 states) with the quadratic V of its
        linearization at ``arm_rho``.
    arm_rho : float
    mu : ndarray
        The barrier widths [m].
    seconds : float
    """

    kinematic: Any
    barrier: Any
    barrier_rho: float
    barrier_reach: np.ndarray
    arm: Any
    arm_rho: float
    mu: np.ndarray
    seconds: float

    def format(self) -> str:
        k = self.kinematic
        reach = np.sqrt(k.rho / np.array([float(k.V_at(np.array([[k.x_op[0] + 1.0, k.x_op[1]]]))[0]),
                                          float(k.V_at(np.array([[k.x_op[0], k.x_op[1] + 1.0]]))[0])]))
        lines = ["certified regions (blocks.stability: outward-rounded interval branch-and-bound, not samples):",
                 f"  outer loop xdot = alpha1 (15)-(20), quadratic V of the linearization: proven on {{V <= "
                 f"{k.rho:.7g}}}, reaching |z1| = {np.round(reach, 4).tolist()} m on the axes (an ellipse inside "
                 f"the barrier box |z1_i| < mu_i = {self.mu.tolist()} m, {k.area / np.prod(2 * self.mu):.0%} of its "
                 f"area); equilibria on the barrier bound it (V = {np.round(k.equilibria_V[:2], 7).tolist()})",
                 f"  the same loop, the BLF (18) as V: {self.barrier.verdict} at V <= {self.barrier_rho:g}, reaching "
                 f"|z1| = {np.round(self.barrier_reach, 4).tolist()} m on the axes: the barrier's promise (every "
                 f"start inside the barrier stays inside and converges) holds there"]
        if self.arm is not None:
            a = self.arm
            line = (f"  arm under (21), exact model, tanh(z2/eps), regulating to a fixed point (4 states), quadratic V "
                    f"of the linearization at V <= {self.arm_rho:g}: {a.verdict}")
            if a.counterexample is not None:
                line += (f" at q - q* = {np.round(a.counterexample.x[:2] - a.x_op[:2], 5).tolist()} rad, qdot = "
                         f"{np.round(a.counterexample.x[2:], 4).tolist()} rad/s (Vdot = {a.counterexample.Vdot:.3g} > 0):"
                         f" this certificate holds only within about 0.01 rad of the set point, far inside what the "
                         f"barrier promises")
            lines.append(line)
        lines.append(f"  ({self.seconds:.0f} s)")
        return "\n".join(lines)


def certified_region(*, barrier_rho: float = 0.5, arm: bool = True, arm_rho: float = 1e-3,
                     mu: Sequence[float] = (0.5, 0.5), K1: Sequence[float] = (40.0, 60.0)) -> CertifiedRegion:
    """Prove regions of attraction of the paper's loops (see :class:`CertifiedRegion`).

    Parameters
    ----------
    barrier_rho : float
        Level of the BLF (18) checked on the outer loop.
    arm : bool
        Also check the full arm loop (a counterexample search and, if none is found, branch-and-bound).
    arm_rho : float
        Its level of the quadratic V.
    mu, K1 : (2,)
        Barrier widths [m] and virtual-control gains [1/s].

    Returns
    -------
    CertifiedRegion
    """
    from blocks.stability import check, region_of_attraction

    t0 = time.perf_counter()
    d = kinematic_diagram(K1=K1, mu=mu)
    kin = region_of_attraction(d, simulate_grid=0)
    bar = check(d, V=barrier_V(mu), rho=barrier_rho, simulate=False, sos=False)
    m = np.asarray(mu, dtype=float)
    reach = m * np.sqrt(2.0 / np.pi * np.arctan(np.pi * barrier_rho / m ** 2))  # V1_i(z) = rho on an axis
    arm_verdict = None
    if arm:
        arm_verdict = check(regulation_diagram(K1=K1, mu=mu), rho=arm_rho, simulate=False, sos=False,
                            max_boxes=200_000)
    return CertifiedRegion(kin, bar, barrier_rho, reach, arm_verdict, arm_rho, m, time.perf_counter() - t0)
