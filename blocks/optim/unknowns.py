"""The unknowns of an estimation or a design: names, guesses, bounds, which are positive, and back to values."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import positive as _positive_check
from ..context import Context, layout_of
from ..errors import ParameterError, UnknownNameError, suggest

__all__ = ["unknowns", "positive_entries", "params_dict"]


def unknowns(diagram: Any, ctx: Context, params: Any) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Names, guesses and bounds of the unknowns, one entry each (flattened).

    ``params`` maps names to a guess, ``(lower, upper)`` or ``(guess, lower, upper)``, or lists names
    (guess: the context's value). Raises :class:`UnknownNameError` or :class:`ParameterError`.
    """
    if isinstance(params, (list, tuple)):
        params = {name: None for name in params}
    names: list[str] = []
    guess, lo, hi = [], [], []
    for name, spec in params.items():
        base = name.split("[")[0]
        try:
            current = np.asarray(ctx.get_parameter(base), dtype=float)
        except Exception:
            known = [f"{b}.{n}" for b, s in layout_of(diagram).param_specs.items() for n in s]
            raise UnknownNameError(f"the diagram has no parameter '{base}'" + suggest(base, known),
                                   parameter=base) from None
        if "[" in name:
            idx = tuple(int(i) for i in name[name.index("[") + 1:-1].split(","))
            current = np.asarray(current[idx])
        size = current.size
        g, a, b = _spec(name, spec, current)
        names.append(name)
        guess.append(np.broadcast_to(g, current.shape).ravel())
        lo.append(np.broadcast_to(a, (size,)).astype(float))
        hi.append(np.broadcast_to(b, (size,)).astype(float))
    return names, np.concatenate(guess), np.concatenate(lo), np.concatenate(hi)


def _spec(name: str, spec: Any, current: np.ndarray) -> tuple[Any, Any, Any]:
    """(guess, lower, upper) from a guess, a (lower, upper) pair or (guess, lower, upper)."""
    if spec is None:
        return current, -np.inf, np.inf
    if isinstance(spec, tuple) and len(spec) in (2, 3):
        if len(spec) == 3:
            g, a, b = spec
        else:
            a, b = spec
            a_, b_ = float(np.min(a)), float(np.max(b))
            g = np.sqrt(a_ * b_) if a_ > 0 else 0.5 * (a_ + b_)
        a, b = (-np.inf if a is None else a), (np.inf if b is None else b)
        if np.any(np.asarray(a) >= np.asarray(b)):
            raise ParameterError(f"bounds of '{name}': the lower bound must be below the upper, got {spec}",
                                 parameter=name)
        return g, a, b
    return np.asarray(spec, dtype=float), -np.inf, np.inf


def positive_entries(diagram: Any, names: list[str]) -> np.ndarray:
    """Per free entry, whether its parameter is declared :func:`blocks.positive` (optimised in log scale)."""
    out = []
    leaves = diagram.flat.leaves
    for name in names:
        base = name.split("[")[0]
        block, _, pname = base.rpartition(".")
        spec = leaves[block].parameters[pname]
        size = 1 if "[" in name else (int(np.prod(spec.shape)) if spec.shape else 1)
        out += [spec.check is _positive_check] * size
    return np.array(out, dtype=bool)


def params_dict(ctx: Context, names: list[str], theta: np.ndarray) -> dict[str, Any]:
    """The free entries ``theta`` as ``simulate(params=...)`` overrides (a partly free matrix comes back whole)."""
    out: dict[str, Any] = {}
    i = 0
    for name in names:
        base = name.split("[")[0]
        current = np.array(out.get(base, ctx.get_parameter(base)), dtype=float)
        if "[" in name:
            idx = tuple(int(j) for j in name[name.index("[") + 1:-1].split(","))
            current[idx] = theta[i]
            i += 1
        else:
            n = current.size
            current = theta[i:i + n].reshape(current.shape)
            i += n
        out[base] = float(current) if current.shape == () else current
    return out
