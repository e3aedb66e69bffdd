"""What a block declares (ports, parameters, caches, updates, events) and the context its functions see."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .errors import DeclarationError

if TYPE_CHECKING:
    from .block import Block

__all__ = ["ALL", "Shape", "as_shape", "InputPort", "OutputPort", "ParameterSpec", "CacheSpec",
           "PeriodicUpdateSpec", "EventSpec", "LocalContext"]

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
class InputPort:
    """A declared input port. ``default`` (or None) is used when left unconnected."""

    block: "Block"
    name: str
    shape: Shape
    default: np.ndarray | None = None

    @property
    def path(self) -> str:
        return f"{self.block.name}.{self.name}"


@dataclass(frozen=True)
class OutputPort:
    """A declared output port; ``feedthrough`` lists the inputs it depends on directly."""

    block: "Block"
    name: str
    shape: Shape
    calc: Callable[["LocalContext"], Any]
    feedthrough: tuple[str, ...]

    @property
    def path(self) -> str:
        return f"{self.block.name}.{self.name}"


@dataclass(frozen=True)
class ParameterSpec:
    """A declared parameter: default value (as a float array), shape and optional check."""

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
    """A discrete update ``z <- update(ctx)`` at ``t = offset + k * period``."""

    period: float
    offset: float
    update: Callable[["LocalContext"], Any]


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
    """

    name: str
    guard: Callable[["LocalContext"], Any]
    direction: int = 0
    reset: Callable[["LocalContext"], Any] | None = None
    terminal: bool = False
    error: str | None = None
    error_type: type | None = None


class LocalContext:
    """The view of the simulator's context that one block function sees."""

    __slots__ = ("t", "x", "z", "u", "p", "xp", "block", "cache")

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

    def __repr__(self) -> str:
        return f"LocalContext(block={self.block!r}, t={self.t!r})"
