"""The :class:`Block` base class: a block *declares*, the simulator *owns*.

A block declares its input and output ports (name, shape), its continuous and
discrete state (shape, initial value), its parameters (name, default, shape,
check), its sample time, its discrete updates and its zero-crossing events,
and for each output port which inputs it depends on directly (feedthrough).
It then implements pure functions of a :class:`LocalContext` ``ctx``:

``ctx.t``
    time [s] (a float, or a CasADi symbol on the symbolic path)
``ctx.x``
    the block's continuous state, shape as declared
``ctx.z``
    the block's discrete state, shape as declared
``ctx.u``
    dict of input values by port name
``ctx.p``
    dict of parameter values by name
``ctx.xp``
    the array namespace (:mod:`blocks.backend`), numpy or CasADi
``ctx.cache``
    values of the block's declared cache entries for this evaluation

Values never live in the block object, so one block object can be simulated
with many contexts (save/restore, sweeps, batches, symbolic evaluation).

Sample times (Simulink's rules)
-------------------------------
Every block has a :class:`SampleTime`, declared with :meth:`Block.declare_sample_time`
or, if not declared, *continuous* for a block with a continuous state, events,
periodic updates or no inputs, and *inherited* otherwise (a ``Gain`` fed by a
zero-order hold is discrete at the hold's rate). Inherited sample times are
resolved on the port graph at ``build()``.

A **discrete** block (period ``T``, offset ``o``) computes its outputs only at its
hits ``t_k = o + k T`` and holds them in between. At an instant, every block with
a hit runs in one sorted (data-flow) order, whatever its rate: an output with
direct feedthrough sees the input of *this* hit. After every output of the
instant, the block's update (:meth:`Block.declare_update`) computes its next
discrete state from its state and the inputs of this hit. So a discrete
controller written as ::

    self.declare_sample_time(0.01)
    self.declare_discrete_state((n,), x0)
    self.declare_output("y", (p,), lambda c: C @ c.z + D @ c.u["u"], feedthrough=("u",))
    self.declare_update(lambda c: A @ c.z + B @ c.u["u"])

applies ``u_k = C x_k + D e_k`` at ``t_k``, the textbook sampled-data loop. An
output without feedthrough (``y = z`` with ``z <- u``) is a one-sample delay on
purpose (:class:`blocks.library.UnitDelay`).

A continuous block may also declare :meth:`Block.declare_periodic_update`
(a hybrid block: a co-simulation FMU, a growing network): its outputs are
computed at every evaluation from its present state, its updates run with
the discrete updates of the instant (after every output), and the integrator
then continues from the updated state.

Example
-------
>>> class Leak(Block):
...     def __init__(self, a=1.0, *, name=None):
...         super().__init__(name)
...         self.declare_input("u")
...         self.declare_state(shape=(), initial=0.0)
...         self.declare_parameter("a", a, check=positive)
...         self.declare_output("y", (), self.calc_y, feedthrough=())
...     def calc_y(self, ctx):
...         return ctx.x
...     def derivatives(self, ctx):
...         return -ctx.p["a"] * ctx.x + ctx.u["u"]

Driven by a unit step from t = 0, ``y(t) = (1 - exp(-a t)) / a``:

>>> from blocks import library as L
>>> b = blocks.DiagramBuilder()
>>> leak = b.add(Leak(a=2.0, name="leak"))
>>> one = b.add(L.Constant(1.0, name="one"))
>>> b.connect("one.y", "leak.u")
>>> res = blocks.simulate(b.build(), 1.0, solver="rk45", rtol=1e-10, atol=1e-12)
>>> print(f"{float(res['leak.y'][-1]):.8f}")
0.43233236
"""

from __future__ import annotations

import functools
import inspect
import itertools
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .checks import Relation, finite, nonnegative, positive, positive_definite, unknown_keyword_error
from .errors import (BlockNotInitializedError, BlocksError, DeclarationError, ParameterError, UnknownNameError,
                     plain, suggest)
from .specs import (ALL, CacheSpec, ShapeInference, EventSpec, StopTimeSpec, InputPort, LocalContext, OutputPort, ParameterSpec,
                    PeriodicUpdateSpec, SampleTime, Shape, as_sample_time, as_shape)

