"""Typed errors of FMU export (all subclasses of :class:`fmu.FMUError`)."""

from __future__ import annotations

from blocks.errors import OutputFileError

from ..errors import FMUError

__all__ = ["FMUExportError", "InvalidModelError", "NoOutputsError", "CompilerNotFoundError", "CompilationError",
           "FMUWriteError"]


class FMUExportError(FMUError):
    """An FMU could not be exported."""


class InvalidModelError(FMUExportError, ValueError):
    """A :class:`fmu.SymbolicModel` is inconsistent: illegal or duplicate names, sizes
    that do not match its CasADi Functions, free symbols, bad export options."""


class NoOutputsError(InvalidModelError):
    """The model (or diagram) to export has no outputs: its FMU would show nothing to an importer."""


class CompilerNotFoundError(FMUExportError):
    """No C compiler was found (set the ``CC`` environment variable to one)."""


class CompilationError(FMUExportError):
    """The C compiler failed on the generated sources.

    Parameters
    ----------
    message : str
        What failed (the FMU or model, the first compiler error) and how to fix it.
    stderr, command
        As the attributes below.

    Attributes
    ----------
    stderr : str
        What the compiler printed on its standard error.
    command : list of str
        The compiler command line.
    """

    def __init__(self, message: str, *, stderr: str = "", command: list[str] | None = None) -> None:
        super().__init__(message)
        self.stderr = stderr
        self.command = list(command or [])


class FMUWriteError(FMUExportError, OutputFileError):
    """The ``.fmu`` file (or the temporary folder it is built in) cannot be written: a full or read-only disk,
    no permission. No partial file is left at the target.

    Parameters
    ----------
    message : str
        What could not be written, why, and what to do.
    path, errno
        As the attributes below.

    Attributes
    ----------
    path : str
        The file or folder that could not be written.
    errno : int or None
        The operating system's error number.
    """

    def __init__(self, message: str, *, path: str, errno: int | None = None) -> None:
        OutputFileError.__init__(self, message, path=path, errno=errno)
