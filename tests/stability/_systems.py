"""Two-state closed loops for the stability tests, and an independent computation of rho*."""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

import blocks
from blocks import Block


class Field2(Block):
    """x' = f(x1, x2), written once for numpy and CasADi (through ``xp``)."""

    def __init__(self, f, x0=(0.0, 0.0), name="sys"):
        super().__init__(name)
        self.f = f
        self.declare_state((2,), x0)
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return c.xp.stack(self.f(c.xp, c.x[0], c.x[1]))


def vdp(xp, x1, x2):
    """Reverse-time Van der Pol."""
    return [-x2, x1 + (x1 ** 2 - 1) * x2]


def cubic(xp, x1, x2):
    return [-x1 + x2, 0.1 * x1 - 2 * x2 - x1 ** 2 - 0.1 * x1 ** 3]


def diagram(f, x0=(0.0, 0.0)):
    b = blocks.DiagramBuilder()
    b.add(Field2(f, x0))
    return b.build()


def jacobian0(f, h=1e-6):
    A = np.zeros((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        A[:, j] = (np.array(f(np, *d), dtype=float) - np.array(f(np, *(-d)), dtype=float)) / (2 * h)
    return A


def lyapunov_P(f):
    """P of A'P + PA = -I for the linearization (central differences: exact for these polynomials)."""
    A = jacobian0(f)
    return scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(2))


def rho_star(f, P, n_rays=720, r_max=6.0):
    """The largest level of x'Px on which Vdot < 0: along rays, the first root of Vdot (brentq to 1e-10),
    the smallest V over the rays, refined by minimising V on {Vdot = 0} from the best ray."""
    def vdot(x):
        fx = np.array(f(np, x[0], x[1]), dtype=float)
        return 2 * x @ P @ fx

    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    U = np.c_[np.cos(th), np.sin(th)]
    r = np.linspace(1e-3, r_max, 1200)
    X1, X2 = r[None, :] * U[:, :1], r[None, :] * U[:, 1:]
    F1, F2 = (np.asarray(v, dtype=float) for v in f(np, X1, X2))
    D = 2 * ((P[0, 0] * X1 + P[0, 1] * X2) * F1 + (P[1, 0] * X1 + P[1, 1] * X2) * F2)
    best = (np.inf, None)
    for i in np.nonzero((D >= 0).any(axis=1))[0]:
        k = int(np.argmax(D[i] >= 0))
        u = U[i]
        root = scipy.optimize.brentq(lambda s: vdot(s * u), r[k - 1], r[k], xtol=1e-12, rtol=1e-12)
        v = root ** 2 * u @ P @ u
        if v < best[0]:
            best = (v, root * u)
    x0 = best[1]
    res = scipy.optimize.minimize(lambda x: x @ P @ x, x0, method="SLSQP", tol=1e-14,
                                  constraints=[{"type": "eq", "fun": vdot}])
    if res.success and abs(vdot(res.x)) < 1e-10 and res.x @ P @ res.x < best[0]:
        return float(res.x @ P @ res.x)
    return float(best[0])


class Pendulum(Block):
    """An inverted pendulum, theta'' = (g/l) sin(theta) - b theta' + u; y = [theta, theta']."""

    def __init__(self, g_over_l=1.0, b=0.5, name="pend"):
        super().__init__(name)
        self.declare_input("u", (1,))
        self.declare_state((2,), (0.0, 0.0))
        self.declare_parameter("g_over_l", g_over_l)
        self.declare_parameter("b", b)
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        th, om = c.x[0], c.x[1]
        return c.xp.stack([om, c.p["g_over_l"] * c.xp.sin(th) - c.p["b"] * om + c.u["u"][0]])


PD = (3.0, 2.0)
U_MAX = 0.7


def saturated_pendulum():
    """The inverted pendulum under PD control through a saturated actuator |u| <= 0.7."""
    from blocks import library as L
    b = blocks.DiagramBuilder()
    b.add(Pendulum())
    b.add(L.Gain(-np.array([PD]), name="pd"))
    b.add(L.Saturation(-U_MAX, U_MAX, shape=(1,), name="sat"))
    b.connect("pend.y", "pd.u")
    b.connect("pd.y", "sat.u")
    b.connect("sat.y", "pend.u")
    return b.build()


def pendulum_field(xp, th, om):
    return [om, xp.sin(th) - 0.5 * om + np.clip(-PD[0] * th - PD[1] * om, -U_MAX, U_MAX)]
