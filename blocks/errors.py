"""The typed error hierarchy of bfnn-cosim.

Every error raised on purpose by ``blocks``, ``fmu`` or ``bfnn_blocks`` is a
:class:`BlocksError`. It carries the hierarchical path of the block involved
(``robot.wall``), and where relevant the port and parameter names, so that a
program can react to the culprit and a person can read it in the message.
"""

from __future__ import annotations

import difflib
from typing import Any, Iterable, Sequence

__all__ = [
    "BlocksError",
    "Terminated",
    "DeclarationError",
    "ParameterError",
    "UnknownNameError",
    "WiringError",
    "UnconnectedInputError",
    "DoubleWiringError",
    "ShapeMismatchError",
    "DuplicateNameError",
    "BuilderUsedError",
    "AlgebraicLoopError",
    "SymbolicUnsupportedError",
    "SimulationError",
    "NonFiniteError",
    "BlockRuntimeError",
    "TerminalEventError",
    "SolverConfigError",
    "OutputFileError",
    "ResultFileError",
    "LinearizationError",
    "OperatingPointError",
    "NotAnEquilibriumError",
    "suggest",
    "terminal_event_error",
    "plain",
    "UnknownKeywordError",
    "ArgumentTypeError",
    "BlockNotInitializedError",
    "ZenoError",
    "RunLimitError",
    "SolverFailureError",
    "SimulationInterrupted",
    "StiffnessWarning",
    "NotEquilibriumWarning",
]


def suggest(name: str, candidates: Iterable[str]) -> str:
    """Return a ``" Did you mean 'x'?"`` hint for a mistyped name, or ``""``."""
    matches = difflib.get_close_matches(name, list(candidates), n=3, cutoff=0.5)
    if not matches:
        return ""
    if len(matches) == 1:
        return f" Did you mean '{matches[0]}'?"
    return " Did you mean one of " + ", ".join(f"'{m}'" for m in matches) + "?"


def plain(value: Any) -> str:
    """A value as a person writes it in a message: ``-5.0``, ``[1.0, 2.0]``, never ``array(-5.)``.

    Parameters
    ----------
    value : any
        A number, array or any other object (non-numeric values keep their ``repr``).

    Examples
    --------
    >>> import numpy as np
    >>> plain(np.array(-5.0)), plain(np.float64(2.5)), plain(np.array([1, 2]))
    ('-5.0', '2.5', '[1, 2]')
    """
    import numpy as np
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - an object numpy cannot take is shown as itself
        return repr(value)
    if arr.dtype.kind not in "biuf":
        return repr(value)
    if arr.ndim == 0:
        return repr(arr.item())
    if arr.size > 12:
        return np.array2string(arr, separator=", ", threshold=12, edgeitems=3).replace("\n", "")
    return repr(arr.tolist())


