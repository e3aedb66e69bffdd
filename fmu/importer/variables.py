"""Map FMU variables to block ports and parameters, and move their values in and out of an instance.

* Names: FMU names (``tip.x``, ``der(q)``, ``tau[0]``) become Python identifiers (``tip_x``, ...).
* Arrays: FMI 3 array variables keep their shape (from ``<Dimension>``); FMI 2 scalars named
  ``v[0]``, ``v[1]``, ... (0- or 1-based, contiguous) or ``M[1,1]`` ... (a complete grid) are
  gathered into one port or parameter of shape ``(n,)`` or ``(n, m)``.
* Types: every numeric FMI type (Real/Float64/Float32, the integer types, Boolean, Enumeration)
  is carried as float; String, Binary and Clock variables are not mapped (see :data:`NUMERIC`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["NUMERIC", "VariableGroup", "group_variables", "Accessor", "parse_start", "is_numeric"]

#: FMI type names carried as float signals and parameters.
NUMERIC = frozenset({"Real", "Integer", "Boolean", "Enumeration", "Float64", "Float32", "Int8", "UInt8",
                     "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"})

_INDEXED = re.compile(r"^(?P<base>.+)\[(?P<idx>[0-9]+(?:,[0-9]+)*)\]$")


def is_numeric(v: Any) -> bool:
    """Whether FMU variable ``v`` is carried as a float signal or parameter."""
    return v.type in NUMERIC


def size_of(v: Any) -> int:
    """Number of scalar elements of variable ``v`` (FMI 3 arrays > 1)."""
    shape = getattr(v, "shape", None)
    return int(np.prod(shape)) if shape else 1


def parse_start(v: Any) -> np.ndarray:
    """The XML start value(s) of ``v`` as a flat float array (NaN where none is given)."""
    n = size_of(v)
    text = v.start
    if text is None:
        return np.full(n, np.nan)
    parts = str(text).split() if n > 1 else [str(text)]
    out = []
    for s in parts:
        s = s.strip()
        if s in ("true", "false"):
            out.append(1.0 if s == "true" else 0.0)
        else:
            try:
                out.append(float(s))
            except ValueError:
                out.append(np.nan)
    arr = np.asarray(out, dtype=float)
    if arr.size == 1 and n > 1:
        arr = np.full(n, arr[0])
    return arr if arr.size == n else np.resize(arr, n)


@dataclass
class VariableGroup:
    """FMU variables exposed as one port or parameter.

    Attributes
    ----------
    name : str
        Python identifier used for the port or parameter.
    shape : tuple of int
        Shape of the value (``()`` for a scalar).
    variables : list
        FMPy ``ModelVariable`` objects, in row-major element order.
    """

    name: str
    shape: tuple[int, ...]
    variables: list

    @property
    def fmu_names(self) -> list[str]:
        return [v.name for v in self.variables]

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    def start(self) -> np.ndarray:
        """XML start values, flat (NaN where none is given)."""
        return np.concatenate([parse_start(v) for v in self.variables]) if self.variables else np.zeros(0)


def identifier(name: str) -> str:
    """A Python identifier for FMU name ``name`` (``tip.x`` -> ``tip_x``, ``der(q)`` -> ``der_q``)."""
    s = re.sub(r"[^0-9A-Za-z_]", "_", name)
    s = re.sub(r"_+", "_", s).strip("_") or "v"
    if s[0].isdigit():
        s = "v_" + s
    return s


def group_variables(variables: Sequence[Any], taken: Iterable[str] = ()) -> list[VariableGroup]:
    """Group ``variables`` (one causality) into ports/parameters with unique identifier names.

    FMI 2 indexed scalars form an array group only when the indices are complete and contiguous
    (``[0..n-1]`` or ``[1..n]``, or a full 2-D grid) and all elements share one type; otherwise
    each scalar is its own group.
    """
    used = set(taken)
    by_base: dict[str, list[tuple[tuple[int, ...], Any]]] = {}
    order: list[tuple[str, Any]] = []
    for v in variables:
        shape = getattr(v, "shape", None)
        m = _INDEXED.match(v.name) if not shape else None
        if m:
            idx = tuple(int(i) for i in m.group("idx").split(","))
            if m.group("base") not in by_base:
                order.append(("base", m.group("base")))
            by_base.setdefault(m.group("base"), []).append((idx, v))
        else:
            order.append(("single", v))
    groups: list[VariableGroup] = []

    def add(name: str, shape: tuple[int, ...], vs: list) -> None:
        ident = identifier(name)
        base, k = ident, 2
        while ident in used:
            ident = f"{base}_{k}"
            k += 1
        used.add(ident)
        groups.append(VariableGroup(ident, shape, vs))

    for kind, item in order:
        if kind == "single":
            shape = tuple(int(s) for s in (getattr(item, "shape", None) or ()))
            add(item.name, shape, [item])
            continue
        members = by_base[item]
        shape = _complete_shape([i for i, _ in members])
        if shape is not None and len({v.type for _, v in members}) == 1:
            members.sort(key=lambda iv: iv[0])
            add(item, shape, [v for _, v in members])
        else:
            for _, v in members:
                add(v.name, (), [v])
    return groups


def _complete_shape(indices: list[tuple[int, ...]]) -> tuple[int, ...] | None:
    ndim = len(indices[0])
    if any(len(i) != ndim for i in indices) or ndim > 2 or len(set(indices)) != len(indices):
        return None
    arr = np.array(indices)
    lo = arr.min(axis=0)
    if not np.all((lo == 0) | (lo == 1)):
        return None
    hi = arr.max(axis=0)
    shape = tuple(int(h - l + 1) for h, l in zip(hi, lo))
    if int(np.prod(shape)) != len(indices):
        return None
    return shape


# FMI type -> (FMPy getter, setter, conversion of a float for the setter)
_ACCESS2 = {"Real": ("getReal", "setReal", float), "Integer": ("getInteger", "setInteger", lambda x: int(round(x))),
            "Enumeration": ("getInteger", "setInteger", lambda x: int(round(x))),
            "Boolean": ("getBoolean", "setBoolean", lambda x: bool(x != 0.0))}


def _access3(t: str):
    if t in ("Float64", "Float32"):
        return (f"get{t}", f"set{t}", float)
    if t == "Boolean":
        return ("getBoolean", "setBoolean", lambda x: bool(x != 0.0))
    if t == "Enumeration":
        return ("getInt64", "setInt64", lambda x: int(round(x)))
    return (f"get{t}", f"set{t}", lambda x: int(round(x)))


class Accessor:
    """Get/set the flat float values of a list of variables on an FMPy instance, type by type.

    Parameters
    ----------
    variables : list
        FMPy ``ModelVariable`` objects (numeric), in flat element order.
    fmi_major : int
        2 or 3.
    """

    def __init__(self, variables: Sequence[Any], fmi_major: int) -> None:
        self.size = 0
        plan: dict[str, list] = {}
        for v in variables:
            n = size_of(v)
            getter, setter, conv = _ACCESS2[v.type] if fmi_major == 2 else _access3(v.type)
            entry = plan.setdefault(getter, [setter, conv, [], [], 0])
            entry[2].append(v.valueReference)
            entry[3].extend(range(self.size, self.size + n))
            entry[4] += n
            self.size += n
        self._plan = [(g, s, c, list(vrs), np.asarray(idx, dtype=int), n) for g, (s, c, vrs, idx, n) in plan.items()]
        self._fmi3 = fmi_major == 3
        only_real = len(self._plan) == 1 and self._plan[0][0] in ("getReal", "getFloat64")
        self._fast = only_real

    def get(self, fmu: Any) -> np.ndarray:
        """Current values as a flat float array of length :attr:`size`."""
        if self._fast:
            g, _, _, vrs, _, n = self._plan[0]
            return np.array(getattr(fmu, g)(vrs, n) if self._fmi3 else getattr(fmu, g)(vrs), dtype=float)
        out = np.empty(self.size)
        for g, _, _, vrs, idx, n in self._plan:
            vals = getattr(fmu, g)(vrs, n) if self._fmi3 else getattr(fmu, g)(vrs)
            out[idx] = np.asarray(vals, dtype=float)
        return out

    def set(self, fmu: Any, values: Any) -> None:
        """Write flat float ``values`` (length :attr:`size`)."""
        flat = np.asarray(values, dtype=float).ravel()
        for _, s, conv, vrs, idx, _ in self._plan:
            getattr(fmu, s)(vrs, [conv(x) for x in flat[idx]])
