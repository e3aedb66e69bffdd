"""The co-simulation step loop's FMI calls, made directly on the shared library.

FMPy's methods convert Python lists to ctypes arrays and back on every call. For the inputs,
outputs and ``doStep`` of a co-simulation block this module builds, once per FMU instance, the
value-reference arrays and the numpy buffers the C functions read and write, and calls the
library's functions (FMPy's ``dll`` attributes, with the argument types FMPy declared) with
them: no list, no ctypes array and no Python object is made per step. It applies to Real /
Float64 variables only; other types keep :class:`~fmu.importer.variables.Accessor`.
"""

from __future__ import annotations

import ctypes
from typing import Any, Sequence

import numpy as np

from .variables import size_of

__all__ = ["StepIO", "supports"]

_REAL = {2: ("Real",), 3: ("Float64",)}


def supports(variables: Sequence[Any], fmi_major: int) -> bool:
    """Whether every variable of ``variables`` is of the floating-point type :class:`StepIO` moves."""
    return all(v.type in _REAL[fmi_major] for v in variables)


class StepIO:
    """Inputs, outputs and ``doStep`` of one FMU instance as direct C calls on cached buffers.

    Parameters
    ----------
    fmu : FMPy ``FMU2Slave`` or ``FMU3Slave``
        The instantiated FMU (its ``dll`` and ``component``).
    fmi_major : int
        2 or 3.
    inputs : list of (str, tuple of int, list)
        Input port name, its shape and its FMU variables, in the order the ports are written.
    outputs : list
        The output variables, in the order of the block's output vector.
    out : ndarray, shape (ny,), optional
        A contiguous float buffer for :attr:`y` (the caller's own storage, so that reading the
        outputs needs no copy); default a new one.

    Attributes
    ----------
    y : ndarray, shape (ny,)
        Buffer :meth:`get_outputs` fills.
    set_function, get_function : str
        Names of the FMI functions that write the inputs and read the outputs (for messages).
    """

    def __init__(self, fmu: Any, fmi_major: int, inputs: list[tuple[str, tuple[int, ...], list]],
                 outputs: list, out: np.ndarray | None = None) -> None:
        dll, self._comp = fmu.dll, fmu.component
        three = fmi_major == 3
        self._three = three
        in_vars = [v for _, _, vs in inputs for v in vs]
        self._nu = sum(size_of(v) for v in in_vars)
        self._ny = sum(size_of(v) for v in outputs)
        self._u = np.zeros(self._nu)
        self.y = np.zeros(self._ny) if out is None else out
        if self.y.shape != (self._ny,) or self.y.dtype != np.float64 or not self.y.flags.c_contiguous:
            raise ValueError(f"out must be a contiguous float64 buffer of shape ({self._ny},)")
        self._in_vr = (ctypes.c_uint32 * max(1, len(in_vars)))(*[v.valueReference for v in in_vars])
        self._out_vr = (ctypes.c_uint32 * max(1, len(outputs)))(*[v.valueReference for v in outputs])
        self._n_in_vr, self._n_out_vr = len(in_vars), len(outputs)
        dbl = ctypes.POINTER(ctypes.c_double)
        self._u_ptr = self._u.ctypes.data_as(dbl)
        self._y_ptr = self.y.ctypes.data_as(dbl)
        self.views = []  # (port name, view of the input buffer shaped as the port)
        k = 0
        for name, shape, vs in inputs:
            n = sum(size_of(v) for v in vs)
            self.views.append((name, self._u[k:k + n].reshape(shape)))
            k += n
        pre = "fmi3" if three else "fmi2"
        self.set_function = "fmi3SetFloat64" if three else "fmi2SetReal"
        self.get_function = "fmi3GetFloat64" if three else "fmi2GetReal"
        self._set = getattr(dll, self.set_function)
        self._get = getattr(dll, self.get_function)
        self._step = getattr(dll, f"{pre}DoStep")
        if three:
            self._event, self._term = ctypes.c_bool(), ctypes.c_bool()
            self._early, self._last = ctypes.c_bool(), ctypes.c_double()
            self._out_args = (ctypes.byref(self._event), ctypes.byref(self._term), ctypes.byref(self._early),
                              ctypes.byref(self._last))

    def set_inputs(self, u: dict[str, Any]) -> int:
        """Copy the port values ``u`` into the buffer and write them; the FMI status."""
        for name, view in self.views:
            view[...] = u[name]
        if not self._n_in_vr:
            return 0
        if self._three:
            return self._set(self._comp, self._in_vr, self._n_in_vr, self._u_ptr, self._nu)
        return self._set(self._comp, self._in_vr, self._n_in_vr, self._u_ptr)

    def get_outputs(self) -> int:
        """Read the outputs into :attr:`y`; the FMI status."""
        if not self._n_out_vr:
            return 0
        if self._three:
            return self._get(self._comp, self._out_vr, self._n_out_vr, self._y_ptr, self._ny)
        return self._get(self._comp, self._out_vr, self._n_out_vr, self._y_ptr)

    def do_step(self, t: float, h: float) -> tuple[int, bool, float]:
        """``doStep(t, h)``: (status, FMI 3 terminateSimulation, FMI 3 lastSuccessfulTime)."""
        if self._three:
            status = self._step(self._comp, t, h, True, *self._out_args)
            return status, bool(self._term.value), float(self._last.value)
        return self._step(self._comp, t, h, 1), False, t + h
