"""Test models for FMU export: a two-link planar arm written directly in CasADi, and the
same equations written independently in numpy (the truth the FMU is compared with).

State x = (q1, q2, dq1, dq2) [rad, rad, rad/s, rad/s], input u = (tau1, tau2) [N.m],
parameters p = (m1, m2, l1, l2, grav, damping). Point masses at the link ends:

    M(q) ddq + c(q, dq) + G(q) + b dq = tau
"""

from __future__ import annotations

import casadi as ca
import numpy as np

import fmu

P_NAMES = ("m1", "m2", "l1", "l2", "grav", "damping")
P0 = np.array([1.2, 0.8, 0.5, 0.4, 9.81, 0.1])
X0 = np.array([0.3, -0.2, 0.0, 0.1])
OUTPUT_NAMES = ("tip.x", "tip.y", "ddq[0]", "power")


def arm_model(name: str = "arm2") -> fmu.SymbolicModel:
    """The arm as a fmu.SymbolicModel; outputs: tip position (no feedthrough), ddq[0] and power
    (direct feedthrough from the torques)."""
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", 6)
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    m1, m2, l1, l2, g0, b = (p[i] for i in range(6))
    c2 = ca.cos(q2)
    s2 = ca.sin(q2)
    M = ca.vertcat(ca.horzcat((m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2),
                   ca.horzcat(m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2))
    cor = ca.vertcat(-m2 * l1 * l2 * s2 * (2 * dq1 * dq2 + dq2**2), m2 * l1 * l2 * s2 * dq1**2)
    grav = ca.vertcat((m1 + m2) * g0 * l1 * ca.cos(q1) + m2 * g0 * l2 * ca.cos(q1 + q2),
                      m2 * g0 * l2 * ca.cos(q1 + q2))
    ddq = ca.solve(M, u - cor - grav - b * x[2:4])
    xdot = ca.vertcat(dq1, dq2, ddq)
    y = ca.vertcat(l1 * ca.cos(q1) + l2 * ca.cos(q1 + q2), l1 * ca.sin(q1) + l2 * ca.sin(q1 + q2), ddq[0],
                   u[0] * dq1 + u[1] * dq2)
    f = ca.Function("f", [t, x, u, p], [xdot])
    g = ca.Function("g", [t, x, u, p], [y])
    units = {"m1": "kg", "m2": "kg", "l1": "m", "l2": "m", "grav": "m/s2", "damping": "N.m.s/rad"}
    return fmu.SymbolicModel(
        name=name, f=f, g=g, description="Two-link planar arm (test model)",
        states=[fmu.Variable("q[0]", X0[0], "rad", "shoulder angle"), fmu.Variable("q[1]", X0[1], "rad", "elbow angle"),
                fmu.Variable("dq[0]", X0[2], "rad/s"), fmu.Variable("dq[1]", X0[3], "rad/s")],
        inputs=[fmu.Variable("tau[0]", 0.0, "N.m", "shoulder torque"), fmu.Variable("tau[1]", 0.0, "N.m")],
        outputs=[fmu.Variable("tip.x", unit="m"), fmu.Variable("tip.y", unit="m"),
                 fmu.Variable("ddq[0]", unit="rad/s2"), fmu.Variable("power", unit="W")],
        parameters=[fmu.Parameter(n, v, units[n], variability="fixed" if n in ("l1", "l2") else "tunable")
                    for n, v in zip(P_NAMES, P0)],
    )


def arm_rhs(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """xdot of the arm in numpy (independent of the CasADi expression graph)."""
    q1, q2, dq1, dq2 = x
    m1, m2, l1, l2, g0, b = p
    a = m2 * l1 * l2
    M = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * a * np.cos(q2), m2 * l2**2 + a * np.cos(q2)],
                  [m2 * l2**2 + a * np.cos(q2), m2 * l2**2]])
    h = np.array([-a * np.sin(q2) * (2 * dq1 * dq2 + dq2**2), a * np.sin(q2) * dq1**2])
    G = np.array([(m1 + m2) * g0 * l1 * np.cos(q1) + m2 * g0 * l2 * np.cos(q1 + q2), m2 * g0 * l2 * np.cos(q1 + q2)])
    ddq = np.linalg.solve(M, u - h - G - b * np.array([dq1, dq2]))
    return np.array([dq1, dq2, ddq[0], ddq[1]])


def arm_outputs(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """y of the arm in numpy."""
    q1, q2, dq1, dq2 = x
    l1, l2 = p[2], p[3]
    ddq0 = arm_rhs(x, u, p)[2]
    return np.array([l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2), ddq0,
                     u[0] * dq1 + u[1] * dq2])


def torque(t: float) -> np.ndarray:
    """The open-loop torque profile [N.m] used by the tests (sampled at communication points)."""
    return np.array([2.0 * np.sin(3.0 * t) + 1.0, 0.5 * np.cos(2.0 * t) - 0.2 * (t > 0.5)])


def rk4_reference(x0, p, t_comm, h_comm, h, u_of_t):
    """Numpy RK4 with internal step h and inputs held over each communication step; states at t_comm."""
    x = np.array(x0, float)
    xs = [x.copy()]
    for k in range(len(t_comm) - 1):
        u = u_of_t(t_comm[k])
        n = int(np.floor(h_comm / h + 1e-9))
        steps = [h] * n + ([h_comm - n * h] if h_comm - n * h > 1e-9 * h else [])
        for hi in steps:
            k1 = arm_rhs(x, u, p)
            k2 = arm_rhs(x + 0.5 * hi * k1, u, p)
            k3 = arm_rhs(x + 0.5 * hi * k2, u, p)
            k4 = arm_rhs(x + hi * k3, u, p)
            x = x + hi / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x.copy())
    return np.array(xs)


