"""What the co-simulation and model-exchange FMU blocks share (:class:`FMUBlockBase`).

:func:`fmu.load_fmu` (alias ``fmu.FMUBlock``) builds a
:class:`~fmu.importer.cs.CoSimulationFMUBlock` (a discrete block stepping the FMU with
``doStep``) or a :class:`~fmu.importer.me.ModelExchangeFMUBlock` (a continuous block whose
derivatives, outputs and event indicators come from the FMU); both derive from
:class:`FMUBlockBase`. What they share lives here: ports from causality, parameters from the
FMU's fixed and tunable parameters, start values, one FMU instance reused with ``reset()``
from run to run, and save/restore of the FMU state (:meth:`FMUBlockBase.get_state`,
:meth:`FMUBlockBase.set_state`).
"""

from __future__ import annotations

import hashlib
import os
import struct
import tempfile
import threading
import weakref
from typing import Any, Mapping, Sequence

import numpy as np

from blocks.block import Block
from blocks.errors import ParameterError, suggest
from blocks import reject_unknown

from .archive import FMUArchive, open_archive
from .errors import FMUImportError, FMUStateError, FMUThreadError, UnknownVariableError, UnsupportedFMUError
from .instance import FMUInstance
from .variables import Accessor, group_variables, identifier, is_numeric

__all__ = ["FMUBlockBase", "choose_kind"]

_STATE_MAGIC = b"BFNNFMU1"