__all__ = [
    "Block",
    "LocalContext",
    "InputPort",
    "OutputPort",
    "ParameterSpec",
    "EventSpec",
    "StopTimeSpec",
    "PeriodicUpdateSpec",
    "CacheSpec",
    "SampleTime",
    "as_sample_time",
    "ALL",
    "positive",
    "nonnegative",
    "positive_definite",
    "finite",
    "as_shape",
]

_counter = itertools.count()


_BASE_ATTRIBUTES = frozenset({"name", "_inputs", "_outputs", "_params", "_x_shape", "_x_initial", "_z_shape",
                              "_z_initial", "_updates", "_events", "_caches", "_stop_time", "_relations"})


def _keyword_checked(init: Callable[..., None]) -> Callable[..., None]:
    """Wrap a block class's ``__init__``: unknown keywords are a typed error, the call is recorded.

    Only the outermost constructor of a block (the one of ``type(block)``; ``super().__init__``
    calls inside it pass through) checks and records. A constructor with ``**kwargs`` of the
    block's own class forwards them somewhere that checks them; an inherited one (a
    :class:`blocks.FeedthroughBlock` subclass without its own ``__init__``) takes only its named
    keywords from the user.
    """
    sig = inspect.signature(init)
    named = frozenset(n for n, prm in sig.parameters.items()
                      if prm.kind in (prm.POSITIONAL_OR_KEYWORD, prm.KEYWORD_ONLY) and n != "self")
    open_keywords = any(prm.kind is prm.VAR_KEYWORD for prm in sig.parameters.values())
    owner = init.__qualname__.rsplit(".", 1)[0]

    @functools.wraps(init)
    def __init__(self: "Block", *args: Any, **kwargs: Any) -> None:
        cls = type(self)
        inner = "_constructor_call" in self.__dict__       # a super().__init__ inside the outer constructor
        if not (open_keywords and (inner or cls.__qualname__ == owner)):
            bad = sorted(k for k in kwargs if k not in named)
            if bad:
                raise unknown_keyword_error(cls.__name__, str(kwargs.get("name") or cls.__name__.lower()), bad, init)
        if inner:
            init(self, *args, **kwargs)
            return
        self.__dict__["_constructor_call"] = (args, kwargs)
        try:
            init(self, *args, **kwargs)
        finally:
            self.__dict__.pop("_constructor_call", None)

    __init__._keyword_checked = True  # type: ignore[attr-defined]
    return __init__


