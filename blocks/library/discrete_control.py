"""Discrete controllers and estimators: DiscretePID, DiscreteIntegrator, KalmanFilter.

All three are discrete blocks (:class:`blocks.SampleTime`): at each hit ``t_k = k T`` they
compute their outputs from the inputs of that hit (in data-flow order) and hold them until
the next hit; their state is updated after every output of the instant.

The integrators follow Simulink's discrete-time integration methods, with ``c`` the part of
the step that acts at once (``y = x + c w``, ``x <- x + T w`` for an integrand ``w``):
``"forward_euler"`` (``c = 0``: ``T / (z - 1)``), ``"backward_euler"`` (``c = T``:
``T z / (z - 1)``) and ``"trapezoidal"`` (``c = T / 2``: ``T/2 (z + 1) / (z - 1)``), i.e.
python-control's ``c2d`` methods ``"euler"``, ``"backward_diff"`` and ``"tustin"`` applied
to ``1/s``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext, SampleTime
from ..errors import DeclarationError, ParameterError
from ..checks import positive
from .discrete import declare_rate
from ._common import Param, clip, declare_shaped, limit_parameters, numeric, scalar

__all__ = ["DiscretePID", "DiscreteIntegrator", "KalmanFilter"]

_METHODS = {"forward_euler": 0.0, "backward_euler": 1.0, "trapezoidal": 0.5}


def initial_x0(p: dict[str, np.ndarray]) -> np.ndarray:
    """The initial state of a block: its parameter ``x0`` (module-level, so that the block pickles)."""
    return p["x0"]


def _pid_initial(p: dict[str, np.ndarray]) -> np.ndarray:
    """DiscretePID's state ``[integral, previous filtered derivative]`` at ``t0``."""
    return np.array([float(p["x0"]), 0.0])


def _method(block: Block, method: str) -> float:
    if method not in _METHODS:
        raise DeclarationError(f"{type(block).__name__} '{block.name}': method must be one of "
                               f"{', '.join(_METHODS)}, got {method!r}", block=block.name, parameter="method")
    return _METHODS[method]


class DiscretePID(Block):
    """A sampled PID: Simulink's Discrete PID Controller (parallel form), with limits and anti-windup.

    With ``e = r - y`` sampled at ``t_k = k T`` and the integration method's ``c`` (module notes)::

        I_k = x_I + c I e_k                           (integral term)
        f_k = (x_f + c N (c_w r_k - y_k)) / (1 + c N)  (filter state of the derivative)
        v_k = P (b r_k - y_k) + I_k + D N (c_w r_k - y_k - f_k)
        u_k = sat(v_k), held until t_{k+1}
        x_I <- x_I + T (I e_k + Kb (u_k - v_k))       (back-calculation; clamping: no update while
                                                        saturated and I e_k pushes further)
        x_f <- x_f + T N (c_w r_k - y_k - f_k)

    Without limits its transfer function from ``e`` to ``u`` is ``control.c2d(P + I/s + D N s/(s + N),
    T, m)`` with ``m`` = ``"euler"``, ``"backward_diff"`` or ``"tustin"``.

    Parameters
    ----------
    P, I, D : float, default 1.0, 0.0, 0.0
        Gains, as for :class:`PID`.
    N : float, default 100.0
        Derivative filter coefficient [rad/s], > 0.
    period : float, default 0.01
        Sample period ``T`` [s].
    method : {"forward_euler", "backward_euler", "trapezoidal"}, default "forward_euler"
        Integration method of the integral and the filter.
    b, c : float, default 1.0
        Set-point weights of the proportional and derivative terms.
    lower, upper : float, optional
        Output limits.
    anti_windup : {"back_calculation", "clamping", "none"}, default "back_calculation"
    tracking_gain : float, default 1.0
        Back-calculation gain ``Kb`` [1/s].
    x0 : float, default 0.0
        Initial integrator state.
    offset : float, default 0.0
        Time of the first hit [s], ``0 <= offset < period`` (hits at ``offset + k period``).
    name : str, optional
        Block name.

    Ports: r, y : inputs, scalars (sampled at the hits); u : output, scalar, held; direct feedthrough from
    ``r`` and ``y``. Sample time: discrete ``T``.
    """

    def __init__(self, P: float = 1.0, I: float = 0.0, D: float = 0.0, N: float = 100.0, *, period: float = 0.01,
                 method: str = "forward_euler", b: float = 1.0, c: float = 1.0, lower: Any = None,
                 upper: Any = None, anti_windup: str = "back_calculation", tracking_gain: float = 1.0,
                 x0: float = 0.0, offset: float = 0.0, name: str | None = None) -> None:
        super().__init__(name)
        self.period = scalar(self, "period", period, positive)
        self.method, self._c = method, _method(self, method)
        if anti_windup not in ("back_calculation", "clamping", "none"):
            raise DeclarationError(f"DiscretePID '{self.name}': anti_windup must be back_calculation, clamping or "
                                   f"none, got {anti_windup!r}", block=self.name, parameter="anti_windup")
        self.anti_windup = anti_windup
        values = {"P": Param(P, "proportional gain"), "I": Param(I, "integral gain [1/s]"),
                  "D": Param(D, "derivative gain [s]"), "N": Param(N, "derivative filter [rad/s]", positive),
                  "b": Param(b, "set-point weight (P)"), "c": Param(c, "set-point weight (D)"),
                  "tracking_gain": Param(tracking_gain, "back-calculation gain [1/s]"), "x0": Param(x0, "initial integral")}
        declare_shaped(self, (), {**values, **limit_parameters(lower, upper, "output limit")}, ())
        self._lo, self._hi = lower is not None, upper is not None
        self.declare_input("r", ())
        self.declare_input("y", ())
        declare_rate(self, self.period, offset)
        self.declare_discrete_state((2,), initial=_pid_initial)
        self.declare_output("u", (), self.calc_u)
        self.declare_update(self.update)

    def _terms(self, ctx: LocalContext) -> tuple[Any, Any, Any, Any]:
        p, r, y, z = ctx.p, ctx.u["r"], ctx.u["y"], ctx.z
        cT = self._c * self.period
        e, ed = r - y, p["c"] * r - y
        f = (z[1] + cT * p["N"] * ed) / (1.0 + cT * p["N"])
        v = p["P"] * (p["b"] * r - y) + z[0] + cT * p["I"] * e + p["D"] * p["N"] * (ed - f)
        return v, e, ed - f, clip(ctx.xp, v, p, self._lo, self._hi)

    def calc_u(self, ctx: LocalContext) -> Any:
        return self._terms(ctx)[3]

    def update(self, ctx: LocalContext) -> Any:
        """The next integrator and filter states."""
        xp, p, z, T = ctx.xp, ctx.p, ctx.z, self.period
        v, e, d_err, u = self._terms(ctx)
        w = p["I"] * e
        if (self._lo or self._hi) and self.anti_windup == "back_calculation":
            w = w + p["tracking_gain"] * (u - v)
        elif (self._lo or self._hi) and self.anti_windup == "clamping":
            hold = 0.0
            if self._hi:
                hold = hold + xp.where(v > p["upper"], xp.where(w > 0, 1.0, 0.0), 0.0)
            if self._lo:
                hold = hold + xp.where(v < p["lower"], xp.where(w < 0, 1.0, 0.0), 0.0)
            w = w * (1.0 - hold)
        return xp.stack([z[0] + T * w, z[1] + T * p["N"] * d_err])


