"""One FMU instance on FMPy's low-level classes, with a log collector and typed call errors.

:class:`FMUInstance` creates the FMPy object (``FMU2Slave``, ``FMU2Model``, ``FMU3Slave`` or
``FMU3Model``) once, installs a logger callback that keeps the FMU's last messages, and turns
every failing FMI call (FMPy's ``FMICallException``) into :class:`~fmu.importer.errors.FMUCallError`
carrying the function, the status and those messages. Between runs the instance is reused with
``reset()``; only if the FMU refuses to reset is it freed and instantiated again.
"""

from __future__ import annotations

import collections
import itertools
import os
import weakref
from typing import Any

from .archive import FMUArchive
from .errors import FMUCallError

__all__ = ["FMUInstance", "STATUS_LABELS"]

STATUS_LABELS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending", -1: "no instance"}

# FMPy's logger proxy (which formats the variadic message in C) keeps ONE logger in a global of its library:
# every registration replaces it, and FMPy's own default callbacks go through it too. A logger per instance
# would leave that global pointing at a freed callback once its block is gone (a segfault at the next FMU's
# message). So one logger for the process, registered every time, routes each message by the callbacks'
# componentEnvironment (a key per instance) and passes the others to FMPy's printer.
_INSTANCES: "weakref.WeakValueDictionary[int, FMUInstance]" = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)
_SHARED: list[Any] = []  # the process's one ctypes logger, alive as long as the process


def _shared_logger() -> Any:
    if not _SHARED:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE, printLogMessage

        def dispatch(env: Any, instance_name: Any, status: int, category: Any, message: Any) -> None:
            inst = _INSTANCES.get(int(env or 0))
            if inst is not None:
                inst._append(status, category, message)
            else:
                printLogMessage(env, instance_name, status, category, message)
        _SHARED.append(fmi2CallbackLoggerTYPE(dispatch))
    return _SHARED[0]