class Block:
    """Base class of every block. Subclasses declare in ``__init__`` and implement pure functions.

    Parameters
    ----------
    name : str, optional
        Name of the block inside its diagram (letters, digits, ``_``). Default:
        the lower-case class name with a unique number.

    Class attributes
    ----------------
    symbolic : bool
        True if every function of the block evaluates on CasADi symbols
        (``ctx.xp`` is :data:`blocks.backend.CASADI`). Numeric-only blocks
        (FMUs, arbitrary Python callables) set False and symbolic paths refuse them.
    """

    symbolic: bool = True

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is not None and not getattr(init, "_keyword_checked", False):
            cls.__init__ = _keyword_checked(init)  # type: ignore[method-assign]

    def __init__(self, name: str | None = None) -> None:
        if name is None:
            name = f"{type(self).__name__.lower()}{next(_counter)}"
        if not isinstance(name, str) or not name or not all(ch.isalnum() or ch == "_" for ch in name):
            raise DeclarationError(
                f"invalid block name {name!r}: use letters, digits and '_' (dots separate hierarchy levels)",
                block=str(name))
        self.name = name
        self._inputs: dict[str, InputPort] = {}
        self._outputs: dict[str, OutputPort] = {}
        self._params: dict[str, ParameterSpec] = {}
        self._x_shape: Shape | None = None
        self._x_initial: Any = None
        self._z_shape: Shape | None = None
        self._z_initial: Any = None
        self._updates: list[PeriodicUpdateSpec] = []
        self._events: list[EventSpec] = []
        self._caches: dict[str, CacheSpec] = {}
        self._sample_time: SampleTime | None = None
        self._hit_update: Callable[[LocalContext], Any] | None = None
        self._stop_time: StopTimeSpec | None = None
        self._relations: list[tuple[str, Relation]] = []
        self._switch_times: Callable[[LocalContext], Any] | None = None

    def __getattr__(self, name: str) -> Any:
        # only reached when normal lookup fails: a subclass that skipped Block.__init__ lacks these
        if name in _BASE_ATTRIBUTES and "_inputs" not in self.__dict__:
            raise BlockNotInitializedError(
                f"{type(self).__name__}.__init__ did not call super().__init__(name) before declaring: call it "
                f"first, e.g. super().__init__(name) as the first line of {type(self).__name__}.__init__",
                block=type(self).__name__)
        raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")

    # ------------------------------------------------------------------ declarations
    def declare_input(self, name: str, shape: int | Sequence[int] = (), default: Any = None) -> InputPort:
        """Declare an input port.

        Parameters
        ----------
        name : str
            Port name (``u`` for single-input blocks).
        shape : int or tuple of int
            Shape of the value, ``()`` for a scalar.
        default : array_like, optional
            Value used when the port is left unconnected. Without a default,
            an unconnected input is a build error.
        """
        self._check_new_port(name)
        shape = as_shape(shape)
        if default is not None:
            default = self._coerce(default, shape, f"default of input '{name}'")
        port = InputPort(self, name, shape, default)
        self._inputs[name] = port
        return port

    def declare_output(self, name: str, shape: int | Sequence[int], calc: Callable[[LocalContext], Any],
                       feedthrough: str | Iterable[str] = ALL, initial: Any = None) -> OutputPort:
        """Declare an output port computed by ``calc(ctx)``.

        Parameters
        ----------
        name : str
            Port name (``y`` for single-output blocks).
        shape : int or tuple of int
            Shape of the value, ``()`` for a scalar.
        calc : callable
            ``calc(ctx) -> value`` of ``shape``.
        feedthrough : "all" or iterable of str
            Inputs this output depends on directly (at the same instant).
            ``()`` for an output computed from state and time only, which
            breaks algebraic loops. Declare it as tightly as you can: loops are
            found on this port graph.
        initial : array_like or callable, optional
            For a discrete block: the held output before its first hit (a
            sample offset > 0), or ``initial(p)`` from the parameters. Default zeros.
        """
        self._check_new_port(name)
        if feedthrough == ALL:
            ft = ALL
        else:
            ft = tuple(feedthrough)
            for f in ft:
                if f not in self._inputs:
                    raise DeclarationError(
                        f"block '{self.name}': output '{name}' declares feedthrough from unknown input '{f}'"
                        + suggest(f, self._inputs), block=self.name, port=name)
        port = OutputPort(self, name, as_shape(shape), calc, ft,  # type: ignore[arg-type]
                          initial if (initial is None or callable(initial))
                          else self._coerce(initial, as_shape(shape), f"initial value of output '{name}'"))
        self._outputs[name] = port
        return port

    def declare_state(self, shape: int | Sequence[int], initial: Any = 0.0) -> None:
        """Declare the block's continuous state.

        Parameters
        ----------
        shape : int or tuple of int
            Shape of ``ctx.x``.
        initial : array_like or callable
            Initial value, or ``initial(p) -> array`` computed from the
            parameter dict (so an initial state can follow a parameter).
        """
        if self._x_shape is not None:
            raise DeclarationError(f"block '{self.name}' declares its continuous state twice", block=self.name)
        if self._sample_time is not None and self._sample_time.kind in ("discrete", "constant"):
            raise DeclarationError(f"block '{self.name}' has sample time {self._sample_time}, so it cannot have "
                                   f"a continuous state", block=self.name)
        self._x_shape = as_shape(shape)
        self._x_initial = initial if callable(initial) else self._coerce(initial, self._x_shape, "initial state")

    def declare_discrete_state(self, shape: int | Sequence[int], initial: Any = 0.0) -> None:
        """Declare the block's discrete state (changed only by updates and event resets).

        Parameters
        ----------
        shape : int or tuple of int
            Shape of ``ctx.z``, ``()`` for a scalar.
        initial : array_like or callable
            Initial value (broadcast to ``shape``), or ``initial(p) -> array`` computed from the
            parameter dict. Default zeros.

        Raises
        ------
        DeclarationError
            on a second declaration or an initial value of another shape.
        """
        if self._z_shape is not None:
            raise DeclarationError(f"block '{self.name}' declares its discrete state twice", block=self.name)
        self._z_shape = as_shape(shape)
        self._z_initial = initial if callable(initial) else self._coerce(initial, self._z_shape, "initial discrete state")

    def declare_parameter(self, name: str, default: Any, shape: int | Sequence[int] | None = None,
                          check: Callable[[np.ndarray], str | None] | Relation | None = None,
                          doc: str = "") -> None:
        """Declare a parameter (a float array; its value lives in the context).

        Parameters
        ----------
        name : str
            Parameter name, the key of ``ctx.p`` and of ``params={"block.name": value}``.
        default : array_like
            Default value; also fixes the shape unless ``shape`` is given.
        shape : int or tuple of int, optional
            Shape of the value (a scalar default is broadcast to it). Default: the shape of
            ``default``.
        check : callable or Relation, optional
            ``check(value) -> None or what the value must be``, e.g. :func:`positive`,
            :func:`~blocks.checks.in_range`; run on the default and on every override, the
            message made from what it returns. Or a relation with parameters declared before
            (:func:`~blocks.checks.ordered`), run on the defaults now and on every complete set
            of values before a run.
        doc : str
            One line saying what the parameter is, with its unit (shown by reports and FMU
            model descriptions).

        Raises
        ------
        DeclarationError
            on a second declaration of ``name`` or a default of the wrong shape.
        ParameterError
            when the default fails ``check`` or is not finite.
        """
        if name in self._params:
            raise DeclarationError(f"block '{self.name}' declares parameter '{name}' twice",
                                   block=self.name, parameter=name)
        value = np.asarray(default, dtype=float)
        shp = value.shape if shape is None else as_shape(shape)
        relation = check if isinstance(check, Relation) else None
        spec = ParameterSpec(name, self._coerce(value, shp, f"parameter '{name}'"), shp,
                             None if relation else check, doc)  # type: ignore[arg-type]
        self._params[name] = spec
        self.validate_parameter(name, spec.default)
        if relation is not None:
            missing = [n for n in relation.names if n not in self._params]
            if missing:
                raise DeclarationError(f"block '{self.name}': the check of parameter '{name}' reads {missing}, "
                                       f"not declared yet; declare it on the last of {list(relation.names)}",
                                       block=self.name, parameter=name)
            self._relations.append((name, relation))
            self.check_relations({n: self._params[n].default for n in relation.names})

    def declare_cache(self, name: str, calc: Callable[[LocalContext], Any],
                      depends_on: Iterable[str] = ()) -> None:
        """Declare ``ctx.cache[name] = calc(ctx)``, computed once per evaluation (Drake's cache entries).

        Use it for work that several outputs and the derivatives share (kinematics,
        a network's activations).

        Parameters
        ----------
        name : str
            Key of the entry in ``ctx.cache``.
        calc : callable
            ``calc(ctx) -> value``, any value (array, tuple, dict) the block's functions read.
        depends_on : iterable of str
            The input ports ``calc`` reads (default none: time, state and parameters only).
            The entry is computed as soon as these inputs are available in the evaluation order.

        Raises
        ------
        DeclarationError
            for an unknown input in ``depends_on`` or a second entry named ``name``.
        """
        deps = tuple(depends_on)
        for d in deps:
            if d not in self._inputs:
                raise DeclarationError(f"block '{self.name}': cache '{name}' depends on unknown input '{d}'"
                                       + suggest(d, self._inputs), block=self.name, port=d)
        if name in self._caches:
            raise DeclarationError(f"block '{self.name}' declares cache '{name}' twice", block=self.name)
        self._caches[name] = CacheSpec(name, calc, deps)

    def declare_sample_time(self, sample_time: SampleTime | float | Sequence[float] | str) -> None:
        """Declare when the block computes its outputs (see :class:`SampleTime`).

        Parameters
        ----------
        sample_time : SampleTime, float, (period, offset) or str
            Simulink's notation: ``0`` continuous, ``T > 0`` discrete with period ``T`` [s],
            ``(T, offset)``, ``inf`` constant, ``-1`` inherited (or the names
            ``"continuous"``, ``"constant"``, ``"inherited"``).

        Raises
        ------
        DeclarationError
            for an invalid value, a second declaration, or a discrete or constant sample time
            on a block with a continuous state.
        """
        if self._sample_time is not None:
            raise DeclarationError(f"block '{self.name}' declares its sample time twice", block=self.name)
        try:
            st = as_sample_time(sample_time)
        except DeclarationError as e:
            raise DeclarationError(f"block '{self.name}': {e}", block=self.name) from None
        if self._x_shape is not None and st.kind in ("discrete", "constant"):
            raise DeclarationError(f"block '{self.name}' has a continuous state, so its sample time must be "
                                   f"continuous, not {st}", block=self.name)
        self._sample_time = st

    def declare_update(self, update: Callable[[LocalContext], Any]) -> None:
        """Declare ``z <- update(ctx)`` at each hit of the block's (discrete) sample time.

        The update runs after every output of the instant, so ``ctx.u`` holds the
        inputs of this hit and ``ctx.z`` the state before it (Simulink's Update
        method). The block's outputs at the next hit see the new state.

        Parameters
        ----------
        update : callable
            ``update(ctx) -> z_next``, the shape of the discrete state.

        Raises
        ------
        DeclarationError
            without a discrete state, or on a block whose sample time is continuous or
            constant (declare ``declare_sample_time(period)`` or leave it inherited).
        """
        if self._z_shape is None:
            raise DeclarationError(f"block '{self.name}': declare_discrete_state before declare_update",
                                   block=self.name)
        if self._hit_update is not None:
            raise DeclarationError(f"block '{self.name}' declares its update twice", block=self.name)
        if self.sample_time.kind in ("continuous", "constant"):
            raise DeclarationError(f"block '{self.name}': declare_update needs a discrete or inherited sample "
                                   f"time (declare_sample_time(period) first), the block's is "
                                   f"{self.sample_time}; a continuous block uses declare_periodic_update",
                                   block=self.name)
        self._hit_update = update

    def declare_periodic_update(self, period: float, update: Callable[[LocalContext], Any],
                                offset: float = 0.0) -> None:
        """Declare ``z <- update(ctx)`` at ``t = offset + k period`` (first at ``offset``, default t = 0).

        For hybrid blocks (continuous outputs, a discrete state changed on a
        schedule of its own: a co-simulation FMU, a growing network). The update
        runs with the other updates of the instant, after every output; the
        block's outputs, computed at every evaluation, then show the new state.
        A discrete block uses :meth:`declare_update` instead.

        Parameters
        ----------
        period : float
            Update period [s], > 0.
        update : callable
            ``update(ctx) -> z_next``.
        offset : float
            Time of the first update [s].
        """
        if not (period > 0 and np.isfinite(period)):
            raise DeclarationError(f"block '{self.name}': update period must be > 0, got {period}",
                                   block=self.name)
        if self._z_shape is None:
            raise DeclarationError(f"block '{self.name}': declare_discrete_state before a periodic update",
                                   block=self.name)
        self._updates.append(PeriodicUpdateSpec(float(period), float(offset), update))

    def declare_event(self, name: str, guard: Callable[[LocalContext], Any], direction: int = 0,
                      reset: Callable[[LocalContext], Any] | None = None, terminal: bool = False,
                      error: str | None = None, error_type: type | None = None) -> None:
        """Declare a zero-crossing event (see :class:`EventSpec`).

        Parameters
        ----------
        name : str
            Event name, as recorded in ``res.events`` (``"block.name"``).
        guard : callable
            ``guard(ctx) -> scalar``; the event fires where it crosses zero, located to the
            simulator's ``event_tol`` [s].
        direction : {0, 1, -1}
            ``+1`` rising crossings only, ``-1`` falling only, ``0`` both.
        reset : callable, optional
            ``reset(ctx) -> (x_new, z_new)`` applied at the event (either may be None: unchanged),
            of the declared state shapes. Without a reset and not terminal, the event is a witness:
            its time is recorded and the trajectory untouched.
        terminal : bool
            Stop the run at the event (``res.status == "terminated"``).
        error : str, optional
            Makes the event terminal and the run's end an error with this text (say what went
            wrong and how to fix it).
        error_type : type, optional
            A :class:`~blocks.errors.BlocksError` subclass raised for it on every path
            (interpreted, fused, batch); default :class:`~blocks.errors.TerminalEventError`.
            Needs ``error``.

        Raises
        ------
        DeclarationError
            for a direction other than -1, 0, +1, an ``error_type`` that is not a
            ``BlocksError`` subclass, or an ``error_type`` without ``error``.
        """
        if direction not in (-1, 0, 1):
            raise DeclarationError(f"block '{self.name}': event '{name}' direction must be -1, 0 or +1",
                                   block=self.name)
        if error_type is not None and not (isinstance(error_type, type) and issubclass(error_type, BlocksError)):
            raise DeclarationError(f"block '{self.name}': event '{name}' error_type must be a subclass of "
                                   f"blocks.errors.BlocksError, got {error_type!r}", block=self.name)
        if error_type is not None and error is None:
            raise DeclarationError(f"block '{self.name}': event '{name}' has an error_type but no error message "
                                   f"(pass error='what went wrong and how to fix it')", block=self.name)
        if error is not None:
            terminal = True
        self._events.append(EventSpec(name, guard, direction, reset, terminal, error, error_type))

    def declare_switch_times(self, next_switch: Callable[[LocalContext], Any]) -> None:
        """Declare the block's known switch times: times, known in advance, where its output jumps or kinks.

        A source whose output changes its piece at times it knows (a step, the edges of a pulse
        train, the breakpoints of data) declares them, and its output reads its piece from
        ``ctx.t_mode``, not ``ctx.t``. Every solver then lands on each switch time without
        searching for it: a fixed-step solver ends a step there (a time within the hit
        tolerance of a grid point is that grid point), an adaptive one ends its segment there
        and restarts; and every stage of a step sees the piece of the step's start.

        Parameters
        ----------
        next_switch : callable
            ``next_switch(ctx) -> float``: the first switch time strictly after ``ctx.t`` [s]
            (``inf`` if there is none); it reads the parameters in ``ctx.p``.
        """
        if not callable(next_switch):
            raise DeclarationError(f"block '{self.name}': declare_switch_times needs a function "
                                   f"next_switch(ctx) -> float, got {next_switch!r}", block=self.name)
        self._switch_times = next_switch

    def declare_stop_time(self, stop_time: Callable[[LocalContext], Any], name: str = "stop") -> None:
        """Declare the time at which the block ends the run (see :class:`StopTimeSpec`).

        For a block that learns in an update that the run must end, at a time it knows then (a
        co-simulation FMU that reports ``terminateSimulation`` at its last successful time): a
        time event, cheaper and exact where a zero-crossing guard ``t - t_stop`` would be located
        by root finding and evaluated at every step.

        Parameters
        ----------
        stop_time : callable
            ``stop_time(ctx) -> float``: the stop time [s] from the block's discrete state and
            parameters, ``math.inf`` while the block does not ask to stop. Read at the start of a
            run and after every instant with discrete updates; a time not after the present one
            ends the run at the present instant.
        name : str, default "stop"
            Name recorded in ``res.events`` and the result's message (``"block.name"``).

        Raises
        ------
        DeclarationError
            if the block declares a stop time twice or has no discrete state to hold it.
        """
        if self._stop_time is not None:
            raise DeclarationError(f"block '{self.name}' declares its stop time twice", block=self.name)
        if self._z_shape is None:
            raise DeclarationError(f"block '{self.name}': declare_discrete_state before declare_stop_time (the "
                                   f"stop time is a function of the discrete state, set by an update)",
                                   block=self.name)
        self._stop_time = StopTimeSpec(str(name), stop_time)

    # ------------------------------------------------------------------ behaviour
    def derivatives(self, ctx: LocalContext) -> Any:
        """Time derivative of the continuous state (same shape as ``ctx.x``)."""
        raise NotImplementedError(f"block '{self.name}' declares a continuous state but no derivatives()")

    def start(self, p: dict[str, np.ndarray], t0: float) -> None:
        """Hook called by the simulator before a run with the run's parameters.

        Numeric-only blocks that wrap an external resource (an FMU instance)
        acquire or reset it here. Pure blocks do nothing.

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values for this run (defaults with the run's overrides),
            each of its declared shape.
        t0 : float
            Start time of the run [s].
        """

    def stop(self) -> None:
        """Hook called by the simulator after a run (also after a failed one)."""

    # ------------------------------------------------------------------ introspection
    @property
    def input_ports(self) -> dict[str, InputPort]:
        return dict(self._inputs)

    @property
    def output_ports(self) -> dict[str, OutputPort]:
        return dict(self._outputs)

    @property
    def parameters(self) -> dict[str, ParameterSpec]:
        return dict(self._params)

    def parameters_at(self, path: str) -> dict[str, ParameterSpec]:
        """The declared parameters of this block placed at ``path`` in the simulated diagram.

        The defaults a context starts from; the same as :attr:`parameters` unless a block's default
        depends on where it is (a noise block's seed: independent default streams).

        Parameters
        ----------
        path : str
            The block's hierarchical path in the flattened diagram (``"plant.noise"``).
        """
        return self.parameters

    @property
    def state_shape(self) -> Shape | None:
        return self._x_shape

    @property
    def discrete_state_shape(self) -> Shape | None:
        return self._z_shape

    @property
    def caches(self) -> dict[str, CacheSpec]:
        return dict(self._caches)

    @property
    def events(self) -> list[EventSpec]:
        return list(self._events)

    @property
    def periodic_updates(self) -> list[PeriodicUpdateSpec]:
        """The updates declared with :meth:`declare_periodic_update`."""
        return list(self._updates)

    @property
    def stop_time(self) -> StopTimeSpec | None:
        """The stop time declared with :meth:`declare_stop_time`, or None."""
        return self._stop_time

    @property
    def switch_times(self) -> Callable[[LocalContext], Any] | None:
        """The next-switch function declared with :meth:`declare_switch_times`, or None."""
        return self._switch_times

    @property
    def hit_update(self) -> Callable[[LocalContext], Any] | None:
        """The update declared with :meth:`declare_update` (run at the block's hits), or None."""
        return self._hit_update

    @property
    def sample_time(self) -> SampleTime:
        """The declared sample time, or the default: continuous for a block with a continuous state,
        events, periodic updates or no inputs; inherited otherwise (before ``build()`` resolves it)."""
        if self._sample_time is not None:
            return self._sample_time
        if self._x_shape is not None or self._events or self._updates or not self._inputs:
            return SampleTime.continuous()
        return SampleTime.inherited()

    def initial_output(self, name: str, p: dict[str, np.ndarray]) -> np.ndarray:
        """Held value of output ``name`` before the block's first hit (discrete blocks).

        Parameters
        ----------
        name : str
            Output port name.
        p : dict of str to ndarray
            The block's parameter values.
        """
        port = self._outputs[name]
        if port.initial is None:
            return np.zeros(port.shape)
        value = port.initial(p) if callable(port.initial) else port.initial
        return self._coerce(value, port.shape, f"initial value of output '{name}'")

    def input_port(self, name: str) -> InputPort:
        """The declared input port ``name``.

        Parameters
        ----------
        name : str
            Input port name.

        Raises
        ------
        UnknownNameError
            when the block has no such input (the message lists the ones it has).
        """
        try:
            return self._inputs[name]
        except KeyError:
            raise UnknownNameError(f"block '{self.name}' has no input port '{name}'" + suggest(name, self._inputs)
                                   + f" (inputs: {sorted(self._inputs) or 'none'})",
                                   block=self.name, port=name) from None

    def output_port(self, name: str) -> OutputPort:
        """The declared output port ``name``.

        Parameters
        ----------
        name : str
            Output port name.

        Raises
        ------
        UnknownNameError
            when the block has no such output (the message lists the ones it has).
        """
        try:
            return self._outputs[name]
        except KeyError:
            raise UnknownNameError(f"block '{self.name}' has no output port '{name}'" + suggest(name, self._outputs)
                                   + f" (outputs: {sorted(self._outputs) or 'none'})",
                                   block=self.name, port=name) from None

    def initial_state(self, p: dict[str, np.ndarray]) -> np.ndarray | None:
        """Initial continuous state for parameter values ``p`` (None without a continuous state).

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values, by name.
        """
        return self._initial(self._x_shape, self._x_initial, p, "initial state")

    def initial_discrete_state(self, p: dict[str, np.ndarray]) -> np.ndarray | None:
        """Initial discrete state for parameter values ``p`` (None without a discrete state).

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values, by name.
        """
        return self._initial(self._z_shape, self._z_initial, p, "initial discrete state")

    def validate_parameter(self, name: str, value: Any) -> np.ndarray:
        """Coerce ``value`` to the declared shape and run the declared check.

        Parameters
        ----------
        name : str
            A declared parameter's name.
        value : array_like
            The proposed value (a scalar is broadcast to the declared shape).

        Returns
        -------
        ndarray
            The value as a float array of the declared shape.

        Raises
        ------
        ParameterError
            naming the block and the parameter.
        """
        if name not in self._params:
            raise ParameterError(f"block '{self.name}' has no parameter '{name}'" + suggest(name, self._params)
                                 + f" (parameters: {sorted(self._params) or 'none'})",
                                 block=self.name, parameter=name)
        spec = self._params[name]
        arr = self._coerce(value, spec.shape, f"parameter '{name}'", error=ParameterError, parameter=name)
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"block '{self.name}': parameter '{name}' must be finite, got {plain(value)}",
                                 block=self.name, parameter=name)
        if spec.check is not None:
            msg = spec.check(arr)
            if msg:
                raise ParameterError(f"block '{self.name}': parameter '{name}' {msg}, got {plain(value)}",
                                     block=self.name, parameter=name)
        return arr

    def check_relations(self, p: dict[str, np.ndarray]) -> None:
        """Run the relations declared with ``declare_parameter(check=ordered(...))`` on the values ``p``.

        Parameters
        ----------
        p : dict of str to ndarray
            Parameter values by name (a relation that reads an absent one is skipped).

        Raises
        ------
        ParameterError
            naming the block and the first parameter the relation reads.
        """
        for _, relation in self._relations:
            msg = relation(p)
            if msg:
                raise ParameterError(f"{type(self).__name__} '{self.name}': {msg}", block=self.name,
                                     parameter=relation.names[0])

    def check_parameters(self, p: dict[str, np.ndarray]) -> None:
        """Cross-parameter checks: the declared relations (:meth:`check_relations`); override, calling
        ``super().check_parameters(p)``, to raise :class:`ParameterError` for what they cannot say.

        Called before a run with the complete set, after each value passed its own check.

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values for the run, by name, each of its declared shape.
        """
        self.check_relations(p)

    def declare_inferred_shape(self, ports: Iterable[str] | None = None, default: Sequence[int] = ()) -> None:
        """Let the block take its shape from what it is wired to, resolved at ``build()`` (:mod:`blocks.shapes`).

        Declare it last, when ``shape`` was not given and no argument fixes it (scalars only).
        At ``build()`` the diagram builder resolves the shape of the group of ``ports`` from the
        wiring, and if it differs from ``default`` puts in the block's place one constructed with
        the same arguments and ``shape=`` that shape (the class's constructor must take ``shape``).

        Parameters
        ----------
        ports : iterable of str, optional
            The input and output ports whose shape is the group shape; default every port.
        default : tuple of int, default ()
            The provisional shape the block was declared with, kept when nothing fixes it.

        Raises
        ------
        DeclarationError
            outside the constructor, or when the constructor takes no ``shape``.
        """
        call = self.__dict__.get("_constructor_call")
        if call is None:
            raise DeclarationError(f"block '{self.name}': declare_inferred_shape is a declaration of the block's "
                                   f"constructor; call it there", block=self.name)
        if "shape" not in inspect.signature(type(self).__init__).parameters:
            raise DeclarationError(f"{type(self).__name__} '{self.name}' infers its shape but its constructor takes "
                                   f"no shape=; add a shape keyword (None: from the wiring) and pass it on",
                                   block=self.name)
        names = set(self._inputs) | set(self._outputs) if ports is None else set(ports)
        group = frozenset([("in", n) for n in names if n in self._inputs]
                          + [("out", n) for n in names if n in self._outputs])
        self._shape_inference = ShapeInference(group, tuple(call[0]), dict(call[1]), tuple(default), tuple(default))

    def __repr__(self) -> str:
        return f"<{type(self).__name__} '{self.name}'>"

    # ------------------------------------------------------------------ helpers
    def _check_new_port(self, name: str) -> None:
        if not isinstance(name, str) or not name.isidentifier():
            raise DeclarationError(f"block '{self.name}': invalid port name {name!r}", block=self.name)
        if name in self._inputs or name in self._outputs:
            raise DeclarationError(f"block '{self.name}' declares port '{name}' twice", block=self.name, port=name)

    def _initial(self, shape, initial, p, what):
        if shape is None:
            return None
        value = initial(p) if callable(initial) else initial
        return self._coerce(value, shape, what)

    def _coerce(self, value, shape, what, error=DeclarationError, parameter=None):
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise error(f"block '{self.name}': {what} must be numeric, got {plain(value)}",
                        block=self.name, parameter=parameter) from None
        if arr.shape != tuple(shape):
            if arr.ndim == 0:
                arr = np.full(shape, float(arr))
            elif arr.size == int(np.prod(shape)) and (arr.ndim <= 1 or len(shape) <= 1):
                arr = arr.reshape(shape)
            else:
                raise error(f"block '{self.name}': {what} must have shape {tuple(shape)}, got {arr.shape}",
                            block=self.name, parameter=parameter)
        return arr