class DiscreteIntegrator(Block):
    """Simulink's Discrete-Time Integrator: ``y = x + c K u``, ``x <- sat(x + T K u)``, with limits and reset.

    At its switches (its hits ``k T``) the output is computed from this hit's input (``c = 0`` for
    forward Euler, which reads no input: it breaks a loop, as a unit delay does) and held until the
    next hit; a continuous block it drives sees the held value during the whole step after the hit.

    Parameters
    ----------
    K : float, default 1.0
        Gain (unit of y per unit of u per s).
    period : float, default 0.01
        Sample period ``T`` [s].
    method : {"forward_euler", "backward_euler", "trapezoidal"}, default "forward_euler"
    lower, upper : float, optional
        Limits of the state and the output (saturating integrator).
    x0 : float, default 0.0
        Initial state, and the value a reset sets.
    offset : float, default 0.0
        Time of the first hit [s], ``0 <= offset < period`` (hits at ``offset + k period``).
    reset : bool, default False
        Declare an input ``reset``: at a hit where it is > 0 the output is ``x0`` and the state
        restarts from ``x0`` (level reset).
    name : str, optional
        Block name.

    Ports: u : input, scalar; reset : input, scalar (with ``reset=True``); y : output, scalar, held; direct
    feedthrough from ``u`` unless forward Euler. Sample time: discrete ``T``.
    """

    def __init__(self, K: float = 1.0, *, period: float = 0.01, method: str = "forward_euler", lower: Any = None,
                 upper: Any = None, x0: float = 0.0, reset: bool = False, offset: float = 0.0,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.period = scalar(self, "period", period, positive)
        self._c = _method(self, method)
        self.method, self.reset = method, bool(reset)
        declare_shaped(self, (), {"K": Param(K, "gain"), "x0": Param(x0, "initial state"),
                                  **limit_parameters(lower, upper)}, ())
        self._lo, self._hi = lower is not None, upper is not None
        self.declare_input("u", ())
        if self.reset:
            self.declare_input("reset", ())
        declare_rate(self, self.period, offset)
        self.declare_discrete_state((), initial=initial_x0)
        ft = [n for n in (("u",) if self._c else ()) + (("reset",) if self.reset else ())]
        self.declare_output("y", (), self.calc_y, feedthrough=ft)
        self.declare_update(self.update)

    def _reset(self, ctx: LocalContext, value: Any, fallback: Any) -> Any:
        if not self.reset:
            return value
        return ctx.xp.where(ctx.u["reset"] > 0, fallback, value)

    def calc_y(self, ctx: LocalContext) -> Any:
        p = ctx.p
        # forward Euler declares no feedthrough from u, so it must not read u here (it may not be computed yet)
        y = clip(ctx.xp, ctx.z + self._c * self.period * p["K"] * ctx.u["u"] if self._c else ctx.z, p, self._lo,
                 self._hi)
        return self._reset(ctx, y, p["x0"])

    def update(self, ctx: LocalContext) -> Any:
        """The next state."""
        p = ctx.p
        x = clip(ctx.xp, ctx.z + self.period * p["K"] * ctx.u["u"], p, self._lo, self._hi)
        return self._reset(ctx, x, p["x0"])


class KalmanFilter(Block):
    """A steady-state discrete Kalman filter (predictor form, python-control's ``dlqe``).

    For the model ``x[k+1] = A x[k] + B u[k] + G w[k]``, ``y[k] = C x[k] + D u[k] + v[k]``
    (``E{w w'} = QN``, ``E{v v'} = RN``) the estimate is

        x_e[k+1] = A x_e[k] + B u[k] + L (y[k] - C x_e[k] - D u[k]),

    with ``L`` from ``control.dlqe(A, G, C, QN, RN)`` (or given); the error ``x - x_e`` then has
    the steady-state covariance ``P`` of that design. The output at hit ``k`` is ``x_e[k]``
    (no direct feedthrough).

    Parameters
    ----------
    sys : control.StateSpace
        The discrete model (``dt > 0`` is the block's sample period).
    G : array_like, (n, q), optional
        Process-noise input matrix; default the identity.
    QN : array_like, (q, q), optional
        Process-noise covariance (with ``RN``, to design ``L``).
    RN : array_like, (p, p), optional
        Measurement-noise covariance.
    L : array_like, (n, p), optional
        A gain to use instead of designing one.
    x0 : array_like, (n,), optional
        Initial estimate; default zeros.
    name : str, optional
        Block name.

    Attributes
    ----------
    L, P, poles : ndarray
        Gain, error covariance (``None`` for a given ``L``) and estimator eigenvalues.

    Ports: u : input, ``(m,)`` (absent when the model has no inputs); y : input, ``(p,)``, the measurement;
    x_hat : output, ``(n,)``, held. Sample time: discrete ``sys.dt``.
    """

    def __init__(self, sys: Any, G: Any = None, QN: Any = None, RN: Any = None, *, L: Any = None, x0: Any = None,
                 name: str | None = None) -> None:
        import control as ct
        super().__init__(name)
        if not isinstance(sys, ct.StateSpace) or not sys.dt or sys.dt is True:
            raise DeclarationError(f"KalmanFilter '{self.name}': sys must be a discrete control.StateSpace with a "
                                   "numeric dt (e.g. control.c2d(plant, T))", block=self.name, parameter="sys")
        A, B, C, D = (np.asarray(getattr(sys, k), dtype=float) for k in "ABCD")
        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        G = np.eye(n) if G is None else np.atleast_2d(numeric(self, "G", G))
        if L is None:
            if QN is None or RN is None:
                raise DeclarationError(f"KalmanFilter '{self.name}': give QN and RN (to design L) or L",
                                       block=self.name, parameter="QN")
            try:
                L_, P_, E_ = ct.dlqe(A, G, C, np.atleast_2d(QN), np.atleast_2d(RN))
            except Exception as exc:
                raise ParameterError(f"KalmanFilter '{self.name}': control.dlqe failed: {exc}", block=self.name,
                                     parameter="QN") from None
            self.P = np.asarray(P_)
        else:
            L_, self.P = np.atleast_2d(numeric(self, "L", L)), None
            E_ = np.linalg.eigvals(A - L_ @ C)
        self.L, self.poles = np.asarray(L_).reshape(n, p), np.asarray(E_)
        self.period, self._m = float(sys.dt), m
        for k, v in (("A", A), ("B", B), ("C", C), ("D", D), ("L", self.L)):
            self.declare_parameter(k, v)
        x0 = np.zeros(n) if x0 is None else numeric(self, "x0", x0).reshape(n)
        self.declare_parameter("x0", x0, doc="initial estimate")
        if m:
            self.declare_input("u", (m,))
        self.declare_input("y", (p,))
        self.declare_sample_time(SampleTime.discrete(self.period))
        self.declare_discrete_state((n,), initial=initial_x0)
        self.declare_output("x_hat", (n,), self.calc_x_hat, feedthrough=())
        self.declare_update(self.update)

    def calc_x_hat(self, ctx: LocalContext) -> Any:
        return ctx.z

    def update(self, ctx: LocalContext) -> Any:
        """The next estimate."""
        p, z = ctx.p, ctx.z
        innov = ctx.u["y"] - p["C"] @ z
        nxt = p["A"] @ z + p["L"] @ innov
        if self._m:
            u = ctx.u["u"]
            nxt = nxt + p["B"] @ u - p["L"] @ (p["D"] @ u)
        return nxt