class Slave:
    """One FMPy co-simulation instance (FMI 2 or 3) of an exported FMU, with a captured log.

    ``log`` collects ``(status, message)`` of every message the FMU sends to the logger callback.
    """

    def __init__(self, path, unzipdir, instance_name="s", logging_on=False):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
            fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free
        from fmpy.fmi3 import FMU3Slave

        md = read_model_description(path)
        self.md = md
        self.version = 3 if md.fmiVersion.startswith("3") else 2
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log = []
        kw = dict(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=instance_name)
        if self.version == 2:
            def logger(env, name, status, category, message):
                self.log.append((status, message.decode()))
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._cb = cb
            self.fmu = FMU2Slave(**kw)
            self.fmu.instantiate(visible=False, callbacks=cb, loggingOn=logging_on)
        else:
            def log_message(env, status, category, message):
                self.log.append((status, message.decode()))
            self._cb = log_message
            self.fmu = FMU3Slave(**kw)
            self.fmu.instantiate(visible=False, loggingOn=logging_on, logMessage=log_message)

    def set(self, names, values):
        vrs = [self.vr[n] for n in names]
        if self.version == 2:
            self.fmu.setReal(vrs, list(values))
        else:
            self.fmu.setFloat64(vrs, list(values))

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return np.array(self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs))

    def enter_init(self, t0=0.0):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=t0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=t0)

    def init(self, t0=0.0, values=None):
        self.enter_init(t0)
        if values:
            self.set(list(values), list(values.values()))
        self.fmu.exitInitializationMode()

    def step(self, t, h):
        return self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def get_state(self):
        return self.fmu.getFMUstate() if self.version == 2 else self.fmu.getFMUState()

    def set_state(self, st):
        return self.fmu.setFMUstate(st) if self.version == 2 else self.fmu.setFMUState(st)

    def free_state(self, st):
        return self.fmu.freeFMUstate(st) if self.version == 2 else self.fmu.freeFMUState(st)

    def serialize(self, st):
        return self.fmu.serializeFMUstate(st) if self.version == 2 else self.fmu.serializeFMUState(st)

    def deserialize(self, data):
        return self.fmu.deSerializeFMUstate(data) if self.version == 2 else self.fmu.deserializeFMUState(data)

    def close(self):
        self.fmu.freeInstance()


STATE_NAMES = ("q[0]", "q[1]", "dq[0]", "dq[1]")
INPUT_NAMES = ("tau[0]", "tau[1]")


def run_open_loop(slave, t_comm, h_comm, u_of_t=torque):
    """Drive an initialized slave with the torque profile held over each communication step;
    returns states and outputs at t_comm (outputs evaluated with the input applied at that time)."""
    xs, ys = [slave.get(STATE_NAMES)], []
    for k in range(len(t_comm) - 1):
        slave.set(INPUT_NAMES, u_of_t(t_comm[k]))
        ys.append(slave.get(OUTPUT_NAMES))
        slave.step(t_comm[k], h_comm)
        xs.append(slave.get(STATE_NAMES))
    return np.array(xs), np.array(ys)


def pendulum_diagram():
    """A damped pendulum block plus a feedthrough Gain on the input, as a blocks diagram
    (inputs "u"; outputs "angles" = pendulum state, "scaled" = 2 u)."""
    import blocks
    from blocks import Block
    from blocks import library as L

    class Pendulum(Block):
        symbolic = True

        def __init__(self, name=None):
            super().__init__(name)
            self.declare_input("u", (1,))
            self.declare_state((2,), np.array([0.5, 0.0]))
            self.declare_parameter("g", 9.81)
            self.declare_parameter("l", 0.7)
            self.declare_parameter("b", 0.3)
            self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

        def derivatives(self, c):
            xp = c.xp
            th, om = c.x[0], c.x[1]
            return xp.stack([om, -(c.p["g"] / c.p["l"]) * xp.sin(th) - c.p["b"] * om + c.u["u"][0]])

    b = blocks.DiagramBuilder(name="rig")
    b.add(Pendulum(name="pend"))
    b.add(L.Gain(2.0, shape=(1,), name="k"))
    b.export_input(["pend.u", "k.u"], name="u")
    b.export_output("pend.y", name="angles")
    b.export_output("k.y", name="scaled")
    return b.build()


def instantiate(fmu_obj, log=None):
    """``fmu_obj.instantiate()`` (FMPy FMU2/FMU3 Slave or Model) with a logger of its own that appends
    ``(status, message)`` to ``log``: FMPy's default logger goes through one process-wide callback that
    other importers in the process replace, and an FMU logging through a stale one crashes."""
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, calloc, free)
    log = [] if log is None else log
    if type(fmu_obj).__name__.startswith("FMU2"):
        def logger(env, name, status, category, message):
            log.append((status, message.decode()))
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        fmu_obj._test_callbacks = cb
        fmu_obj.instantiate(visible=False, callbacks=cb)
    else:
        def log_message(env, status, category, message):
            log.append((status, message.decode()))
        fmu_obj._test_callbacks = log_message
        fmu_obj.instantiate(visible=False, logMessage=log_message)
    return log
