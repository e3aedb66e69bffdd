"""Linear dynamic blocks: Integrator, StateSpace and TransferFunction (from python-control)."""

from __future__ import annotations

import functools
from typing import Any

import sys as _sys

import numpy as np

from ..block import Block, LocalContext, SampleTime
from ..errors import DeclarationError, ParameterError
from ._common import broadcast_values, declare_shaped, declare_shaped_state, lift, numeric, shape_is_open
from .feedthrough import Param
from .realization import is_proper, realize

__all__ = ["SecondOrderIntegrator", "Integrator", "StateSpace", "TransferFunction", "DiscreteStateSpace", "DiscreteTransferFunction"]


def _control_isinstance(obj: Any, name: str) -> bool:
    """``isinstance(obj, control.<name>)`` without importing python-control (slow: scipy.signal, matplotlib).

    An object of that class can only exist once python-control has been imported by its creator.
    """
    ct = _sys.modules.get("control")
    return ct is not None and isinstance(obj, getattr(ct, name))


def _ct():
    import control
    return control


class Integrator(Block):
    """A continuous integrator ``dx/dt = u``, ``y = x``, ``x(0) = x0``.

    Parameters
    ----------
    shape : int or tuple of int, optional
        Shape of ``u``, ``x`` and ``y``; default: the shape of ``x0``, or for a scalar ``x0``
        the shape of what the block is wired to (resolved at ``build()``, :mod:`blocks.shapes`).
    x0 : array_like, default 0.0
        Initial state (unit of ``y``); broadcast to ``shape``. Declared as parameter
        ``x0``, so the initial state follows a parameter override.
    name : str, optional
        Block name.

    Ports: u : input, ``shape`` (unit of ``y`` per second); y : output, ``shape``; no direct feedthrough (it
    breaks algebraic loops); Sample time: continuous.
    """

    def __init__(self, shape: Any = None, x0: Any = 0.0, *, name: str | None = None) -> None:
        super().__init__(name)
        values = {"x0": Param(x0, "initial state")}
        declare_shaped_state(self, shape, values, self.calc_y, feedthrough=())

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.x

    def derivatives(self, ctx: LocalContext) -> Any:
        return ctx.u["u"]


def _initial_from(pname: str) -> Any:
    # a partial of a module-level function, not a closure: diagrams must pickle (process pools)
    return functools.partial(_parameter_value, pname)


def _parameter_value(pname: str, p: dict[str, np.ndarray]) -> np.ndarray:
    return p[pname]