class FMUInstance:
    """An FMU instance of interface ``kind`` (``"cs"`` or ``"me"``) of ``archive``.

    Parameters
    ----------
    archive : FMUArchive
    kind : {"cs", "me"}
    block : str
        Name of the owning block (used in messages and as the instance name).
    logging_on : bool
        Passed as ``loggingOn`` to the FMU (debug logging; errors are logged either way by most FMUs).

    Attributes
    ----------
    fmu : FMPy FMU object or None
        The low-level object; ``None`` before :meth:`fresh` and after :meth:`free`.
    log : collections.deque of str
        The FMU's last 200 log messages, as ``"[Error] category: text"``.
    """

    def __init__(self, archive: FMUArchive, kind: str, block: str, logging_on: bool = False) -> None:
        self.archive = archive
        self.kind = kind
        self.block = block
        self.logging_on = logging_on
        self.log: collections.deque[str] = collections.deque(maxlen=200)
        self.fmu: Any = None
        self.used = False
        self._callbacks: Any = None
        self.instantiations = 0

    # ------------------------------------------------------------------ lifecycle
    def fresh(self) -> Any:
        """Return the FMPy object in the *instantiated* state: reset if it was used, created if absent."""
        if self.fmu is None:
            self._load()
        if not self.fmu.component:
            self._instantiate()
        elif self.used:
            try:
                self.fmu.reset()
            except Exception:  # an FMU that cannot reset is freed and instantiated again
                self.free_instance()
                self._instantiate()
        self.used = True
        self.log.clear()
        return self.fmu

    def free_instance(self) -> None:
        """Free the FMU instance but keep the library loaded (the next :meth:`fresh` instantiates again)."""
        fmu = self.fmu
        self.used = False
        if fmu is not None and fmu.component:
            try:
                getattr(fmu, f"fmi{self.archive.fmi_major}FreeInstance")(fmu.component)
            except Exception:  # freeing must not raise during cleanup
                pass
            fmu.component = None

    def free(self) -> None:
        """Free the instance and unload the shared library (idempotent)."""
        self.free_instance()
        fmu, self.fmu = self.fmu, None
        if fmu is not None:
            try:
                fmu.freeLibrary()
            except Exception:
                pass

    def _load(self) -> None:
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        arch = self.archive
        cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave, (3, "me"): FMU3Model}[
            (arch.fmi_major, self.kind)]
        unzip = arch.extract()
        cwd = os.getcwd()
        try:
            self.fmu = cls(guid=arch.md.guid, unzipDirectory=unzip, modelIdentifier=arch.model_identifier(self.kind),
                           instanceName=self.block)
        except Exception as exc:
            os.chdir(cwd)  # FMPy changes into binaries/<platform>/ and does not change back when loading fails
            raise FMUCallError(f"block '{self.block}': the shared library of '{arch.path}' cannot be loaded: {exc}. "
                               f"An FMU must export every FMI {arch.fmi_major} function; a Python-backed FMU "
                               f"(pythonfmu) also needs a compatible Python.",
                               function="load library", status=-1, path=arch.path, block=self.block) from None

    def _instantiate(self) -> None:
        fmu = self.fmu
        try:
            if self.archive.fmi_major == 2:
                fmu.instantiate(visible=False, callbacks=self._fmi2_callbacks(), loggingOn=self.logging_on)
            elif self.kind == "cs":
                fmu.instantiate(visible=False, loggingOn=self.logging_on, eventModeUsed=False,
                                earlyReturnAllowed=False, logMessage=self._log3)
            else:
                fmu.instantiate(visible=False, loggingOn=self.logging_on, logMessage=self._log3)
        except Exception as exc:
            fmu.component = None
            raise self.error(exc, "instantiate") from None
        self.used = False
        self.instantiations += 1

    # ------------------------------------------------------------------ calls
    def call(self, method: str, *args: Any, time: float | None = None) -> Any:
        """Call FMPy method ``method`` of the instance; a failing status raises :class:`FMUCallError`."""
        try:
            return getattr(self.fmu, method)(*args)
        except Exception as exc:
            raise self.error(exc, method, time) from None

    def error(self, exc: BaseException, what: str, time: float | None = None) -> FMUCallError:
        """Turn an exception of an FMI call into an :class:`FMUCallError` with the FMU's log."""
        if isinstance(exc, FMUCallError):
            return exc
        function = getattr(exc, "function", None) or what
        status = getattr(exc, "status", None)
        status = -1 if status is None else int(status)
        lines = list(self.log)
        at = f" at t = {time:.9g} s" if time is not None else ""
        log = ("\nFMU log:\n  " + "\n  ".join(lines[-20:])) if lines else (
            "\nThe FMU logged nothing; create the block with debug_logging=True for more detail.")
        label = STATUS_LABELS.get(status, str(status))
        msg = (f"block '{self.block}': {function} of '{self.archive.path}' failed{at} with status {status} "
               f"({label}): {exc}.{log}\nCheck the parameters and start values given to the block and the "
               f"FMU's documented ranges.")
        return FMUCallError(msg, function=function, status=status, log=lines, path=self.archive.path,
                            block=self.block, time=time)

    # ------------------------------------------------------------------ logging
    def _append(self, status: int, category: Any, message: Any) -> None:
        def text(b: Any) -> str:
            if b is None:
                return ""
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)
        self.log.append(f"[{STATUS_LABELS.get(int(status), status)}] {text(category)}: {text(message)}")

    def _fmi2_callbacks(self) -> Any:
        from ctypes import byref, c_void_p

        from fmpy import calloc, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions

        key = next(_KEYS)
        _INSTANCES[key] = self
        cb = fmi2CallbackFunctions()
        cb.logger = _shared_logger()
        cb.componentEnvironment = c_void_p(key)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # FMPy's C proxy formats the variadic message before it reaches Python
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
        except Exception:
            pass
        self._callbacks = cb  # keeps the ctypes callbacks alive as long as the instance
        return cb

    def _log3(self, env: Any, status: int, category: Any, message: Any) -> None:
        self._append(status, category, message)