class BlocksError(Exception):
    """Base class of every error the library raises on purpose.

    Attributes
    ----------
    block : str or None
        Hierarchical path of the block involved, e.g. ``"robot.wall"``.
    port : str or None
        Port name involved, if any.
    parameter : str or None
        Parameter name involved, if any.
    """

    def __init__(self, message: str, *, block: str | None = None, port: str | None = None,
                 parameter: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.block = block
        self.port = port
        self.parameter = parameter


class DeclarationError(BlocksError):
    """A block declared something inconsistent (duplicate port, bad shape, ...)."""


class ParameterError(BlocksError, ValueError):
    """A parameter value is invalid (wrong shape, out of range, not finite, unknown name)."""


class UnknownNameError(BlocksError, KeyError):
    """A block, port, parameter or signal name does not exist."""

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.message


class WiringError(BlocksError):
    """Base class of diagram wiring errors found by ``DiagramBuilder.build()``."""


class UnconnectedInputError(WiringError):
    """An input port has no source and no declared default."""


class DoubleWiringError(WiringError):
    """An input port is driven by more than one source."""


class ShapeMismatchError(WiringError):
    """A connection joins ports of different shapes."""


class DuplicateNameError(WiringError):
    """Two blocks in one diagram share a name."""


class BuilderUsedError(WiringError):
    """A :class:`~blocks.DiagramBuilder` was used after ``build()``, or a block was added to a second diagram."""


class AlgebraicLoopError(WiringError):
    """A cycle of direct-feedthrough connections was found on the port graph.

    Attributes
    ----------
    loop : list of str
        The port chain, starting and ending at the same port.
    """

    def __init__(self, message: str, *, loop: Sequence[str], block: str | None = None) -> None:
        super().__init__(message, block=block)
        self.loop = list(loop)


class SymbolicUnsupportedError(BlocksError):
    """A symbolic path (fusion, linearization, export) met a numeric-only block."""


class SolverConfigError(BlocksError, ValueError):
    """Invalid solver name or option."""


class SimulationError(BlocksError):
    """A simulation stopped early.

    Attributes
    ----------
    time : float or None
        Simulation time at which the run stopped [s].
    result : blocks.Result or None
        What was computed up to that time (signals, events, context).
    """

    def __init__(self, message: str, *, time: float | None = None, result: Any = None,
                 block: str | None = None, port: str | None = None,
                 parameter: str | None = None) -> None:
        super().__init__(message, block=block, port=port, parameter=parameter)
        self.time = time
        self.result = result


class NonFiniteError(SimulationError):
    """A state, derivative or output became NaN or infinite."""


class BlockRuntimeError(SimulationError):
    """A block function raised while the simulation was running."""


class TerminalEventError(SimulationError):
    """A terminal event declared as an error fired (e.g. a barrier constraint reached)."""


def terminal_event_error(spec: Any, message: str, *, time: float, result: Any, block: str) -> BlocksError:
    """The error a terminal event with ``spec.error`` stands for, as every simulation path raises it.

    ``spec.error_type`` (default :class:`TerminalEventError`) is constructed with ``message`` and
    ``block``; ``time`` [s] and ``result`` (the run so far) are attached as on any :class:`SimulationError`.
    """
    cls = getattr(spec, "error_type", None) or TerminalEventError
    if issubclass(cls, SimulationError):
        return cls(message, time=time, result=result, block=block)
    err = cls(message, block=block)
    err.time = time  # type: ignore[attr-defined]
    err.result = result  # type: ignore[attr-defined]
    return err


class OutputFileError(BlocksError, OSError):
    """A result file or folder cannot be written (a folder where a file is asked, a read-only or full disk).

    Attributes
    ----------
    path : str
        The file or folder that could not be written.
    errno : int or None
        The operating system's error number, when there is one.
    """

    def __init__(self, message: str, *, path: str, errno: int | None = None) -> None:
        BlocksError.__init__(self, message)
        self.path = self.filename = path
        self.errno = errno

    def __str__(self) -> str:
        return self.message


class UnknownKeywordError(BlocksError, TypeError):
    """A function got a keyword argument it does not take (a ``TypeError`` too, as Python's own).

    Attributes
    ----------
    keyword : str
        The keyword as given.
    """

    def __init__(self, message: str, *, keyword: str) -> None:
        super().__init__(message, parameter=keyword)
        self.keyword = keyword


class ArgumentTypeError(BlocksError, TypeError):
    """An argument is of the wrong kind (e.g. a ``DiagramBuilder`` where a built ``Diagram`` belongs)."""


class BlockNotInitializedError(DeclarationError, AttributeError):
    """A ``Block`` subclass used its declarations without calling ``super().__init__()`` first."""


class ZenoError(SimulationError):
    """Events accumulate (Zeno behaviour) or a crossing could not be resolved within one step."""


class RunLimitError(SimulationError):
    """A run reached ``max_steps`` or ``max_wall_time`` before ``t_final``.

    Attributes
    ----------
    limit : str
        ``"max_steps"`` or ``"max_wall_time"``.
    eigenvalue : complex or None
        The Jacobian eigenvalue of largest modulus where the run stopped [1/s]; its
        block is ``block``.
    """

    def __init__(self, message: str, *, limit: str, eigenvalue: complex | None = None, **kwargs: Any) -> None:
        super().__init__(message, parameter=limit, **kwargs)
        self.limit = limit
        self.eigenvalue = eigenvalue


class SolverFailureError(SimulationError):
    """An adaptive solver gave up (its step size collapsed).

    Attributes
    ----------
    eigenvalue : complex or None
        The Jacobian eigenvalue of largest modulus where it gave up [1/s]; its block is ``block``.
    """

    def __init__(self, message: str, *, eigenvalue: complex | None = None, **kwargs: Any) -> None:
        super().__init__(message, **kwargs)
        self.eigenvalue = eigenvalue


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) stopped a run; ``result`` holds what was computed until then.

    It derives from :class:`KeyboardInterrupt`, not :class:`BlocksError`, on purpose: code that
    catches ``Exception`` (a sweep that records failed runs as rows, say) must still stop.

    Attributes
    ----------
    message : str
        What was interrupted and when.
    time : float
        Simulation time reached [s].
    result : blocks.Result
        The run so far (``status == "interrupted"``).
    """

    def __init__(self, message: str, *, time: float, result: Any) -> None:
        super().__init__(message)
        self.message = message
        self.time = time
        self.result = result
        self.block = None

    def __str__(self) -> str:
        return self.message


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, SLURM, ``docker stop``, Kubernetes) stopped a sweep, which kept its rows as on Ctrl-C.

    A :class:`KeyboardInterrupt`, so that everything that cleans up after Ctrl-C does so here too.
    """


class ResultFileError(BlocksError, ValueError):
    """A file read as a saved result is not one (not an ``.npz`` of :meth:`blocks.Result.to_npz`).

    Attributes
    ----------
    path : str
        The file that was read.
    """

    def __init__(self, message: str, *, path: str) -> None:
        super().__init__(message)
        self.path = path


class StiffnessWarning(UserWarning):
    """An explicit solver is taking steps far below the run's scale because a block is stiff."""


class NotEquilibriumWarning(UserWarning):
    """:func:`blocks.linearize` was asked for a point whose state derivatives are not zero.

    The result is then the tangent of a moving trajectory, not a model about a rest point; the
    residual is on the returned system as ``sys.derivative_residual``.
    """


class LinearizationError(BlocksError):
    """A diagram cannot be linearized as asked (e.g. a sampled-data loop without a sample period)."""


class OperatingPointError(BlocksError):
    """No operating point satisfies the constraints of :func:`blocks.trim`.

    Attributes
    ----------
    residual : ndarray
        The constraint residuals at the best point found (derivatives, then fixed outputs).
    names : list of str
        What each residual is (``"der(tank)"``, ``"tank.y"``).
    point : blocks.OperatingPoint or None
        The best point found (not an operating point).
    """

    def __init__(self, message: str, *, residual: Any = None, names: Sequence[str] = (), point: Any = None,
                 block: str | None = None) -> None:
        super().__init__(message, block=block)
        self.residual = residual
        self.names = list(names)
        self.point = point


class NotAnEquilibriumError(OperatingPointError):
    """The point a stability question is asked about is not an equilibrium of the diagram.

    Attributes
    ----------
    residual : ndarray
        ``dx/dt`` at the point, one entry per continuous state.
    names : list of str
        The state of each entry (``"plant.x[1]"``).
    point : Context
        The context that was given.
    """