class SecondOrderIntegrator(Block):
    """Two integrators in a chain (Simulink's Second-Order Integrator, without limits): ``dx/dt = v``, ``dv/dt = u``.

    Parameters
    ----------
    x0, v0 : array_like, default 0.0
        Initial position and velocity (declared parameters; the initial state follows them).
    shape, name
        Shape of ``u``, ``x`` and ``dx`` (``shape``, that of ``x0``/``v0``, or the wiring's); the block's name.

    Ports: ``u`` (the second derivative); ``x`` and ``dx`` (its first derivative) of ``shape``, no direct
    feedthrough. Sample time: continuous. Simulink's limits on ``x`` and ``dx`` (with their resets of
    the velocity) are not offered: saturate the outputs, or use a block with events, where needed.
    """

    def __init__(self, *, x0: Any = 0.0, v0: Any = 0.0, shape: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        values = {"x0": Param(x0, "initial position"), "v0": Param(v0, "initial velocity")}
        shp = declare_shaped(self, shape, values)
        self._shape, self._size = shp, int(np.prod(shp)) if shp else 1
        self.declare_state((2 * self._size,), initial=self._initial_state)
        self.declare_output("x", shp, self.calc_x, feedthrough=())
        self.declare_output("dx", shp, self.calc_dx, feedthrough=())
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def _initial_state(self, p: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([np.ravel(p["x0"]), np.ravel(p["v0"])])

    def _half(self, ctx: LocalContext, k: int) -> Any:
        h = ctx.x[k * self._size:(k + 1) * self._size]
        if self._shape == ():
            return h[0]
        return h if len(self._shape) == 1 else ctx.xp.reshape(h, self._shape)

    def calc_x(self, ctx: LocalContext) -> Any:
        return self._half(ctx, 0)

    def calc_dx(self, ctx: LocalContext) -> Any:
        return self._half(ctx, 1)

    def derivatives(self, ctx: LocalContext) -> Any:
        xp, u = ctx.xp, ctx.u["u"]
        if self._shape == ():
            u = xp.stack([u]) if xp.symbolic else np.array([u], dtype=float)
        elif len(self._shape) == 2:
            u = xp.reshape(u, (self._size,))
        return xp.concat([ctx.x[self._size:], u])


class StateSpace(Block):
    """A linear time-invariant system from a ``control.StateSpace`` (continuous or discrete).

    Continuous time (``sys.dt == 0`` or ``None``)::

        dx/dt = A x + B u,    y = C x + D u,    x(0) = x0

    Discrete time (``sys.dt > 0``): a discrete block with sample time ``dt`` (hits at
    ``t_k = k dt``, the first at ``t = 0``; see :class:`blocks.SampleTime`). At each hit,

        y_k = C x_k + D u_k,    x_{k+1} = A x_k + B u_k,

    with ``u_k`` the input of this hit (computed before the block in the sorted order),
    and ``y`` is held until the next hit: the convention of ``control.forced_response``
    and of a sampled controller, so ``ZeroOrderHold -> StateSpace(c2d controller) -> plant``
    is the textbook sampled-data loop with no extra delay. The discrete state is ``x_k``,
    shape ``(n,)``.

    Parameters
    ----------
    sys : control.StateSpace or tuple (A, B, C, D)
        The system; a tuple means continuous time. ``A`` is ``(n, n)``, ``B`` ``(n, m)``,
        ``C`` ``(p, n)``, ``D`` ``(p, m)``. ``dt=True`` (discrete, unspecified period) is
        refused: give the sample time [s].
    x0 : array_like, optional
        Initial state ``x(0)`` (or ``x[0]``), shape ``(n,)``; default zeros.
    offset : float, default 0.0
        Discrete time: the time of the first hit [s], ``0 <= offset < dt`` (hits at ``offset + k dt``).
    name : str, optional
        Block name.

    Ports: u : input, ``(m,)`` (absent when ``m == 0``); y : output, ``(p,)``; direct feedthrough from ``u``
    exactly when ``D != 0``.

    Notes
    -----
    ``A, B, C, D`` and ``x0`` are declared parameters and can be overridden in a context,
    but ``D`` may become nonzero only if it was nonzero at construction (the feedthrough
    declaration, and so the algebraic-loop analysis, is fixed then). The sample time is
    structural and cannot be swept.
    """

    def __init__(self, sys: Any, x0: Any = None, *, offset: float = 0.0, name: str | None = None) -> None:
        super().__init__(name)
        A, B, C, D, dt = self._matrices(sys)
        if offset and dt == 0:
            raise ParameterError(f"{type(self).__name__} '{self.name}': an offset needs a discrete system (dt > 0)",
                                 block=self.name, parameter="offset")
        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        if p == 0:
            raise ParameterError(f"{type(self).__name__} '{self.name}': the system has no outputs",
                                 block=self.name, parameter="C")
        x0 = np.zeros(n) if x0 is None else numeric(self, "x0", x0)
        if x0.size != n:
            raise ParameterError(f"{type(self).__name__} '{self.name}': x0 must have {n} entries (one per state), "
                                 f"got shape {x0.shape}", block=self.name, parameter="x0")
        self.dt = dt
        self._n, self._m, self._p = n, m, p
        self._feedthrough = bool(np.any(D != 0))
        for pname, value in (("A", A), ("B", B), ("C", C), ("D", D), ("x0", x0.reshape(n))):
            self.declare_parameter(pname, value)
        if m:
            self.declare_input("u", (m,))
        if dt > 0:
            try:
                self.declare_sample_time(SampleTime.discrete(dt, float(offset)))
            except DeclarationError as e:
                raise ParameterError(str(e), block=self.name, parameter="offset") from None
        if n and dt == 0:
            self.declare_state((n,), initial=_initial_from("x0"))
        elif n:
            self.declare_discrete_state((n,), initial=_initial_from("x0"))
        self.declare_output("y", (p,), self._choose_output(), feedthrough=("u",) if self._feedthrough else ())
        if n and dt > 0:
            self.declare_update(self.update)

    # ------------------------------------------------------------------ construction
    def _matrices(self, sys: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        kind = type(self).__name__
        if _control_isinstance(sys, "StateSpace"):
            dt = sys.dt
            if dt is True:
                raise ParameterError(f"{kind} '{self.name}': the system is discrete with an unspecified sample "
                                     "time (dt=True); build it with a numeric dt [s]", block=self.name, parameter="dt")
            dt = 0.0 if dt is None else float(dt)
            if not (np.isfinite(dt) and dt >= 0):
                raise ParameterError(f"{kind} '{self.name}': sample time dt must be > 0 (or 0 for continuous), "
                                     f"got {sys.dt}", block=self.name, parameter="dt")
            mats = [np.asarray(getattr(sys, k), dtype=float) for k in "ABCD"]
        elif _control_isinstance(sys, "TransferFunction"):
            raise DeclarationError(f"{kind} '{self.name}': got a transfer function; use "
                                   "blocks.library.TransferFunction(tf) for it", block=self.name)
        elif isinstance(sys, (tuple, list)) and len(sys) == 4:
            mats = [np.atleast_2d(numeric(self, k, v)) for k, v in zip("ABCD", sys)]
            dt = 0.0
        else:
            raise DeclarationError(f"{kind} '{self.name}': sys must be a control.StateSpace or a tuple (A, B, C, D), "
                                   f"got {type(sys).__name__}", block=self.name)
        for k, mat in zip("ABCD", mats):
            numeric(self, k, mat)
            if mat.ndim != 2:
                raise ParameterError(f"{kind} '{self.name}': {k} must be a matrix, got shape {mat.shape}",
                                     block=self.name, parameter=k)
        A, B, C, D = mats
        n = A.shape[0]
        expected = {"A": (n, n), "B": (n, B.shape[1]), "C": (C.shape[0], n), "D": (C.shape[0], B.shape[1])}
        for k, mat in zip("ABCD", mats):
            if mat.shape != expected[k]:
                raise ParameterError(f"{kind} '{self.name}': {k} has shape {mat.shape}, expected {expected[k]} from "
                                     f"A {A.shape}, B {B.shape}, C {C.shape}", block=self.name, parameter=k)
        return A, B, C, D, dt

    def _choose_output(self):
        discrete = self.dt > 0
        if self._n and self._feedthrough:
            return self.calc_y_discrete_feedthrough if discrete else self.calc_y_feedthrough
        if self._n:
            return self.calc_y_discrete if discrete else self.calc_y
        return self.calc_y_static if self._feedthrough else self.calc_y_zero

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """Refuse a nonzero ``D`` override when the block was built without feedthrough.

        A block built with ``D = 0`` declares no feedthrough from ``u`` to ``y`` (so it breaks
        algebraic loops); a later nonzero ``D`` would break that promise.

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values: ``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m).

        Raises
        ------
        ParameterError
            naming ``D``.
        """
        if not self._feedthrough and np.any(np.asarray(p.get("D", 0.0)) != 0):
            raise ParameterError(f"{type(self).__name__} '{self.name}': D was zero at construction, so the block "
                                 "declares no feedthrough from u to y and a nonzero D cannot be set later; "
                                 "construct the block with a nonzero D", block=self.name, parameter="D")

    # ------------------------------------------------------------------ properties
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The default ``(A, B, C, D)`` of the block (its realisation)."""
        prm = self.parameters
        return tuple(prm[k].default.copy() for k in "ABCD")  # type: ignore[return-value]

    def to_control(self) -> Any:
        """The block's default system as a ``control.StateSpace`` (with its ``dt``)."""
        return _ct().ss(*self.matrices(), self.dt)

    # ------------------------------------------------------------------ behaviour
    def derivatives(self, ctx: LocalContext) -> Any:
        p = ctx.p
        if self._m:
            return p["A"] @ ctx.x + p["B"] @ ctx.u["u"]
        return p["A"] @ ctx.x

    def update(self, ctx: LocalContext) -> Any:
        """Discrete time: ``x_{k+1} = A x_k + B u_k`` at hit ``k``."""
        p = ctx.p
        return p["A"] @ ctx.z + p["B"] @ ctx.u["u"] if self._m else p["A"] @ ctx.z

    def calc_y(self, ctx: LocalContext) -> Any:
        return ctx.p["C"] @ ctx.x

    def calc_y_feedthrough(self, ctx: LocalContext) -> Any:
        p = ctx.p
        return p["C"] @ ctx.x + p["D"] @ ctx.u["u"]

    def calc_y_discrete(self, ctx: LocalContext) -> Any:
        return ctx.p["C"] @ ctx.z

    def calc_y_discrete_feedthrough(self, ctx: LocalContext) -> Any:
        p = ctx.p
        return p["C"] @ ctx.z + p["D"] @ ctx.u["u"]

    def calc_y_static(self, ctx: LocalContext) -> Any:
        return ctx.p["D"] @ ctx.u["u"]

    def calc_y_zero(self, ctx: LocalContext) -> Any:
        # no state and D == 0: a zero system; its output is a constant zero vector
        return lift(ctx.xp, np.zeros(self._p))


class TransferFunction(StateSpace):
    """A linear system from a ``control.TransferFunction`` (SISO or MIMO, continuous or discrete).

    The transfer function is realised in state space (:func:`blocks.library.realization.realize`:
    ``control.tf2ss`` for SISO, one realisation per nonzero entry for MIMO) and simulated
    as a :class:`StateSpace`; :meth:`matrices` returns the realisation. Zero initial state
    by default (the step response of the transfer function).

    Parameters
    ----------
    tf : control.TransferFunction
        A proper transfer function (deg num <= deg den in every entry); a discrete one
        (``dt > 0``) gives a periodic-update block with sample time ``dt``.
    x0 : array_like, optional
        Initial state of the realisation, shape ``(n,)``; default zeros.
    offset : float, default 0.0
        Discrete time: the time of the first hit [s], ``0 <= offset < dt``.
    name : str, optional
        Block name.

    Ports: u : input, ``(ninputs,)``; y : output, ``(noutputs,)``; direct feedthrough exactly when the
    realisation's ``D != 0``.
    """

    def __init__(self, tf: Any, x0: Any = None, *, offset: float = 0.0, name: str | None = None) -> None:
        Block.__init__(self, name)
        if not _control_isinstance(tf, "TransferFunction"):
            raise DeclarationError(f"TransferFunction '{self.name}': expected a control.TransferFunction "
                                   f"(e.g. control.tf([1], [1, 2])), got {type(tf).__name__}", block=self.name)
        bad = is_proper(tf)
        if bad:
            i, j = bad[0]
            raise ParameterError(f"TransferFunction '{self.name}': entry (output {i}, input {j}) is improper "
                                 "(numerator degree > denominator degree) and has no state-space realisation",
                                 block=self.name, parameter="tf")
        if tf.dt is True:
            raise ParameterError(f"TransferFunction '{self.name}': the transfer function is discrete with an "
                                 "unspecified sample time (dt=True); build it with a numeric dt [s]",
                                 block=self.name, parameter="dt")
        dt = 0 if tf.dt is None else tf.dt
        StateSpace.__init__(self, _ct().ss(*realize(tf), dt), x0, offset=offset, name=self.name)


class DiscreteStateSpace(StateSpace):
    """A discrete-time state-space block from matrices: :class:`StateSpace` of ``control.ss(A, B, C, D, dt)``.

    ``y_k = C x_k + D u_k``, ``x_{k+1} = A x_k + B u_k`` at ``t_k = k dt``, output held in between.

    Parameters
    ----------
    A, B, C, D : array_like
        ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    dt : float
        Sample period [s], > 0.
    x0 : array_like, optional
        Initial state ``x_0``, shape ``(n,)``; default zeros.
    offset : float, default 0.0
        Time of the first hit [s], ``0 <= offset < dt`` (hits at ``offset + k dt``).
    name : str, optional
        Block name.

    Ports: u : input, ``(m,)``; y : output, ``(p,)``; direct feedthrough exactly when ``D != 0``; Sample time:
    discrete at ``dt``.
    """

    def __init__(self, A: Any, B: Any, C: Any, D: Any, dt: float, x0: Any = None, *, offset: float = 0.0,
                 name: str | None = None) -> None:
        Block.__init__(self, name)
        sys = _discrete_system(self, lambda: _ct().ss(A, B, C, D, dt), dt)
        StateSpace.__init__(self, sys, x0, offset=offset, name=self.name)


class DiscreteTransferFunction(TransferFunction):
    """A discrete-time transfer function ``num(z) / den(z)`` with sample period ``dt`` (SISO).

    The :class:`TransferFunction` of ``control.tf(num, den, dt)``: coefficients in
    descending powers of ``z``, as python-control and Simulink's Discrete Transfer Fcn.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator coefficients (descending powers of ``z``), proper.
    dt : float
        Sample period [s], > 0.
    x0 : array_like, optional
        Initial state of the realisation; default zeros.
    offset : float, default 0.0
        Time of the first hit [s], ``0 <= offset < dt``.
    name : str, optional
        Block name.

    Ports: u : input, ``(1,)``; y : output, ``(1,)``; direct feedthrough exactly when ``deg num == deg den``;
    Sample time: discrete at ``dt``.
    """

    def __init__(self, num: Any, den: Any, dt: float, x0: Any = None, *, offset: float = 0.0,
                 name: str | None = None) -> None:
        Block.__init__(self, name)
        tf = _discrete_system(self, lambda: _ct().tf(num, den, dt), dt)
        TransferFunction.__init__(self, tf, x0, offset=offset, name=self.name)


def _discrete_system(block: Block, make: Any, dt: Any) -> Any:
    kind = type(block).__name__
    try:
        ok = float(dt) > 0 and np.isfinite(float(dt))
    except (TypeError, ValueError):
        ok = False
    if not ok or isinstance(dt, bool):
        raise ParameterError(f"{kind} '{block.name}': dt must be a sample period > 0 [s], got {dt!r}",
                             block=block.name, parameter="dt")
    try:
        return make()
    except (ValueError, TypeError) as e:
        raise ParameterError(f"{kind} '{block.name}': {e}", block=block.name) from None
