"""Typed errors of FMU import (all subclasses of :class:`fmu.FMUError`).

Each message names the FMU file and says how to fix the problem.
"""

from __future__ import annotations

from typing import Sequence

from blocks.errors import UnknownNameError

from ..errors import FMUError

__all__ = ["FMUImportError", "NotAnFMUError", "MissingModelDescriptionError", "InvalidModelDescriptionError",
           "UnsupportedFMIVersionError", "NoBinaryError", "UnsupportedFMUError", "UnknownVariableError",
           "FMUCallError", "FMUTerminatedError", "FMUStateError", "FMUThreadError"]


class FMUImportError(FMUError):
    """Base class of the importer's errors.

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    block : str, optional
        Path of the :class:`fmu.FMUBlock` involved, if the error arose in one.
    port : str, optional
        The block port involved, if any.
    parameter : str, optional
        The block parameter (FMU variable) involved, if any.

    Attributes
    ----------
    path : str or None
        The FMU file involved.
    """

    def __init__(self, message: str, *, path: str | None = None, block: str | None = None,
                 port: str | None = None, parameter: str | None = None) -> None:
        super().__init__(message, block=block, port=port, parameter=parameter)
        self.path = path


class NotAnFMUError(FMUImportError, ValueError):
    """The file does not exist or is not a zip archive."""


class MissingModelDescriptionError(FMUImportError, ValueError):
    """The archive has no ``modelDescription.xml`` at its root."""


class InvalidModelDescriptionError(FMUImportError, ValueError):
    """``modelDescription.xml`` is not well-formed XML or violates the FMI schema.

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    problems : sequence of str
        The parser's or schema validator's messages.

    Attributes
    ----------
    problems : list of str
        The parser's or schema validator's messages.
    """

    def __init__(self, message: str, *, path: str | None = None, problems: Sequence[str] = ()) -> None:
        super().__init__(message, path=path)
        self.problems = list(problems)


class UnsupportedFMIVersionError(FMUImportError, ValueError):
    """The FMU is of an FMI version other than 2.0 or 3.0 (e.g. FMI 1.0).

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    version : str, optional
        The ``fmiVersion`` attribute found.

    Attributes
    ----------
    version : str or None
        The ``fmiVersion`` attribute found.
    """

    def __init__(self, message: str, *, path: str | None = None, version: str | None = None) -> None:
        super().__init__(message, path=path)
        self.version = version


class NoBinaryError(FMUImportError):
    """The FMU contains no shared library for this platform.

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    platform, platforms, has_sources
        As the attributes below.

    Attributes
    ----------
    platform : str
        The ``binaries/`` folder this machine needs (``linux64``, ``x86_64-linux``).
    platforms : list of str
        The ``binaries/`` folders the FMU has.
    has_sources : bool
        Whether the FMU includes C sources (then ``fmpy compile`` can add the binary).
    """

    def __init__(self, message: str, *, path: str | None = None, platform: str = "",
                 platforms: Sequence[str] = (), has_sources: bool = False) -> None:
        super().__init__(message, path=path)
        self.platform = platform
        self.platforms = list(platforms)
        self.has_sources = has_sources


class UnsupportedFMUError(FMUImportError):
    """The FMU lacks what was asked of it (an interface type, a capability such as FMU state)."""


class UnknownVariableError(FMUImportError, UnknownNameError):
    """A variable name given to :class:`fmu.FMUBlock` does not exist in the FMU (or has the wrong kind).

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    name : str
        The name that was given.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    block : str, optional
        Path of the :class:`fmu.FMUBlock` involved, if the error arose in one.

    Attributes
    ----------
    name : str
        The name that was given.
    """

    def __init__(self, message: str, *, name: str, path: str | None = None, block: str | None = None) -> None:
        super().__init__(message, path=path, block=block)
        self.name = name


class FMUCallError(FMUImportError):
    """An FMI function of the FMU returned an error status (or failed to instantiate).

    Parameters
    ----------
    message : str
        What went wrong and how to fix it, naming the FMU file.
    function, status, log, time
        As the attributes below.
    path : str, optional
        The FMU file (or unpacked folder) involved.
    block : str, optional
        Path of the :class:`fmu.FMUBlock` involved, if the error arose in one.

    Attributes
    ----------
    function : str
        The FMI function, e.g. ``"fmi2ExitInitializationMode"``.
    status : int
        The status returned (2 discard, 3 error, 4 fatal), -1 when the call returned no instance.
    log : list of str
        The FMU's log messages collected by the importer's logger callback.
    time : float or None
        Simulation time of the call [s], if known.
    """

    def __init__(self, message: str, *, function: str, status: int, log: Sequence[str] = (),
                 path: str | None = None, block: str | None = None, time: float | None = None) -> None:
        super().__init__(message, path=path, block=block)
        self.function = function
        self.status = status
        self.log = list(log)
        self.time = time


class FMUTerminatedError(FMUImportError):
    """The FMU asked to terminate the simulation (``terminateSimulation`` in an event or step)."""


class FMUStateError(FMUImportError, ValueError):
    """A saved FMU state cannot be restored into this block (wrong FMU, kind or corrupt bytes)."""


class FMUThreadError(FMUImportError):
    """A second thread tried to run (or create a context of) an FMU block whose instance a run in another
    thread holds: FMU instances are not thread-safe; give each thread its own block."""
