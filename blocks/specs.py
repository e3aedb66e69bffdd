"""What a block declares (ports, parameters, caches, updates, events) and the context its functions see."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from .errors import DeclarationError

__all__ = ["ALL", "ShapeInference", "Shape", "as_shape", "InputPort", "OutputPort", "ParameterSpec", "CacheSpec",
           "PeriodicUpdateSpec", "EventSpec", "StopTimeSpec", "LocalContext", "SampleTime", "as_sample_time"]

ALL = "all"
"""Feedthrough marker: the output depends directly on every input."""

Shape = tuple[int, ...]


def as_shape(shape: int | Sequence[int] | None) -> Shape:
    """Normalise ``3``, ``(3,)``, ``[2, 2]`` or ``()`` to a tuple of ints."""
    if shape is None:
        return ()
    if isinstance(shape, (int, np.integer)):
        return (int(shape),)
    out = tuple(int(s) for s in shape)
    if any(s < 0 for s in out):
        raise DeclarationError(f"negative dimension in shape {out}")
    return out


@dataclass(frozen=True)
class SampleTime:
    """When a block computes its outputs (Simulink's sample time).

    ``kind`` is one of:

    ``"continuous"``
        outputs computed at every evaluation (Simulink ``0``);
    ``"discrete"``
        outputs computed only at the hits ``t_k = offset + k * period`` and held in between
        (Simulink ``[period, offset]``);
    ``"constant"``
        outputs that never change during a run (Simulink ``inf``);
    ``"inherited"``
        the rate of what drives the block's inputs, resolved when the diagram is built
        (Simulink ``-1``).

    Build one with :meth:`continuous`, :meth:`discrete`, :meth:`constant`, :meth:`inherited`,
    or from a Simulink-style value with :func:`as_sample_time`.

    Attributes
    ----------
    kind : str
    period : float
        Sample period [s] (discrete only; 0 otherwise).
    offset : float
        Time of the first hit [s] (discrete only), ``0 <= offset < period``.
    """

    kind: str
    period: float = 0.0
    offset: float = 0.0

    @classmethod
    def continuous(cls) -> "SampleTime":
        """Outputs computed at every evaluation."""
        return cls("continuous")

    @classmethod
    def constant(cls) -> "SampleTime":
        """Outputs that do not change during a run."""
        return cls("constant")

    @classmethod
    def inherited(cls) -> "SampleTime":
        """The rate of the block's inputs, resolved at ``build()``."""
        return cls("inherited")

    @classmethod
    def discrete(cls, period: float, offset: float = 0.0) -> "SampleTime":
        """Hits at ``offset + k * period``.

        Parameters
        ----------
        period : float
            Sample period [s], > 0 and finite.
        offset : float
            Time of the first hit [s], ``0 <= offset < period``.
        """
        try:
            period, offset = float(period), float(offset)
        except (TypeError, ValueError):
            raise DeclarationError(f"sample period and offset must be numbers of seconds, got {period!r}, "
                                   f"{offset!r}") from None
        if not (period > 0 and np.isfinite(period)):
            raise DeclarationError(f"sample period must be > 0 and finite [s], got {period!r}")
        if not (0 <= offset < period):
            raise DeclarationError(f"sample offset must satisfy 0 <= offset < period ({period} s), got {offset!r}")
        return cls("discrete", period, offset)

    @property
    def is_discrete(self) -> bool:
        """True for a discrete sample time."""
        return self.kind == "discrete"

    def __str__(self) -> str:
        if self.kind == "discrete":
            return f"discrete [{self.period:g} s" + (f", offset {self.offset:g} s]" if self.offset else "]")
        return self.kind


def as_sample_time(value: "SampleTime | float | Sequence[float] | str") -> SampleTime:
    """A :class:`SampleTime` from Simulink's notation.

    Parameters
    ----------
    value : SampleTime, float, (period, offset) or str
        ``0`` continuous, ``period > 0`` discrete, ``(period, offset)`` discrete with an
        offset, ``inf`` constant, ``-1`` inherited; or one of the kind names
        ``"continuous"``, ``"constant"``, ``"inherited"``.

    Raises
    ------
    DeclarationError
        for anything else.
    """
    if isinstance(value, SampleTime):
        return value
    if isinstance(value, str):
        if value in ("continuous", "constant", "inherited"):
            return SampleTime(value)
        raise DeclarationError(f"unknown sample time {value!r}: use 'continuous', 'constant', 'inherited', "
                               f"a period [s] or (period, offset)")
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise DeclarationError(f"a sample time (period, offset) has two entries, got {value!r}")
        if float(value[0]) == -1:
            return SampleTime.inherited()
        return SampleTime.discrete(value[0], value[1])
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DeclarationError(f"sample time must be a number of seconds, (period, offset) or a kind name, "
                               f"got {value!r}") from None
    if v == 0:
        return SampleTime.continuous()
    if v == -1:
        return SampleTime.inherited()
    if v == float("inf"):
        return SampleTime.constant()
    return SampleTime.discrete(v)


@dataclass(frozen=True)
class InputPort:
    """A declared input port (made by :meth:`Block.declare_input`).

    Attributes
    ----------
    block : Block
        The block that declares it.
    name : str
        Port name (``u`` for single-input blocks).
    shape : tuple of int
        Shape of the value, ``()`` for a scalar.
    default : ndarray or None
        Value used when the port is left unconnected (of ``shape``); None: the port must be
        connected.
    """

    block: Any  # the Block that declared it (block.py imports this module, not the reverse)
    name: str
    shape: Shape
    default: np.ndarray | None = None

    @property
    def path(self) -> str:
        return f"{self.block.name}.{self.name}"


@dataclass(frozen=True)
class OutputPort:
    """A declared output port (made by :meth:`Block.declare_output`).

    Attributes
    ----------
    block : Block
        The block that declares it.
    name : str
        Port name (``y`` for single-output blocks).
    shape : tuple of int
        Shape of the value, ``()`` for a scalar.
    calc : callable
        ``calc(ctx) -> value`` of ``shape``.
    feedthrough : tuple of str or "all"
        The inputs it depends on directly (at the same instant); ``()`` for an output of state
        and time only.
    initial : ndarray, callable or None
        The held value of a discrete block's output before its first hit, or ``initial(p)``
        from the parameters; None: zeros.
    """

    block: Any  # the Block that declared it (block.py imports this module, not the reverse)
    name: str
    shape: Shape
    calc: Callable[["LocalContext"], Any]
    feedthrough: tuple[str, ...]
    initial: Any = None

    @property
    def path(self) -> str:
        return f"{self.block.name}.{self.name}"


@dataclass(frozen=True)
class ParameterSpec:
    """A declared parameter (made by :meth:`Block.declare_parameter`).

    Attributes
    ----------
    name : str
        Parameter name, the key of ``ctx.p``.
    default : ndarray
        Default value as a float array of ``shape``.
    shape : tuple of int
        Shape of every value of the parameter.
    check : callable or None
        ``check(value) -> None or message`` run on the default and every override.
    doc : str
        What the parameter is, with its unit.
    """

    name: str
    default: np.ndarray
    shape: Shape
    check: Callable[[np.ndarray], str | None] | None = None
    doc: str = ""


@dataclass(frozen=True)
class CacheSpec:
    """A value computed once per evaluation and shared by a block's outputs and derivatives.

    ``depends_on`` lists the inputs ``calc`` reads (default none: time, state and
    parameters only). The engine computes the entry just before the block's first
    function in the evaluation order at which those inputs are available.
    """

    name: str
    calc: Callable[["LocalContext"], Any]
    depends_on: tuple[str, ...] = ()


@dataclass(frozen=True)
class PeriodicUpdateSpec:
    """A discrete update ``z <- update(ctx)`` at ``t = offset + k * period``.

    Attributes
    ----------
    period : float
        Update period [s], > 0.
    offset : float
        Time of the first update [s].
    update : callable
        ``update(ctx) -> z_next`` of the discrete state's shape.
    """

    period: float
    offset: float
    update: Callable[["LocalContext"], Any]


@dataclass(frozen=True)
class StopTimeSpec:
    """The time at which a block ends the run (Simulink's Stop Simulation, FMI's ``terminateSimulation``).

    ``stop_time(ctx)`` returns that time [s] (``math.inf``: not now) from the block's discrete state
    and parameters. It is read at the start of a run and after every instant with discrete updates,
    so a block sets it from an update: the run goes on to that time, evaluates the outputs of that
    instant (the block gets a last hit there if it is discrete, without its update), records the
    sample and ends with status ``"terminated"`` and the event ``"block.name"``.

    Attributes
    ----------
    name : str
        Name recorded in ``res.events`` and the result's message (``"block.name"``).
    stop_time : callable
        ``stop_time(ctx) -> float`` [s].
    """

    name: str
    stop_time: Callable[["LocalContext"], Any]
    # what the drivers read of a terminal event (class attributes, not fields): a stop is one, never an error
    error = None
    terminal = True
    reset = None


@dataclass(frozen=True)
class EventSpec:
    """A zero-crossing event of a block.

    ``guard(ctx)`` is a scalar; the event fires when it crosses zero in
    ``direction`` (+1 rising, -1 falling, 0 both). ``reset(ctx)`` returns
    ``(x_new, z_new)`` (either may be None: unchanged). ``terminal`` stops the
    run; with ``error`` set, stopping raises :class:`~blocks.errors.TerminalEventError`
    with that text, or ``error_type`` (a :class:`~blocks.errors.BlocksError` subclass) when the
    event stands for a failure with a type of its own: every path (interpreted, fused, batch)
    then raises that type for it.

    Attributes
    ----------
    name : str
        Event name (recorded as ``"block.name"``).
    guard : callable
        ``guard(ctx) -> scalar`` whose zero crossings are the event.
    direction : int
        ``+1`` rising, ``-1`` falling, ``0`` both.
    reset : callable or None
        ``reset(ctx) -> (x_new, z_new)``; None: no reset (a witness unless terminal).
    terminal : bool
        The run stops at the event.
    error : str or None
        With a text, stopping at the event is an error with that message.
    error_type : type or None
        The :class:`~blocks.errors.BlocksError` subclass raised for ``error`` (default
        :class:`~blocks.errors.TerminalEventError`).
    """

    name: str
    guard: Callable[["LocalContext"], Any]
    direction: int = 0
    reset: Callable[["LocalContext"], Any] | None = None
    terminal: bool = False
    error: str | None = None
    error_type: type | None = None


class LocalContext:
    """The view of the simulator's context that one block function sees.

    Built by the engines, one per block and evaluation; a block author reads it, and builds
    one only to call a block function by hand (a test, a notebook).

    Parameters
    ----------
    block : str
        Name of the block the view belongs to (used in error messages).
    xp : module-like
        The array namespace, :data:`blocks.backend.NUMPY` or :data:`blocks.backend.CASADI`.
    t : float or casadi.SX
        Time [s].
    x : ndarray or casadi.SX, optional
        The block's continuous state, of its declared shape (None without one).
    z : ndarray or casadi.SX, optional
        The block's discrete state, of its declared shape (None without one).
    u : dict of str to array, optional
        Input values by port name, each of the port's shape.
    p : dict of str to array, optional
        Parameter values by name, each of its declared shape.

    Attributes
    ----------
    t_mode : float or casadi.SX
        The time that decides a time-switched block's mode (which piece of its function is
        active): the start of the solver step being taken, so that every stage of a step sees
        the piece of the step's start, or the switch time itself when the step starts on a known
        switch (see :meth:`Block.declare_switch_times`). Equal to ``t`` outside a step (a
        recorded sample, a symbolic evaluation that has no step).
    """

    __slots__ = ("t", "x", "z", "u", "p", "xp", "block", "cache", "tm")

    def __init__(self, block: str, xp: Any, t: Any = 0.0, x: Any = None, z: Any = None,
                 u: dict | None = None, p: dict | None = None) -> None:
        self.block = block
        self.xp = xp
        self.t = t
        self.x = x
        self.z = z
        self.u = {} if u is None else u
        self.p = {} if p is None else p
        self.cache: dict[str, Any] = {}
        self.tm: Any = None  # the mode time a driver set for the step under way (None: ``t``)

    @property
    def t_mode(self) -> Any:
        """The time that decides a time-switched block's mode [s] (``t`` unless a step is under way)."""
        return self.t if self.tm is None else self.tm

    def __repr__(self) -> str:
        return f"LocalContext(block={self.block!r}, t={self.t!r})"


@dataclass
class ShapeInference:
    """How a block takes its shape from its wiring (see :meth:`blocks.Block.declare_inferred_shape`).

    Parameters
    ----------
    ports : frozenset of (str, str)
        The ``("in" | "out", port name)`` pairs that share the group shape.
    args, kwargs : tuple, dict
        The block's constructor call.
    default : tuple of int
        The provisional shape.
    current : tuple of int
        The shape the block has now.
    """

    ports: frozenset[tuple[str, str]]        # ("in" | "out", port name) sharing the group shape
    args: tuple[Any, ...]                    # the constructor call (positional and keyword arguments),
    kwargs: dict[str, Any]                   # not a closure: diagrams pickle
    default: Shape
    current: Shape

    def rebuild(self, block: Any, shape: Shape) -> Any:
        """A new block of ``type(block)`` and ``block``'s name, constructed with the recorded arguments and ``shape``."""
        cls = type(block)
        bound = inspect.signature(cls.__init__).bind(None, *self.args, **self.kwargs)
        bound.arguments["shape"] = shape
        bound.arguments["name"] = block.name
        fresh = cls(*bound.args[1:], **bound.kwargs)
        fresh._shape_inference = replace(self, current=shape)  # type: ignore[attr-defined]
        return fresh

    # a set pickles in hash order, which varies between processes: the compiled loop's disk-cache key
    # (a hash of the pickled diagram) must not
    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "ports": tuple(sorted(self.ports))}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, ports=frozenset(state["ports"]))