class FMUBlockBase(Block):
    """What every imported FMU block shares (the base of the co-simulation and model-exchange blocks).

    Create blocks with :func:`fmu.load_fmu` (alias :func:`fmu.FMUBlock`), which opens the file
    once and builds the block of the right kind; use this class in ``isinstance`` checks.

    Attributes
    ----------
    archive : FMUArchive
        The checked file and its model description (``archive.md``).
    kind : {"cs", "me"}
        The FMI interface the block uses.
    fmi_major : int
        2 or 3.
    port_variables : dict of str to list of str
        FMU variable names behind each port (in element order).
    parameter_variables : dict of str to list of str
        FMU variable names behind each block parameter.

    Notes
    -----
    Port and parameter names are the FMU names made identifiers (``tip.x`` -> ``tip_x``);
    FMI 2 scalars ``v[0]``, ``v[1]``, ... become one port ``v`` of shape ``(n,)``, and FMI 3
    arrays keep their ``<Dimension>`` shape. All numeric FMI types are carried as float;
    String, Binary and Clock variables are not mapped.

    A block pickles (process pools, Dask, a saved diagram): it is rebuilt in the receiving process
    from the FMU file's bytes and its construction arguments, with a fresh FMU instance (a pending
    :meth:`set_state` is not carried). An FMU instance is not thread-safe: a block that is running in
    one thread refuses a run (or a context) in another with :class:`~fmu.importer.errors.FMUThreadError`;
    give each thread its own block (``pickle.loads(pickle.dumps(diagram))`` copies one).

    Parameter values are written to the FMU before initialization in :meth:`start`, so fixed
    and tunable parameters alike take effect for the whole run. The initial state of the
    block's context (continuous states, or the initial outputs of a co-simulation FMU) is
    computed by initializing the FMU with the context's parameters, so it follows them.
    """

    symbolic = False

    # ------------------------------------------------------------------ shared construction
    def _setup(self, source: str | os.PathLike | FMUArchive, kind: str, *, name: str | None, parameters: Sequence[str] | None,
               outputs: Sequence[str] | None, start_values: Mapping[str, Any] | None, input_defaults: bool,
               tolerance: float | None, validate: bool, debug_logging: bool,
               unknown: Mapping[str, Any]) -> None:
        archive = source if isinstance(source, FMUArchive) else open_archive(source, validate=validate)
        kind = choose_kind(archive, kind)
        md = archive.md
        super().__init__(name if name is not None else identifier(md.modelName or "fmu"))
        reject_unknown(self, dict(unknown))
        self.archive = archive
        self.kind = kind
        self.fmi_major = archive.fmi_major
        self.tolerance = None if tolerance is None else float(tolerance)
        self._inst = FMUInstance(archive, kind, self.name, debug_logging)
        self._finalizer = weakref.finalize(self, _release, self._inst, archive)
        self._by_name = {v.name: v for v in md.modelVariables}

        numeric = [v for v in md.modelVariables if is_numeric(v)]
        ins = [v for v in numeric if v.causality == "input"]
        outs = [v for v in numeric if v.causality == "output"]
        pars = [v for v in numeric if v.causality == "parameter" and v.variability in ("fixed", "tunable")]
        if outputs is not None:
            outs = self._select(outputs, outs, "output")
        if parameters is not None:
            pars = self._select(parameters, pars, "parameter (fixed or tunable)")

        self.input_groups = group_variables(ins)
        self.output_groups = group_variables(outs, taken=[g.name for g in self.input_groups])
        self.parameter_groups = group_variables(pars)
        self.port_variables = {g.name: g.fmu_names for g in self.input_groups + self.output_groups}
        self.parameter_variables = {g.name: g.fmu_names for g in self.parameter_groups}

        major = archive.fmi_major
        self._in_acc = {g.name: Accessor(g.variables, major) for g in self.input_groups}
        self._out_acc = Accessor([v for g in self.output_groups for v in g.variables], major)
        self._out_slices: dict[str, slice] = {}
        k = 0
        for g in self.output_groups:
            self._out_slices[g.name] = slice(k, k + g.size)
            k += g.size
        self._par_acc = {g.name: Accessor(g.variables, major) for g in self.parameter_groups}
        self._start_values = self._check_start_values(start_values or {})

        for g in self.input_groups:
            default = None
            if input_defaults:
                s = g.start()
                default = np.where(np.isnan(s), 0.0, s).reshape(g.shape)
            self.declare_input(g.name, g.shape, default=default)
        for g in self.parameter_groups:
            s = g.start()
            self.declare_parameter(g.name, np.where(np.isnan(s), 0.0, s).reshape(g.shape),
                                   doc=f"FMU parameter {', '.join(g.fmu_names[:3])}"
                                       f"{'...' if len(g.variables) > 3 else ''} ({g.variables[0].variability})")
        self._resume = False
        self._init_cache: tuple[Any, Any] | None = None
        self._user: threading.Thread | None = None  # the thread whose run holds the FMU instance
        self._user_lock = threading.Lock()

    # ------------------------------------------------------------------ pickling and threads
    def __reduce__(self) -> tuple:
        with open(self.archive.path, "rb") as fh:
            data = fh.read()
        return _rebuild_block, (type(self), self.archive.path, data, self.name, dict(self._rebuild))

    def _claim(self, what: str) -> None:
        """Hold the FMU instance for the calling thread's run; refuse while another thread's run holds it."""
        me = threading.current_thread()
        with self._user_lock:
            user = self._user
            if user is not None and user is not me and user.is_alive():
                raise FMUThreadError(
                    f"block '{self.name}': {what} in thread '{me.name}' while a run in thread '{user.name}' uses "
                    f"this FMU instance; an FMU instance is not thread-safe: give each thread its own block "
                    f"(fmu.load_fmu(...) per thread, or a copy of the diagram: pickle.loads(pickle.dumps(d)))",
                    path=self.archive.path, block=self.name)
            self._user = me

    def stop(self) -> None:
        """Release the FMU instance held by this thread's run (called by the simulator after every run)."""
        with self._user_lock:
            if self._user is threading.current_thread():
                self._user = None

    def _check_user(self, what: str) -> None:
        user = self._user
        me = threading.current_thread()
        if user is not None and user is not me and user.is_alive():
            self._claim(what)  # raises

    def _select(self, names: Sequence[str], pool: list, what: str) -> list:
        if isinstance(names, str):
            names = [names]
        by_fmu = {v.name: v for v in pool}
        groups = group_variables(pool)
        by_block = {g.name: g.variables for g in groups}
        chosen: list = []
        for n in names:
            if n in by_fmu:
                vs = [by_fmu[n]]
            elif n in by_block:
                vs = by_block[n]
            else:
                raise self._unknown(n, list(by_fmu) + list(by_block), what)
            chosen.extend(v for v in vs if v not in chosen)
        return [v for v in pool if v in chosen]

    def _unknown(self, name: str, candidates: list[str], what: str) -> UnknownVariableError:
        other = self._by_name.get(name)
        candidates = sorted(set(candidates))
        why = (f" '{name}' exists but has causality '{other.causality}', variability '{other.variability}', "
               f"initial '{other.initial}' and type {other.type}.") if other is not None else suggest(name, candidates)
        listed = ", ".join(candidates[:12]) + (", ..." if len(candidates) > 12 else "") if candidates else "none"
        return UnknownVariableError(f"block '{self.name}': '{self.archive.path}' has no {what} named '{name}'."
                                    f"{why} Available: {listed}.", name=name, path=self.archive.path,
                                    block=self.name)

    def _check_start_values(self, values: Mapping[str, Any]) -> list[tuple[Accessor, np.ndarray]]:
        out = []
        settable = [v.name for v in self.archive.md.modelVariables if is_numeric(v)
                    and v.causality not in ("independent", "output") and v.initial != "calculated"
                    and v.variability != "constant"]
        for n, value in values.items():
            v = self._by_name.get(n)
            if v is None or n not in settable:
                raise self._unknown(n, settable, "settable variable (start_values)")
            acc = Accessor([v], self.fmi_major)
            arr = np.asarray(value, dtype=float).ravel()
            if arr.size != acc.size:
                raise ParameterError(f"block '{self.name}': start value of '{n}' needs {acc.size} values, got "
                                     f"{arr.size}", block=self.name, parameter=n)
            out.append((acc, arr))
        return out

    # ------------------------------------------------------------------ FMU initialization
    def _initialize(self, p: Mapping[str, Any], t0: float) -> Any:
        """Reset (or instantiate) the FMU, write start values and parameters ``p``, initialize at ``t0``."""
        inst = self._inst
        fmu = inst.fresh()
        if self.fmi_major == 2:
            inst.call("setupExperiment", self.tolerance, float(t0), None, time=t0)
        for acc, value in self._start_values:
            self._guard(acc.set, fmu, value, what="set start values", time=t0)
        for name, acc in self._par_acc.items():
            value = p[name] if name in p else self.parameters[name].default
            self._guard(acc.set, fmu, value, what=f"set parameter '{name}'", time=t0)
        if self.fmi_major == 2:
            inst.call("enterInitializationMode", time=t0)
        else:
            inst.call("enterInitializationMode", self.tolerance, float(t0), None, time=t0)
        inst.call("exitInitializationMode", time=t0)
        self._after_initialization(fmu, float(t0))
        return fmu

    def _after_initialization(self, fmu: Any, t0: float) -> None:
        """Kind-specific work after ``exitInitializationMode`` (event iteration, time bookkeeping)."""

    def _initial_values(self, p: Mapping[str, Any]) -> Any:
        """Values the context needs at creation (initial states), cached per parameter set."""
        self._check_user("a context is created")
        key = tuple((n, np.asarray(p[n]).tobytes()) for n in sorted(p))
        if self._init_cache is not None and self._init_cache[0] == key:
            return self._init_cache[1]
        self._initialize(p, 0.0)
        values = self._read_initial()
        self._init_cache = (key, values)
        return values

    def _read_initial(self) -> Any:
        raise NotImplementedError

    def _guard(self, fn: Any, *args: Any, what: str, time: float | None = None) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            raise self._inst.error(exc, what, time) from None

    # ------------------------------------------------------------------ hooks
    def start(self, p: dict[str, np.ndarray], t0: float) -> None:
        """Reset the FMU and initialize it with the run's parameters at ``t0``.

        After :meth:`set_state` the FMU is not re-initialized: the run continues from the
        restored state (once).

        Parameters
        ----------
        p : dict of str to ndarray
            The block's parameter values for the run (one per FMU parameter the block exposes),
            set on the FMU before initialization ends.
        t0 : float
            Start time of the run [s] (the FMU's ``startTime``).

        Raises
        ------
        FMUCallError
            when the FMU refuses a parameter or its initialization (with the FMU's log).
        """
        self._claim("a run starts")
        if self._resume:
            self._resume = False
            self._after_restore()
            return
        self._initialize(p, t0)

    def _after_restore(self) -> None:
        """Kind-specific bookkeeping after an FMU state was restored."""

    # ------------------------------------------------------------------ save / restore
    def _state_capable(self) -> None:
        iface = self.archive.md.coSimulation if self.kind == "cs" else self.archive.md.modelExchange
        ok = all(getattr(iface, a, False) for a in ("canGetAndSetFMUstate", "canSerializeFMUstate"))
        if not ok:
            raise UnsupportedFMUError(
                f"block '{self.name}': '{self.archive.path}' does not declare canGetAndSetFMUstate and "
                f"canSerializeFMUstate, so its state cannot be saved or restored; re-run from the start "
                f"instead (or re-export the FMU with FMU-state support).", path=self.archive.path, block=self.name)

    def get_state(self) -> bytes:
        """The FMU's complete internal state, serialized (``getFMUstate`` + ``serializeFMUstate``).

        Together with the diagram context of the same instant (``result.context``) it
        continues a run exactly: ``blk.set_state(s); blocks.simulate(d, t2, context=ctx)``.
        The bytes may be stored and restored in another process with the same FMU file.

        Returns
        -------
        bytes
            A small header (the FMU's guid, the interface kind and the block's time
            bookkeeping) followed by the FMU's serialized state.

        Raises
        ------
        UnsupportedFMUError
            The FMU does not support FMU state (``canGetAndSetFMUstate``/``canSerializeFMUstate``).
        """
        self._state_capable()
        inst = self._inst
        if inst.fmu is None:
            raise FMUStateError(f"block '{self.name}': no FMU instance yet: run a simulation (or create a context) "
                                f"before get_state().", path=self.archive.path, block=self.name)
        three = self.fmi_major == 3
        st = inst.call("getFMUState" if three else "getFMUstate")
        try:
            data = inst.call("serializeFMUState" if three else "serializeFMUstate", st)
        finally:
            inst.call("freeFMUState" if three else "freeFMUstate", st)
        guid = (self.archive.md.guid or "").encode()
        head = (_STATE_MAGIC + self.kind.encode() + struct.pack("<BdI", self.fmi_major, self._clock(), len(guid))
                + guid)
        return head + bytes(data)

    def set_state(self, state: bytes) -> None:
        """Restore a state from :meth:`get_state`; the next run continues from it instead of re-initializing.

        Parameters
        ----------
        state : bytes
            Bytes returned by :meth:`get_state` of a block on the same FMU file and interface kind
            (possibly in another process).

        Raises
        ------
        FMUStateError
            The bytes are not a state of this FMU and interface kind.
        UnsupportedFMUError
            The FMU does not support FMU state.
        """
        self._state_capable()
        data = bytes(state)
        n0 = len(_STATE_MAGIC) + 2
        m = struct.calcsize("<BdI")
        if not data.startswith(_STATE_MAGIC) or len(data) < n0 + m:
            raise FMUStateError(f"block '{self.name}': the bytes are not a state saved by FMUBlock.get_state().",
                                path=self.archive.path, block=self.name)
        kind = data[len(_STATE_MAGIC):n0].decode(errors="replace")
        major, clock, n = struct.unpack("<BdI", data[n0:n0 + m])
        guid = data[n0 + m:n0 + m + n].decode(errors="replace")
        if kind != self.kind or major != self.fmi_major or guid != (self.archive.md.guid or ""):
            raise FMUStateError(f"block '{self.name}': the state was saved from another FMU or interface "
                                f"(FMI {major}, guid {guid!r}, kind {kind!r}; this block: FMI {self.fmi_major}, "
                                f"{self.archive.md.guid!r}, {self.kind!r}).", path=self.archive.path,
                                block=self.name)
        inst = self._inst
        if inst.fmu is None:
            self._initialize({}, 0.0)
        three = self.fmi_major == 3
        st = inst.call("deserializeFMUState" if three else "deSerializeFMUstate", data[n0 + m + n:])
        try:
            inst.call("setFMUState" if three else "setFMUstate", st)
        finally:
            inst.call("freeFMUState" if three else "freeFMUstate", st)
        self._set_clock(clock)
        self._resume = True

    def _clock(self) -> float:
        return float("nan")

    def _set_clock(self, value: float) -> None:
        pass

    # ------------------------------------------------------------------ cleanup
    def free_instance(self) -> None:
        """Free the FMU instance (``freeInstance``) and keep the library loaded.

        Releases what the FMU allocated between batches of runs; the next run or context
        creation instantiates it again. A pending :meth:`set_state` is dropped.
        """
        self._inst.free_instance()
        self._resume = False

    def close(self) -> None:
        """Free the FMU instance, unload its library and delete the extracted files (idempotent).

        The block cannot be simulated afterwards. Called automatically when the block is
        garbage-collected.
        """
        self._finalizer()

    @property
    def fmu_log(self) -> list[str]:
        """The FMU's recent log messages (collected by the importer's logger callback)."""
        return list(self._inst.log)

    @property
    def instantiations(self) -> int:
        """How many times the FMU was instantiated (1 while ``reset()`` works)."""
        return self._inst.instantiations


