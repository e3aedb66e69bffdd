"""Typed errors of FMU export (all subclasses of :class:`blocks.errors.FMUError`)."""

from __future__ import annotations

from blocks.errors import FMUError

__all__ = ["FMUExportError", "InvalidModelError", "CompilerNotFoundError", "CompilationError"]


class FMUExportError(FMUError):
    """An FMU could not be exported."""


class InvalidModelError(FMUExportError, ValueError):
    """A :class:`fmu.SymbolicModel` is inconsistent: illegal or duplicate names, sizes
    that do not match its CasADi Functions, free symbols, bad export options."""


class CompilerNotFoundError(FMUExportError):
    """No C compiler was found (set the ``CC`` environment variable to one)."""


class CompilationError(FMUExportError):
    """The C compiler failed on the generated sources.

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
