r"""The paper's closed loop (Section IV) around a co-simulation arm, and its native twin.

:func:`cosim_diagram` closes the controller of :func:`~bfnn_blocks.diagram.paper_diagram`
(trajectory (33), impedance reference (5), BLF virtual control (15)-(20), control law
(21), wall (32), estimators (10)-(14), (22), (26)) around the arm FMU exported by
``bfnn export-fmu arm`` and imported with :func:`fmu.load_fmu` as a co-simulation block with communication step
``h``. :func:`native_sampled_diagram` is the same loop with the native
:class:`~bfnn_blocks.arm.TwoLinkArm` driven through the same one-step coupling, by
:class:`OneStepArm`.

The coupling of a co-simulation block (see :class:`fmu.importer.cs.CoSimulationFMUBlock`),
with ``t_k = k h``, as FMPy, OMSimulator and libcosim run it:

* at ``t_k`` the arm reads its inputs ``tau_x(t_k)``, ``f_e(t_k)`` (the values the
  controller and the wall show at ``t_k``) and holds them over ``[t_k, t_{k+1})`` while it
  integrates (1) with RK4 at its internal step;
* its outputs show the state of the communication point, ``y(t_k)``, held from ``t_k`` until
  the hit at ``t_{k+1}`` (the controller's continuous states integrate with that value held,
  an RK4 stage at ``t_{k+1}`` included), where the controller computes its next torque from
  ``y(t_{k+1})``.

A continuous native arm behind :class:`blocks.library.ZeroOrderHold` blocks would show its
state continuously, so the native twin is a discrete block that integrates in its update, as
the FMU's ``doStep`` does, and shows its outputs with the same timing.
"""

from __future__ import annotations

import copy
import functools
import math
import os
from typing import Any

import numpy as np

import blocks
from blocks import Block, LocalContext
from blocks.errors import ParameterError, suggest

from ..arm import TwoLinkArm
from ..arm_model import TABLE_I
from ..diagram import PAPER_DEFAULTS, paper_diagram

__all__ = ["OneStepArm", "arm_fmu_block", "cosim_diagram", "native_sampled_diagram", "replace_arm"]

_ARM_PORTS_IN = ("tau_x", "f_e")
_ARM_PORTS_OUT = ("q", "qdot", "x", "xdot")


