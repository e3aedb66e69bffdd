"""Small blocks written for the engine tests only (independent of blocks.library)."""

from __future__ import annotations

import numpy as np

from blocks import Block


class LTI(Block):
    """x' = A x + B u, y = C x + D u."""

    def __init__(self, A, B, C, D, x0, name=None):
        super().__init__(name)
        A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
        self.declare_input("u", (B.shape[1],))
        self.declare_state((A.shape[0],), x0)
        for n, m in zip("ABCD", (A, B, C, D)):
            self.declare_parameter(n, m)
        self.has_d = bool(np.any(D))
        self.declare_output("y", (C.shape[0],), self.calc_y, feedthrough=("u",) if self.has_d else ())

    def calc_y(self, c):
        y = c.p["C"] @ c.x
        return y + c.p["D"] @ c.u["u"] if self.has_d else y

    def derivatives(self, c):
        return c.p["A"] @ c.x + c.p["B"] @ c.u["u"]


class MatGain(Block):
    def __init__(self, K, name=None):
        super().__init__(name)
        K = np.atleast_2d(np.asarray(K, dtype=float))
        self.declare_input("u", (K.shape[1],))
        self.declare_parameter("K", K)
        self.declare_output("y", (K.shape[0],), lambda c: c.p["K"] @ c.u["u"])


class Pendulum(Block):
    """theta'' = -(g/l) sin(theta) - b theta' + u; outputs y = [theta, omega]."""

    def __init__(self, x0=(0.5, 0.0), name=None):
        super().__init__(name)
        self.declare_input("u", (1,))
        self.declare_state((2,), x0)
        self.declare_parameter("g", 9.81)
        self.declare_parameter("l", 1.0)
        self.declare_parameter("b", 0.2)
        self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        xp = c.xp
        th, om = c.x[0], c.x[1]
        return xp.stack([om, -(c.p["g"] / c.p["l"]) * xp.sin(th) - c.p["b"] * om + c.u["u"][0]])


class BouncingBall(Block):
    """Height and velocity; an impact event (h falls through 0) reverses v times the restitution e."""

    def __init__(self, h0=1.0, name=None):
        super().__init__(name)
        self.declare_state((2,), [h0, 0.0])
        self.declare_parameter("g", 9.81)
        self.declare_parameter("e", 0.8)
        self.declare_output("h", (), lambda c: c.x[0], feedthrough=())
        self.declare_event("impact", lambda c: c.x[0], direction=-1, reset=self._bounce)

    def _bounce(self, c):
        return np.array([0.0, -c.p["e"] * c.x[1]]), None

    def derivatives(self, c):
        return c.xp.stack([c.x[1], -c.p["g"]])


class Hold(Block):
    """Samples u every `period` (first sample at t = 0) and holds it."""

    def __init__(self, n, period, offset=0.0, name=None):
        super().__init__(name)
        self.declare_input("u", (n,))
        self.declare_discrete_state((n,), 0.0)
        self.declare_periodic_update(period, lambda c: c.u["u"], offset=offset)
        self.declare_output("y", (n,), lambda c: c.z, feedthrough=())


class Square(Block):
    """y = u**2 (element-wise), direct feedthrough."""

    def __init__(self, n=1, name=None):
        super().__init__(name)
        self.declare_input("u", (n,))
        self.declare_output("y", (n,), lambda c: c.u["u"] * c.u["u"])


class Blowup(Block):
    """x' = x^2 (finite-time escape at t = 1/x0)."""

    def __init__(self, x0=1.0, name=None):
        super().__init__(name)
        self.declare_state((1,), [x0])
        self.declare_output("y", (1,), lambda c: c.x, feedthrough=())

    def derivatives(self, c):
        return c.x * c.x


class Source(Block):
    """y = a sin(w t)."""

    def __init__(self, a=1.0, w=1.0, n=1, name=None):
        super().__init__(name)
        self.n = n
        self.declare_parameter("a", a)
        self.declare_parameter("w", w)
        self.declare_output("y", (n,), self.calc_y, feedthrough=())

    def calc_y(self, c):
        v = c.p["a"] * c.xp.sin(c.p["w"] * c.t)
        return c.xp.stack([v] * self.n)
