"""Checks that keep a run from going wrong silently, all outside the step loop.

* :func:`check_first_evaluation` calls every block function once at the start
  time and checks what it returns (shape, real numbers, one number per guard), so
  a mistake is reported with the block and port before the loop starts, and the
  loop itself stays free of checks.
* :func:`check_recording_size` refuses a recording that cannot fit in memory,
  before it is allocated.
* :func:`fastest_mode` finds the block behind the stiffest eigenvalue of the
  Jacobian, for the hint of a run whose step collapses or that runs too long.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ..errors import BlockRuntimeError, BlocksError, ShapeMismatchError, SolverConfigError
from ..flatten import plan_calls

__all__ = ["check_first_evaluation", "check_value", "check_recording_size", "fastest_mode", "memory_bytes"]

_NUMERIC_KINDS = "fiub"


def check_value(value: Any, shape: tuple[int, ...], what: str, fix: str, flat_ok: bool = False) -> str | None:
    """Why ``value`` is not a real array of ``shape`` (``None`` if it is one).

    Parameters
    ----------
    value : Any
        What a block function returned.
    shape : tuple of int
        The declared shape.
    what : str
        The function, for the message (``"output 'y'"``).
    fix : str
        How to fix it, appended to the message.
    flat_ok : bool
        Also accept a flat vector of the right length (states and inputs are stored flat).
    """
    if value is None:
        return f"{what} returned None; {fix}"
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged lists and the like
        return f"{what} returned {type(value).__name__} {value!r:.60}, not an array; {fix}"
    if arr.dtype.kind == "c":
        return f"{what} returned a complex value ({arr.tolist()!r:.60}); the engine integrates real numbers: {fix}"
    if arr.dtype.kind not in _NUMERIC_KINDS:
        return f"{what} returned {type(value).__name__} {value!r:.60}, not a number; {fix}"
    if flat_ok and arr.ndim <= 1 and arr.size == math.prod(shape):
        return None
    if arr.shape != tuple(shape) and not (arr.size == 1 and math.prod(shape) == 1 and arr.ndim <= len(shape)):
        return f"{what} returned shape {arr.shape}, declared {tuple(shape)}; {fix}"
    return None


def _fail(run: Any, path: str, why: str, t: float, port: str | None = None, cause: BaseException | None = None):
    err = BlockRuntimeError(f"block '{path}' failed at t = {t:.9g} s: {why}", time=t, block=path, port=port)
    if cause is not None:
        raise err from cause
    raise err


def check_first_evaluation(run: Any, t: float) -> None:
    """Evaluate every function of every block once at ``(t, run.X)``, one call at a time, and check it.

    Raises :class:`BlockRuntimeError` naming the block, the function (output port,
    ``derivatives()``, event guard, diagram input) and the declared shape.
    """
    ev = run.ev
    flat = run.diagram.flat
    lay = ev.layout
    np.copyto(ev.E, run.X)
    for c in ev.ctxs.values():
        c.t = t
    for fn, targets, shape in ev._ext_inputs:
        name = next((ext for (p, n), ext in flat.external.items() if (p, n) == targets[0]), "?")
        try:
            value = fn(t)
        except BlocksError:  # a block's own typed error says what it means
            raise
        except Exception as e:  # noqa: BLE001
            raise BlockRuntimeError(f"the function given as inputs['{name}'] raised {type(e).__name__} at "
                                    f"t = {t:.9g} s: {e}", time=t, port=name) from e
        why = check_value(value, shape, f"inputs['{name}'] (a function of t)",
                          f"diagram input '{name}' has shape {tuple(shape)}: return an array of that shape")
        if why is not None:
            raise ShapeMismatchError(why, port=name)
        e_val = np.asarray(value, dtype=float).reshape(shape)
        for p, n in targets:
            ev.ctxs[p].u[n] = float(e_val) if shape == () else e_val
    consumers: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for dst, src in flat.sources.items():
        consumers.setdefault(src, []).append(dst)
    for kind, path, name in plan_calls(flat, list(flat.order), [], all_blocks=True):
        block, c = flat.leaves[path], ev.ctxs[path]
        if kind == "cache":
            try:
                c.cache[name] = block.caches[name].calc(c)
            except BlocksError:  # a block's own typed error says what it means
                raise
            except Exception as e:  # noqa: BLE001
                _fail(run, path, f"cache '{name}' raised {type(e).__name__}: {e}", t, cause=e)
            continue
        port = block.output_ports[name]
        try:
            v = port.calc(c)
        except BlocksError:
            raise
        except KeyError as e:
            if e.args and e.args[0] in block.input_ports:
                _fail(run, path, f"output '{name}' reads input '{e.args[0]}' before it is available: it does not "
                                 f"declare feedthrough from it; declare feedthrough=(..., '{e.args[0]}') or do not "
                                 f"read the input there", t, port=name, cause=e)
            _fail(run, path, f"output '{name}' raised KeyError: {e}", t, port=name, cause=e)
        except Exception as e:  # noqa: BLE001
            _fail(run, path, f"output '{name}' raised {type(e).__name__}: {e}", t, port=name, cause=e)
        why = check_value(v, port.shape, f"output '{name}'",
                          f"return a real array of shape {tuple(port.shape)} (as declared by declare_output)")
        if why is not None:
            _fail(run, path, why, t, port=name)
        for p, n in consumers.get((path, name), []):
            ev.ctxs[p].u[n] = v
    for path, s in lay.x_slots.items():
        block, c = flat.leaves[path], ev.ctxs[path]
        try:
            d = block.derivatives(c)
        except BlocksError:  # a block's own typed error says what it means
            raise
        except Exception as e:  # noqa: BLE001
            _fail(run, path, f"derivatives() raised {type(e).__name__}: {e}", t, cause=e)
        shape = tuple(s.shape)
        why = check_value(d, shape, "derivatives()", f"return dx/dt as a real array of the state's shape {shape}",
                          flat_ok=len(shape) <= 1)
        if why is not None:
            _fail(run, path, why, t)
    for path, spec in ev.event_list:
        try:
            g = spec.guard(ev.ctxs[path])
        except BlocksError:  # a block's own typed error says what it means
            raise
        except Exception as e:  # noqa: BLE001
            _fail(run, path, f"the guard of event '{spec.name}' raised {type(e).__name__}: {e}", t, cause=e)
        why = check_value(g, (), f"the guard of event '{spec.name}'",
                          "a guard returns one real number whose zero crossing is the event (declare one event "
                          "per component of a vector condition)")
        if why is not None:
            _fail(run, path, why, t)


def check_recording_size(n_rows: int, signals: dict[str, tuple[str, str]], shapes: dict[tuple[str, str], Any],
                         n_states: int, span: float, dt: float | None) -> None:
    """Refuse, before allocating, a recording that needs more than half of the machine's memory.

    Parameters
    ----------
    n_rows : int
        Samples the recording will hold.
    signals : dict
        The recorded signals (name to leaf port).
    shapes : dict
        Leaf port to shape.
    n_states : int
        Values of the state vectors recorded per sample (0 unless ``record_states``).
    span : float
        Simulated time of the run [s].
    dt : float or None
        The fixed step [s] (a suggested ``record_dt`` is a multiple of it), ``None`` for adaptive runs.
    """
    per_row = 1 + n_states + sum(math.prod(shapes[ref]) for ref in signals.values())
    need = 8.0 * n_rows * per_row
    limit = memory_bytes() / 2
    if need <= limit:
        return
    rows_ok = max(2.0, limit / 100.0 / (8.0 * per_row))  # a suggestion that uses 1 % of the memory
    every = span / rows_ok
    every = 10.0 ** math.ceil(math.log10(every)) if every > 0 else 1.0
    if dt:
        every = max(dt, round(every / dt) * dt)
    raise SolverConfigError(
        f"the recording would need {need / 2**30:.1f} GiB ({n_rows} samples x {per_row} values), more than half of "
        f"this machine's memory: record fewer samples with record_dt (e.g. record_dt={every:g}"
        + (", a multiple of dt" if dt else "") + ") or fewer signals with record=['block.port', ...]",
        parameter="record_dt")


def memory_bytes() -> float:
    """Physical memory of this machine [bytes] (16 GiB where the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 16.0 * 2**30


def fastest_mode(ev: Any, t: float, x: np.ndarray) -> tuple[str | None, complex | None]:
    """The block behind the eigenvalue of largest modulus of the Jacobian of the derivatives at ``(t, x)``.

    The Jacobian is taken by forward differences (``nx`` evaluations: used after a
    failure or at a run limit only). The eigenvalue is attributed to the block whose
    states carry most of its eigenvector.

    Returns
    -------
    block : str or None
        Leaf path, ``None`` if the diagram has no continuous state or the Jacobian is not finite.
    eigenvalue : complex or None
        The eigenvalue [1/s].
    """
    n = x.size
    if n == 0 or not np.all(np.isfinite(x)):
        return None, None
    D0, D1 = np.empty(n), np.empty(n)
    np.copyto(ev.E, x)
    ev.eval_deriv(t, D0)
    J = np.empty((n, n))
    for j in range(n):
        step = 1.5e-8 * max(1.0, abs(x[j]))
        np.copyto(ev.E, x)
        ev.E[j] += step
        ev.eval_deriv(t, D1)
        J[:, j] = (D1 - D0) / step
    np.copyto(ev.E, x)
    if not np.all(np.isfinite(J)):
        return None, None
    slots = ev.layout.x_slots
    if n <= 1000:
        w, V = np.linalg.eig(J)
        k = int(np.argmax(np.abs(w)))
        weight = {p: float(np.sum(np.abs(V[s.start:s.stop, k]) ** 2)) for p, s in slots.items()}
        return max(weight, key=weight.get), complex(w[k])
    best, lam = None, None
    for p, s in slots.items():  # large diagrams: each block's own Jacobian block
        w = np.linalg.eigvals(J[s.start:s.stop, s.start:s.stop])
        k = int(np.argmax(np.abs(w)))
        if lam is None or abs(w[k]) > abs(lam):
            best, lam = p, complex(w[k])
    return best, lam