class OneStepArm(Block):
    """A native :class:`TwoLinkArm` advanced like a co-simulation FMU: one ``doStep`` per period.

    A discrete block with sample time ``(step, 0)``, as the co-simulation FMU block is.
    Discrete state ``z`` = ``x(t_k)`` (4,), the arm state ``x = [q1, q2, qdot1, qdot2]``
    [rad, rad/s] at the present communication point. At a hit ``t_k`` the outputs are the
    arm's output functions of ``x(t_k)``, held until ``t_{k+1}``; the update then reads the
    inputs at ``t_k``, integrates the arm's :meth:`~TwoLinkArm.derivatives` with the inputs
    held, by RK4 with ``internal_step`` (whole internal steps, then one short step to land on
    ``t_{k+1}``, as the exported FMU does), and keeps ``x(t_{k+1})``. No direct feedthrough.

    Parameters
    ----------
    arm : TwoLinkArm
        The arm whose equations, parameters (``m1, ..., g, q0, qdot0``) and ports are used.
    step : float
        Communication step h [s], > 0.
    internal_step : float
        RK4 step inside each communication step [s], > 0 (the FMU's ``fixedInternalStepSize``).
    name : str, optional
        Block name; default: the arm's name.

    Ports
    -----
    inputs: ``tau_x`` (2,) [N] (or ``tau_q`` (2,) [N m] for a joint-driven arm), ``f_e`` (2,) [N].
    outputs: ``q`` (2,) [rad], ``qdot`` (2,) [rad/s], ``x`` (2,) [m], ``xdot`` (2,) [m/s].
    """

    symbolic = False

    def __init__(self, arm: TwoLinkArm, step: float, internal_step: float = 1e-3, *, name: str | None = None) -> None:
        super().__init__(arm.name if name is None and isinstance(arm, TwoLinkArm) else name)
        if not isinstance(arm, TwoLinkArm):
            raise ParameterError(f"block '{self.name}': arm must be a TwoLinkArm, got {type(arm).__name__}",
                                 block=self.name, parameter="arm")
        self.step = _positive_time(self, "step", step)
        self.internal_step = _positive_time(self, "internal_step", internal_step)
        self.arm = arm
        for spec in arm.parameters.values():
            self.declare_parameter(spec.name, spec.default, check=spec.check, doc=spec.doc)
        self.declare_sample_time(blocks.SampleTime.discrete(self.step, 0.0))
        self.declare_discrete_state(4, initial=self._initial_state)
        for port in arm.input_ports.values():
            self.declare_input(port.name, port.shape, default=port.default)
        for port in arm.output_ports.values():
            self.declare_output(port.name, port.shape, functools.partial(self._output, port.calc), feedthrough=(),
                                initial=functools.partial(self._initial_output, port.calc))
        self.declare_update(self._update)

    @staticmethod
    def _initial_state(p: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([p["q0"], p["qdot0"]]).astype(float)

    def _initial_output(self, calc: Any, p: dict[str, np.ndarray]) -> Any:
        """The held output before the first hit: the output function of the initial state."""
        return calc(LocalContext(self.arm.name, blocks.backend.NUMPY, 0.0, x=self._initial_state(p), p=p))

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """The arm's own checks (no start at a kinematic singularity)."""
        self.arm.check_parameters(p)

    def _output(self, calc: Any, ctx: LocalContext) -> Any:
        return calc(LocalContext(self.arm.name, ctx.xp, ctx.t, x=ctx.z, p=ctx.p))

    def _rhs(self, t: float, x: np.ndarray, u: dict, p: dict) -> np.ndarray:
        return np.asarray(self.arm.derivatives(LocalContext(self.arm.name, blocks.backend.NUMPY, t, x=x, u=u, p=p)),
                          dtype=float)

    def _update(self, ctx: LocalContext) -> np.ndarray:
        """RK4 over ``[t_k, t_{k+1}]`` with ``u(t_k)`` held; the new state ``x(t_{k+1})``."""
        t = float(ctx.t)
        h = self.step
        t_next = (round(t / h) + 1) * h
        span = t_next - t  # the step size simulate_fmu and FMUBlock give doStep
        u = {k: np.array(v, dtype=float) for k, v in ctx.u.items()}
        x = np.array(ctx.z, dtype=float)
        hi = self.internal_step
        n = math.floor(span / hi + 1e-9)
        last = span - n * hi
        steps = [hi] * n + ([last] if last >= 1e-9 * hi else [])
        for i, dt in enumerate(steps):
            ti = t + i * hi
            k1 = self._rhs(ti, x, u, ctx.p)
            k2 = self._rhs(ti + 0.5 * dt, x + 0.5 * dt * k1, u, ctx.p)
            k3 = self._rhs(ti + 0.5 * dt, x + 0.5 * dt * k2, u, ctx.p)
            k4 = self._rhs(ti + dt, x + dt * k3, u, ctx.p)
            x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x


def _positive_time(block: Block, what: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (v > 0 and math.isfinite(v)):
        raise ParameterError(f"block '{block.name}': {what} must be a finite number of seconds > 0, got {value!r}",
                             block=block.name, parameter=what)
    return v


def replace_arm(diagram: blocks.Diagram, plant: Any) -> blocks.Diagram:
    """The diagram with its child ``arm`` replaced by ``plant``, every wire kept.

    ``plant`` must have the arm's ports (inputs ``tau_x``, ``f_e``; outputs ``q``, ``qdot``,
    ``x``, ``xdot``) and be named ``arm``. The new diagram holds copies of ``diagram``'s other
    blocks (a block belongs to one diagram), so ``diagram`` stays usable.
    """
    if plant.name != "arm":
        raise ParameterError(f"replace_arm: the plant must be named 'arm', got '{plant.name}'", block=plant.name)
    missing = [p for p in _ARM_PORTS_IN if p not in plant.input_ports] + \
              [p for p in _ARM_PORTS_OUT if p not in plant.output_ports]
    if missing:
        raise ParameterError(f"replace_arm: block '{plant.name}' lacks the arm port(s) {', '.join(missing)} "
                             f"(has inputs {sorted(plant.input_ports)}, outputs {sorted(plant.output_ports)}); "
                             f"export the arm with --input cartesian", block=plant.name)
    b = blocks.DiagramBuilder(name=diagram.name)
    for name, child in diagram.children.items():
        b.add(plant if name == "arm" else copy.deepcopy(child))
    for c in diagram.connections:
        b.connect(f"{c.src_block}.{c.src}", f"{c.dst_block}.{c.dst}")
    for name, refs in diagram.exported_inputs.items():
        b.export_input([f"{blk}.{port}" for blk, port in refs], name=name)
    for name, (blk, port) in diagram.exported_outputs.items():
        b.export_output(f"{blk}.{port}", name=name)
    return b.build()


def _check_overrides(overrides: dict[str, Any], where: str) -> dict[str, Any]:
    for key in overrides:
        if key not in PAPER_DEFAULTS:
            raise ParameterError(f"{where}: unknown parameter '{key}'" + suggest(key, PAPER_DEFAULTS), parameter=key)
    return {**PAPER_DEFAULTS, **overrides}


def arm_fmu_block(path: str | os.PathLike, h: float, **overrides: Any) -> Any:
    """The exported arm FMU as co-simulation block ``arm`` with communication step ``h`` [s].

    Its initial state and link parameters are written as FMU start values from
    ``overrides`` (keys ``q0``, ``qdot0`` and Table I's ``m1, m2, l1, l2, I1, I2, g``; other
    keys of :data:`~bfnn_blocks.diagram.PAPER_DEFAULTS` are accepted and ignored), so the
    FMU and the controller built from the same overrides agree. No FMU parameter is exposed
    as a block parameter (they would overwrite the start values with the XML defaults).

    Raises
    ------
    fmu.importer.errors.FMUImportError
        The file is not a usable FMU, or lacks the arm's variables (``arm.x[i]``, ``arm.m1``, ...).
    """
    from fmu import load_fmu

    p = _check_overrides(overrides, "arm_fmu_block")
    x0 = np.concatenate([np.asarray(p["q0"], dtype=float), np.asarray(p["qdot0"], dtype=float)])
    start = {f"arm.x[{i}]": float(v) for i, v in enumerate(x0)}
    start.update({f"arm.{k}": float(p[k]) for k in TABLE_I})
    return load_fmu(path, name="arm", kind="cs", step=h, parameters=[], start_values=start)


def cosim_diagram(arm_fmu: str | os.PathLike, h: float, **overrides: Any) -> blocks.Diagram:
    """The paper's closed loop with the arm FMU (``bfnn export-fmu arm``) as co-simulation block.

    Parameters
    ----------
    arm_fmu : str or os.PathLike
        The exported arm FMU (FMI 2 or 3, Cartesian input ``tau_x``).
    h : float
        Communication step [s]; simulate with ``dt`` dividing it.
    **overrides
        Keys of :data:`~bfnn_blocks.diagram.PAPER_DEFAULTS` (``model="true"`` | ``"bfnn"``, ...),
        applied to the controller and, for ``q0``, ``qdot0`` and the link parameters, to the FMU.

    Returns
    -------
    blocks.Diagram
        The blocks of :func:`paper_diagram` with ``arm`` the FMU block (signals ``arm.x``,
        ``traj.x_d``, ``ctrl.tau_x``, ``wall.f`` ...).
    """
    _check_overrides(overrides, "cosim_diagram")
    return replace_arm(paper_diagram(**overrides), arm_fmu_block(arm_fmu, h, **overrides))


def native_sampled_diagram(h: float, internal_step: float = 1e-3, **overrides: Any) -> blocks.Diagram:
    """The paper's closed loop with the native arm in the co-simulation coupling (:class:`OneStepArm`).

    Same arguments as :func:`cosim_diagram` (``internal_step`` [s]: the FMU's internal RK4
    step); the arm is :func:`paper_diagram`'s own :class:`TwoLinkArm`, with its parameters.
    """
    _check_overrides(overrides, "native_sampled_diagram")
    d = paper_diagram(**overrides)
    return replace_arm(d, OneStepArm(d.children["arm"], h, internal_step))
