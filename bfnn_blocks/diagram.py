r"""The closed loop of Section IV as one diagram: :func:`paper_diagram`.

Signal flow (Fig. 3): trajectory (33) -> impedance reference (5) -> BLF
virtual control (15)-(20) -> control law (21) -> arm (1) -> wall (32), with
the three growing estimators (10)-(14), (22), (26) feeding the control law in
``model="bfnn"`` mode. The wall force is the measured contact force: it
drives the impedance reference, is compensated in (21) (``+tau_e``) and acts
on the arm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import blocks
from blocks.errors import ParameterError, suggest

from .arm import PAPER_Q0, TwoLinkArm
from .arm_model import TABLE_I, forward_kinematics
from .blf import BLFVirtualControl
from .control_law import ControlLaw
from .estimator import CoriolisEstimator, GravityEstimator, InertiaEstimator
from .impedance import ImpedanceReference
from .trajectory import DesiredTrajectory, FixedTarget
from .wall import Wall

__all__ = ["PAPER_DEFAULTS", "paper_diagram"]

PAPER_DEFAULTS: dict[str, Any] = {
    # Section IV
    "x_w": 1.1, "k_w": 1000.0,
    "D_m": 0.1, "C_m": 20.0, "G_m": 100.0,
    "K1": (40.0, 60.0), "Kr": (20.0, 20.0), "Kp": (80.0, 80.0), "mu": (0.5, 0.5),
    "delta_D": 1.5, "delta_C": 1.5, "delta_G": 2.0,
    "Theta_D": 0.3, "Theta_C": 0.5, "Theta_G": 0.2,
    "q0": PAPER_Q0, "qdot0": (0.0, 0.0),
    # not given by the paper
    "gamma": 1.0, "eta_D": None, "eta_C": None, "eta_G": None, "N_max": 16,
    "capacity_policy": "error", "growth_period": 1e-3,
    "sign": "sgn", "eps": 0.01, "model": "bfnn",
    # trajectory (33); target=(x, y) replaces the circle by a fixed set point
    "center": (1.0, 1.0), "radius": 0.3, "omega": 1.0, "target": None,
    # Table I
    **TABLE_I,
}
"""Default values of :func:`paper_diagram` (the paper's where it gives one)."""


def _gain(name: str, value: Any) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(2, float(a))
    if a.ndim == 1:
        if a.shape != (2,):
            raise ParameterError(f"paper_diagram: '{name}' must be a scalar, a 2-vector (diagonal) or a 2x2 "
                                 f"matrix, got shape {a.shape}", parameter=name)
        a = np.diag(a)
    return a


def paper_diagram(**overrides: Any) -> blocks.Diagram:
    """Build the closed loop of Section IV with the paper's values as defaults.

    Parameters
    ----------
    **overrides
        Any key of :data:`PAPER_DEFAULTS`: ``x_w`` [m], ``k_w`` [N/m],
        ``D_m, C_m, G_m`` (scalar, diagonal 2-vector or 2x2), ``K1, Kr, Kp``
        (same), ``mu`` (2,) [m], ``delta_D, delta_C, delta_G``,
        ``Theta_D, Theta_C, Theta_G``, ``eta_D, eta_C, eta_G`` (None: equal to
        Theta), ``gamma`` (adaptation gain Gamma of (26)), ``N_max``,
        ``capacity_policy``, ``growth_period`` [s], ``q0`` [rad], ``qdot0``
        [rad/s], ``sign`` ("sgn" | "tanh"), ``eps`` [m/s], ``model``
        ("bfnn" | "true"), ``center`` [m], ``radius`` [m], ``omega`` [rad/s],
        ``target`` (a fixed x_d instead of the circle), and the link
        parameters ``m1, m2, l1, l2, I1, I2, g``.

    The impedance reference starts on the trajectory (``imp.x_r0 = x_d(0)``,
    ``imp.xdot_r0 = xdot_d(0)``), computed here from ``center``, ``radius``,
    ``omega`` or ``target``; if you later change ``traj.*`` parameters in a
    context, set ``imp.x_r0`` and ``imp.xdot_r0`` to match.

    Returns
    -------
    blocks.Diagram
        Blocks ``traj``, ``imp``, ``blf``, ``ctrl``, ``arm``, ``wall`` and in
        BFNN mode ``est_D``, ``est_C``, ``est_G``. Useful signals:
        ``arm.x``, ``imp.x_r``, ``traj.x_d``, ``wall.f``, ``ctrl.tau_x``,
        ``blf.z1``, ``blf.z2``, ``est_D.nodes`` ...

    Raises
    ------
    ParameterError
        For an unknown override (with a suggestion), an invalid value (naming
        the parameter), or an initial tracking error outside the barrier.
    """
    for key in overrides:
        if key not in PAPER_DEFAULTS:
            raise ParameterError(f"paper_diagram: unknown parameter '{key}'" + suggest(key, PAPER_DEFAULTS)
                                 + f" (known: {', '.join(sorted(PAPER_DEFAULTS))})", parameter=key)
    p = {**PAPER_DEFAULTS, **overrides}
    link = {k: float(p[k]) for k in TABLE_I}
    q0 = np.asarray(p["q0"], dtype=float)
    qdot0 = np.asarray(p["qdot0"], dtype=float)

    b = blocks.DiagramBuilder(name="paper")
    if p["target"] is None:
        b.add(DesiredTrajectory(center=p["center"], radius=p["radius"], omega=p["omega"], name="traj"))
        x_d0 = np.array([p["center"][0] - p["radius"], p["center"][1]], dtype=float)
        xdot_d0 = np.array([0.0, p["radius"] * p["omega"]])
    else:
        b.add(FixedTarget(point=p["target"], name="traj"))
        x_d0 = np.asarray(p["target"], dtype=float)
        xdot_d0 = np.zeros(2)
    b.add(TwoLinkArm(q0=q0, qdot0=qdot0, name="arm", **link))
    b.add(Wall(k_w=p["k_w"], x_w=p["x_w"], name="wall"))
    b.add(ImpedanceReference(D_m=_gain("D_m", p["D_m"]), C_m=_gain("C_m", p["C_m"]),
                             G_m=_gain("G_m", p["G_m"]), x_r0=x_d0, xdot_r0=xdot_d0, name="imp"))
    b.add(BLFVirtualControl(K1=_gain("K1", p["K1"]), mu=p["mu"], name="blf"))
    model = p["model"]
    b.add(ControlLaw(Kp=_gain("Kp", p["Kp"]), Kr=_gain("Kr", p["Kr"]), eps=p["eps"], sign=p["sign"],
                     model=model, name="ctrl", **(link if model == "true" else {})))

    # the initial tracking error must lie inside the barrier, or the BLF (18) is undefined
    x0 = forward_kinematics(blocks.backend.NUMPY, q0, link)
    z10 = x0 - x_d0
    mu = np.asarray(p["mu"], dtype=float)
    if np.any(np.abs(z10) >= mu):
        i = int(np.argmax(np.abs(z10) / mu))
        raise ParameterError(
            f"paper_diagram: the initial tracking error z1(0) = x(q0) - x_d(0) = {np.round(z10, 6).tolist()} m "
            f"lies outside the barrier |z1_i| < mu_i = {mu.tolist()} (axis {'xy'[i]}); choose q0 closer to "
            f"x_d(0) = {x_d0.tolist()} or a larger mu", parameter="q0")

    for port in ("x_d", "xdot_d", "xddot_d"):
        b.connect(f"traj.{port}", f"imp.{port}")
    b.connect("arm.x", "wall.x")
    b.connect("wall.f", "imp.f_e")
    b.connect("wall.f", "arm.f_e")
    b.connect("wall.f", "ctrl.tau_e")
    b.connect("arm.x", "blf.x")
    b.connect("arm.xdot", "blf.xdot")
    for port in ("x_r", "xdot_r", "xddot_r"):
        b.connect(f"imp.{port}", f"blf.{port}")
    for port in ("rho", "z2", "alpha1", "alpha1dot"):
        b.connect(f"blf.{port}", f"ctrl.{port}")
    b.connect("ctrl.tau_x", "arm.tau_x")
    if model == "true":
        b.connect("arm.q", "ctrl.q")
        b.connect("arm.qdot", "ctrl.qdot")
    else:
        common = dict(Gamma=p["gamma"], N_max=p["N_max"], period=p["growth_period"],
                      capacity_policy=p["capacity_policy"])
        xi_c = np.concatenate([q0, qdot0])
        est = {
            "D": InertiaEstimator(Theta=p["Theta_D"], delta=p["delta_D"], eta=p["eta_D"], c0=q0, name="est_D",
                                  **common),
            "C": CoriolisEstimator(Theta=p["Theta_C"], delta=p["delta_C"], eta=p["eta_C"], c0=xi_c,
                                   name="est_C", **common),
            "G": GravityEstimator(Theta=p["Theta_G"], delta=p["delta_G"], eta=p["eta_G"], c0=q0, name="est_G",
                                  **common),
        }
        for key, e in est.items():
            b.add(e)
            b.connect("arm.q", f"est_{key}.q")
            b.connect("blf.z2", f"est_{key}.z2")
            b.connect(f"est_{key}.estimate", f"ctrl.{key}_hat")
        b.connect("arm.qdot", "est_C.qdot")
        b.connect("blf.alpha1dot", "est_D.alpha1dot")
        b.connect("blf.alpha1", "est_C.alpha1")
    return b.build()