def choose_kind(archive: FMUArchive, kind: str | None) -> str:
    """The interface to use: ``kind`` checked against the binaries ``archive`` has, or the default.

    Parameters
    ----------
    archive : FMUArchive
        The opened FMU.
    kind : {"cs", "me"} or None
        The interface asked for; None: co-simulation if it has a binary, else model exchange.

    Returns
    -------
    str
        ``"cs"`` or ``"me"``.
    """
    if kind is None:
        return "cs" if "cs" in archive.kinds else archive.kinds[0]
    if kind not in ("cs", "me"):
        raise FMUImportError(f"kind must be 'cs' (co-simulation) or 'me' (model exchange), got {kind!r}",
                             path=archive.path)
    if kind not in archive.kinds:
        names = {"cs": "co-simulation", "me": "model exchange"}
        have = ", ".join(f"'{k}' ({names[k]})" for k in archive.kinds)
        raise UnsupportedFMUError(f"'{archive.path}' has no {names[kind]} interface with a binary for this "
                                  f"platform; it offers {have}: pass kind={archive.kinds[0]!r}.",
                                  path=archive.path)
    return kind


def _release(inst: FMUInstance, archive: FMUArchive) -> None:
    inst.free()
    archive.remove_extracted()


_COPIES: dict[str, str] = {}  # sha256 of an FMU's bytes -> a private copy written by this process


def _rebuild_block(cls: type, path: str, data: bytes, name: str, kwargs: dict) -> FMUBlockBase:
    """The block :meth:`FMUBlockBase.__reduce__` pickled: from ``path`` if it holds the same bytes, else a copy."""
    digest = hashlib.sha256(data).hexdigest()
    try:
        with open(path, "rb") as fh:
            same = hashlib.sha256(fh.read()).hexdigest() == digest
    except OSError:
        same = False
    if not same:  # another machine, or the file changed or went away: the bytes the block was built from
        if digest not in _COPIES:
            folder = tempfile.mkdtemp(prefix="fmublock_copy_")
            import atexit
            import shutil
            atexit.register(shutil.rmtree, folder, True)
            copy = os.path.join(folder, os.path.basename(path))
            with open(copy, "wb") as fh:
                fh.write(data)
            _COPIES[digest] = copy
        path = _COPIES[digest]
    return cls(path, name=name, **kwargs)
