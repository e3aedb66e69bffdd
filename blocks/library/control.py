"""Continuous controllers and filters: PID, LeadLag, FirstOrderLowPass, Derivative; StateFeedback and LQR.

Everything here is symbolic (CasADi) and continuous-time; the element-wise blocks take their
shape from their wiring when it is not given (a SISO loop needs no shape arguments).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block, LocalContext
from ..errors import DeclarationError, ParameterError
from ..checks import nonnegative, positive
from ._common import declare_shaped, declare_shaped_state, limit_parameters, numeric, shape_is_open
from .feedthrough import Param

__all__ = ["DiscreteLQR", "PID", "LeadLag", "FirstOrderLowPass", "Derivative", "StateFeedback", "LQR"]

_ANTI_WINDUP = ("none", "back_calculation", "clamping")


class PID(Block):
    """A PID controller with derivative filter, set-point weights, output limits and anti-windup.

    Parallel form (``form="parallel"``, Simulink's parallel PID)::

        u = sat( P (b r - y) + I_int + D N (c r - y - x_d) )
        dx_d/dt = N (c r - y - x_d)                 (so D N s / (s + N) acts on c r - y)
        dI_int/dt = I (r - y) + Kb (u - v)          (v the unsaturated output)

    Ideal form (``form="ideal"``): ``P`` multiplies every term, ``u = sat(P [(b r - y) + ...])``,
    i.e. ``I`` and ``D`` above become ``P I`` and ``P D``. The integrator state ``I_int`` is the
    integral *term* (unit of ``u``), so a change of ``I`` during a run (a parameter override on a
    continued context) does not make the output jump: the change is bumpless.

    Anti-windup, active only with limits: ``"back_calculation"`` adds ``Kb (u - v)`` to the
    integrator input (``Kb`` = ``tracking_gain`` [1/s]: the integral term relaxes towards the
    limit with time constant ``1 / Kb`` while saturated); ``"clamping"`` stops integrating
    while the output is saturated and the error would drive it further (conditional
    integration); ``"none"`` integrates always.

    Parameters
    ----------
    P, I, D : float, default 1.0, 0.0, 0.0
        Proportional [u per unit of e], integral [u per unit of e per s] and derivative
        [u s per unit of e] gains (ideal form: P times [1, 1/s, s] weights).
    N : float, default 100.0
        Derivative filter coefficient [rad/s], > 0 (the pole of the filtered derivative).
    b, c : float, default 1.0
        Set-point weights of the proportional and derivative terms.
    form : {"parallel", "ideal"}, default "parallel"
    lower, upper : float, optional
        Output limits (unit of ``u``); none by default.
    anti_windup : {"back_calculation", "clamping", "none"}, default "back_calculation"
    tracking_gain : float, default 1.0
        Back-calculation gain ``Kb`` [1/s], >= 0.
    x0 : float, default 0.0
        Initial integral term (unit of ``u``).
    shape, name
        Shape of ``r``, ``y`` and ``u`` (element-wise controllers); default: from the wiring; and the block's name.

    Ports: r : input, reference, ``shape``; y : input, measurement, ``shape``; u : output, control, ``shape``;
    direct feedthrough from ``r`` and ``y``.

    Notes
    -----
    States: ``[I_int, x_d]`` (continuous). Sample time: continuous. All gains, weights,
    limits and ``N`` are declared parameters; ``form``, ``anti_windup`` and which limits
    exist are structural.
    """

    def __init__(self, P: Any = 1.0, I: Any = 0.0, D: Any = 0.0, N: Any = 100.0, *, b: Any = 1.0, c: Any = 1.0,
                 form: str = "parallel", lower: Any = None, upper: Any = None,
                 anti_windup: str = "back_calculation", tracking_gain: Any = 1.0, x0: Any = 0.0,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        if form not in ("parallel", "ideal"):
            raise DeclarationError(f"PID '{self.name}': form must be 'parallel' or 'ideal', got {form!r}",
                                   block=self.name, parameter="form")
        if anti_windup not in _ANTI_WINDUP:
            raise DeclarationError(f"PID '{self.name}': anti_windup must be one of {', '.join(_ANTI_WINDUP)}, got "
                                   f"{anti_windup!r}", block=self.name, parameter="anti_windup")
        self.form, self.anti_windup = form, anti_windup
        values = {"P": Param(P, "proportional gain"), "I": Param(I, "integral gain [1/s]"),
                  "D": Param(D, "derivative gain [s]"), "N": Param(N, "derivative filter [rad/s]", positive),
                  "b": Param(b, "set-point weight (P)"), "c": Param(c, "set-point weight (D)"),
                  "tracking_gain": Param(tracking_gain, "back-calculation gain [1/s]", nonnegative),
                  "x0": Param(x0, "initial integral term")}
        limits = limit_parameters(lower, upper, "output limit")
        values.update(limits)
        shp = declare_shaped(self, shape, values, ("r", "y"))
        self._has_lower, self._has_upper = "lower" in limits, "upper" in limits
        self._shape = shp
        n = int(np.prod(shp)) if shp else 1
        self._n = n
        self.declare_state((2 * n,), initial=self._initial_state)
        self.declare_output("u", shp, self.calc_u)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def _initial_state(self, p: dict[str, np.ndarray]) -> np.ndarray:
        # a method, not a lambda: the block pickles (process pools, Dask, the warm-start key)
        return np.concatenate([np.ravel(p["x0"]), np.zeros(self._n)])

    # -- the two state halves in the port's shape (scalar, vector or matrix)
    def _split(self, ctx: LocalContext) -> tuple[Any, Any]:
        x, n, shp, xp = ctx.x, self._n, self._shape, ctx.xp
        i_int, x_d = x[:n], x[n:]
        if shp == ():
            return i_int[0], x_d[0]
        if len(shp) == 2:
            return xp.reshape(i_int, shp), xp.reshape(x_d, shp)
        return i_int, x_d

    def _terms(self, ctx: LocalContext) -> tuple[Any, Any, Any, Any]:
        p, r, y = ctx.p, ctx.u["r"], ctx.u["y"]
        i_int, x_d = self._split(ctx)
        d_in = p["c"] * r - y
        scale = p["P"] if self.form == "ideal" else 1.0
        v = p["P"] * (p["b"] * r - y) + i_int + scale * p["D"] * p["N"] * (d_in - x_d)
        return v, d_in - x_d, r - y, scale

    def _saturate(self, xp: Any, v: Any, p: dict) -> Any:
        if self._has_lower:
            v = xp.maximum(v, p["lower"])
        if self._has_upper:
            v = xp.minimum(v, p["upper"])
        return v

    def calc_u(self, ctx: LocalContext) -> Any:
        v, _, _, _ = self._terms(ctx)
        return self._saturate(ctx.xp, v, ctx.p)

    def derivatives(self, ctx: LocalContext) -> Any:
        xp, p = ctx.xp, ctx.p
        v, d_err, e, scale = self._terms(ctx)
        di = scale * p["I"] * e
        limited = self._has_lower or self._has_upper
        if limited and self.anti_windup == "back_calculation":
            di = di + p["tracking_gain"] * (self._saturate(xp, v, p) - v)
        elif limited and self.anti_windup == "clamping":
            push_up = xp.where(di > 0, 1.0, 0.0)
            push_down = xp.where(di < 0, 1.0, 0.0)
            hold = 0.0
            if self._has_upper:
                hold = hold + xp.where(v > p["upper"], push_up, 0.0)
            if self._has_lower:
                hold = hold + xp.where(v < p["lower"], push_down, 0.0)
            di = di * (1.0 - hold)
        dd = p["N"] * d_err
        if xp.symbolic:
            return xp.concat([xp.reshape(di, (self._n,)) if len(self._shape) == 2 else di,
                              xp.reshape(dd, (self._n,)) if len(self._shape) == 2 else dd])
        return np.concatenate([np.ravel(di), np.ravel(dd)])


class LeadLag(Block):
    """A lead-lag compensator ``y = K (T_lead s + 1) / (T_lag s + 1) u``, element-wise.

    Realised as ``dx/dt = (u - x) / T_lag``, ``y = K (a u + (1 - a) x)`` with
    ``a = T_lead / T_lag`` (so ``x(0) = 0`` is the rest state for ``u = 0``).

    Parameters
    ----------
    K : array_like, default 1.0
        Static gain.
    T_lead : array_like, default 1.0
        Zero time constant [s], >= 0 (lead when ``T_lead > T_lag``).
    T_lag : array_like, default 0.1
        Pole time constant [s], > 0.
    x0 : array_like, default 0.0
        Initial filter state (unit of ``u``).
    shape, name
        Shape of ``u`` and ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; direct feedthrough (``K T_lead / T_lag``). Sample
    time: continuous.
    """

    def __init__(self, K: Any = 1.0, T_lead: Any = 1.0, T_lag: Any = 0.1, *, x0: Any = 0.0, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        vals = {"K": Param(K, "gain"), "T_lead": Param(T_lead, "lead time constant [s]", nonnegative),
                "T_lag": Param(T_lag, "lag time constant [s]", positive), "x0": Param(x0, "initial state")}
        declare_shaped_state(self, shape, vals, self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        p = ctx.p
        a = p["T_lead"] / p["T_lag"]
        return p["K"] * (a * ctx.u["u"] + (1.0 - a) * ctx.x)

    def derivatives(self, ctx: LocalContext) -> Any:
        return (ctx.u["u"] - ctx.x) / ctx.p["T_lag"]


class FirstOrderLowPass(Block):
    """A first-order low-pass filter ``y = u / (tau s + 1)``: ``dy/dt = (u - y) / tau``, element-wise.

    Parameters
    ----------
    tau : array_like, default 1.0
        Time constant [s], > 0 (cut-off ``1 / (2 pi tau)`` Hz).
    x0 : array_like, default 0.0
        Initial output.
    shape, name
        Shape of ``u`` and ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape``; no direct feedthrough. Sample time: continuous.
    """

    def __init__(self, tau: Any = 1.0, *, x0: Any = 0.0, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        vals = {"tau": Param(tau, "time constant [s]", positive), "x0": Param(x0, "initial output")}
        declare_shaped_state(self, shape, vals, self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.x

    def derivatives(self, ctx: LocalContext) -> Any:
        return (ctx.u["u"] - ctx.x) / ctx.p["tau"]


class Derivative(Block):
    """A filtered derivative ``y = N s / (s + N) u``: ``y = N (u - x)``, ``dx/dt = N (u - x)``.

    For frequencies well below ``N`` [rad/s] ``y`` is ``du/dt``; a pure derivative would
    amplify noise without bound and has no state-space realisation.

    Parameters
    ----------
    N : array_like, default 100.0
        Filter bandwidth [rad/s], > 0.
    x0 : array_like, default 0.0
        Initial filter state: set it to ``u(0)`` to start without a spike.
    shape, name
        Shape of ``u`` and ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: u : input, ``shape``; y : output, ``shape`` (unit of u per s); direct feedthrough. Sample time:
    continuous.
    """

    def __init__(self, N: Any = 100.0, *, x0: Any = 0.0, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        vals = {"N": Param(N, "filter bandwidth [rad/s]", positive), "x0": Param(x0, "initial filter state")}
        declare_shaped_state(self, shape, vals, self.calc_y)

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.p["N"] * (ctx.u["u"] - ctx.x)

    def derivatives(self, ctx: LocalContext) -> Any:
        return ctx.p["N"] * (ctx.u["u"] - ctx.x)


class StateFeedback(Block):
    """State feedback ``u = -K (x - x_ref)`` (``x_ref`` an input when ``reference=True``, else 0).

    Parameters
    ----------
    K : array_like, (m, n)
        Gain matrix (python-control's convention: ``u = -K x``); a declared parameter.
    reference : bool, default False
        Declare an input ``r`` (the desired state, shape ``(n,)``).
    name : str, optional
        Block name.

    Ports: x : input, ``(n,)``; r : input, ``(n,)`` (with ``reference=True``); u : output, ``(m,)``; direct
    feedthrough. Sample time: inherited.
    """

    def __init__(self, K: Any, *, reference: bool = False, name: str | None = None) -> None:
        super().__init__(name)
        k = numeric(self, "K", K)
        if k.ndim == 1:
            k = k.reshape(1, -1)
        if k.ndim != 2:
            raise ParameterError(f"{type(self).__name__} '{self.name}': K must be a matrix (m, n), got shape "
                                 f"{k.shape}", block=self.name, parameter="K")
        self.reference = bool(reference)
        self.declare_parameter("K", k, doc="feedback gain, u = -K (x - r)")
        self.declare_input("x", (k.shape[1],))
        if self.reference:
            self.declare_input("r", (k.shape[1],))
        self.declare_output("u", (k.shape[0],), self.calc_u)

    @property
    def K(self) -> np.ndarray:
        """The default gain matrix, ``(m, n)``."""
        return self.parameters["K"].default.copy()

    def calc_u(self, ctx: LocalContext) -> Any:
        x = ctx.u["x"] - ctx.u["r"] if self.reference else ctx.u["x"]
        return -(ctx.p["K"] @ x)


class LQR(StateFeedback):
    """State feedback with the LQR gain of a linear model (``control.lqr``), ``u = -K (x - x_ref)``.

    ``K`` minimises ``integral of x' Q x + u' R u (+ 2 x' N u)`` for ``dx/dt = A x + B u``.
    The model may be a ``control.StateSpace``, a :class:`~blocks.library.StateSpace` block,
    or a built diagram, which is linearized exactly at its default context
    (:func:`blocks.linearize`, its inputs as ``u`` and its states as ``x``; pass
    ``linearize_kw`` for an operating point).

    Parameters
    ----------
    model : control.StateSpace, StateSpace block or Diagram
        The plant; must be continuous-time.
    Q : array_like, (n, n)
        State weight, symmetric positive semi-definite.
    R : array_like, (m, m)
        Input weight, symmetric positive definite.
    reference : bool, default False
        Declare an input ``r`` (the desired state).
    linearize_kw : dict, optional
        Keyword arguments for :func:`blocks.linearize` when ``model`` is a diagram.
    name : str, optional
        Block name.

    Ports: x : input, state ``(n,)`` (the plant's state, in its order); r : input, ``(n,)`` (with
    ``reference=True``); u : output, ``(m,)``; direct feedthrough. Sample time: inherited.

    Attributes
    ----------
    S : ndarray
        Solution of the Riccati equation.
    poles : ndarray
        Closed-loop eigenvalues of ``A - B K``.
    """

    _discrete = False

    def __init__(self, model: Any, Q: Any, R: Any, *, reference: bool = False, linearize_kw: dict | None = None,
                 name: str | None = None) -> None:
        import control as ct  # heavy: imported only for a design
        Block.__init__(self, name)
        sys = self._model(model, linearize_kw, ct)
        design = ct.dlqr if self._discrete else ct.lqr
        try:
            K, S, E = design(sys, np.asarray(Q, dtype=float), np.asarray(R, dtype=float))
        except Exception as exc:  # python-control raises ValueError/ControlArgument/LinAlgError variously
            raise ParameterError(f"{type(self).__name__} '{self.name}': control.{design.__name__} failed: {exc}",
                                 block=self.name, parameter="Q") from None
        self.S, self.poles = np.asarray(S), np.asarray(E)
        StateFeedback.__init__(self, np.asarray(K), reference=reference, name=self.name)

    def _model(self, model: Any, linearize_kw: dict | None, ct: Any) -> Any:
        from ..diagram import Diagram
        from .linear import StateSpace
        if isinstance(model, Diagram):
            from ..symbolic.linearization import linearize
            model = linearize(model, **(linearize_kw or {}))
        elif isinstance(model, StateSpace):
            model = model.to_control()
        if not isinstance(model, ct.StateSpace):
            raise DeclarationError(f"LQR '{self.name}': model must be a control.StateSpace, a StateSpace block or a "
                                   f"Diagram, got {type(model).__name__}", block=self.name)
        if (model.dt not in (0, None)) != self._discrete:
            raise DeclarationError(f"{type(self).__name__} '{self.name}': the model is "
                                   f"{'continuous' if self._discrete else f'discrete (dt = {model.dt})'}; use "
                                   f"{'LQR' if self._discrete else 'DiscreteLQR'} for it", block=self.name)
        return model


class DiscreteLQR(LQR):
    """State feedback with the discrete LQR gain (``control.dlqr``), ``u_k = -K (x_k - x_ref)``.

    ``K`` minimises ``sum_k x_k' Q x_k + u_k' R u_k`` for ``x_{k+1} = A x_k + B u_k``; the model is a
    discrete ``control.StateSpace``, a discrete :class:`~blocks.library.StateSpace` block, or a built
    sampled-data diagram (linearized exactly by :func:`blocks.linearize`, which discretises it). Its
    ``S`` is the discrete Riccati solution and its ``poles`` lie inside the unit circle.

    Parameters
    ----------
    model, Q, R, reference, linearize_kw, name
        As for :class:`LQR`, with a model of ``dt > 0``.

    Ports: as :class:`LQR`'s; sample time inherited (place it after the plant's sampler).
    """

    _discrete = True

    def __init__(self, model: Any, Q: Any, R: Any, *, reference: bool = False, linearize_kw: dict | None = None,
                 name: str | None = None) -> None:
        super().__init__(model, Q, R, reference=reference, linearize_kw=linearize_kw, name=name)
