"""A key for a compiled kernel known before fusion: the diagram's declaration and the code behind it.

A warm start (a new process, a kernel already on disk) should not fuse the diagram and generate C
only to hash the source and find the library. :func:`declaration_key` hashes what the generated
code depends on, without evaluating any block:

* the diagram itself, pickled (its cache is not pickled): every block's class, name, ports and
  shapes, feedthrough, declared states, parameters (names, shapes, defaults), updates and events,
  the functions and bound methods they refer to (by module and name), the constructor options
  kept on the blocks (``N_max``, ``sign``...), the wiring and exported ports;
* the source of every module those references come from, of every other module of their
  top-level packages (a block's method may call a helper module of its package), of the packages
  those modules import (one level: a helper imported from another package of the project), and of
  ``blocks`` itself; installed third-party packages and the standard library count by version;
* the CasADi and numpy versions, the Python version, the method, recorded signals, SIMD target
  and compiler.

Any change of a block's code or declaration changes the key. A diagram that cannot be pickled
(a lambda in a block) or whose code has no source file has no key: it takes the slow path, which
is always correct.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import sys
import types
from pathlib import Path
from typing import Any

__all__ = ["declaration_key"]

_NO_SOURCE = {"numpy", "builtins", "__builtin__", "copy_reg", "copyreg", "_codecs", "functools", "collections",
              "math", "operator", "typing", "dataclasses", "enum", "re"}
_SOURCE_HASHES: dict[tuple[str, float, int], bytes] = {}


def _file_hash(path: Path) -> bytes:
    st = path.stat()
    key = (str(path), st.st_mtime, st.st_size)
    h = _SOURCE_HASHES.get(key)
    if h is None:
        h = _SOURCE_HASHES[key] = hashlib.sha256(path.read_bytes()).digest()
    return h


def _package_part(top: str) -> tuple[str, list[Path]] | None:
    """What stands for top-level package ``top`` in the key: its version if installed (site-packages),
    else its source files; None if it is not loaded or has no source."""
    if top in _NO_SOURCE:
        return f"{top} (version in the key)", []
    mod = sys.modules.get(top)
    if mod is None:
        return None
    paths = list(getattr(mod, "__path__", None) or [])
    f = getattr(mod, "__file__", None)
    where = paths[0] if paths else f
    if where is None:
        return (f"{top} {sys.version}", []) if top in sys.builtin_module_names else None
    if "site-packages" in where or "dist-packages" in where or where.startswith(sys.base_prefix):
        return f"{top} {getattr(mod, '__version__', '')} {where}", []  # third-party or standard library
    if paths:
        return top, sorted(q for p in paths for q in Path(p).rglob("*.py"))
    return (top, [Path(f)]) if f.endswith(".py") else None


def _tops(names: set[str]) -> set[str]:
    """The top-level packages of modules ``names`` and of what those modules import (one level).

    Only the named modules are scanned, not every loaded module of their packages: which of those
    are loaded depends on what the process did before (a fusion loads more), the key must not.
    """
    tops = {n.split(".")[0] for n in names}
    for name in names:
        mod = sys.modules.get(name)
        if mod is None or name.split(".", 1)[0] in _NO_SOURCE:
            continue
        for value in list(vars(mod).values()):
            m = value.__name__ if isinstance(value, types.ModuleType) else getattr(value, "__module__", None)
            if isinstance(m, str) and m:
                tops.add(m.split(".")[0])
    return tops


_GLOBAL = re.compile(rb"c([A-Za-z_][\w.]*)\n[A-Za-z_][\w.]*\n")


def _referenced_modules(blob: bytes) -> set[str]:
    """Module names of the globals (classes, functions) a protocol-2 pickle refers to (GLOBAL opcodes).

    A regular expression over the bytes is much faster than decoding the opcodes; what it may also
    match inside binary data names no loaded module and is dropped (pickling imported every real one).
    """
    names = {m.decode() for m in _GLOBAL.findall(blob)}
    return {n for n in names if n in sys.modules or n in ("__builtin__", "copy_reg")}


def declaration_key(diagram: Any, *parts: Any) -> str | None:
    """A hex key of ``diagram``'s declaration and code, and of ``parts`` (method, signals, target...).

    Parameters
    ----------
    diagram : Diagram
        The diagram to compile.
    *parts : object
        Everything else the kernel depends on, as values with a stable ``repr``.

    Returns
    -------
    str or None
        The key, or None when the diagram cannot be keyed (it does not pickle, or its code has no
        source file): then the caller must build the kernel from the fused system.
    """
    try:  # protocol 2 names every global in a GLOBAL opcode (no memoized STACK_GLOBAL strings)
        blob = pickle.dumps(diagram, protocol=2)
    except Exception:  # lambdas, local classes, resources: no key, the slow path
        return None
    import casadi
    import numpy
    h = hashlib.sha256(blob)
    h.update(repr((casadi.__version__, numpy.__version__, sys.version_info[:3], os.environ.get("CC", ""),
                   parts)).encode())
    files: set[Path] = set()
    for top in sorted(_tops(_referenced_modules(blob) | {"blocks"})):
        part = _package_part(top)
        if part is None:
            return None
        h.update(part[0].encode())
        files.update(p.resolve() for p in part[1])
    for path in sorted(files):
        h.update(str(path).encode())
        h.update(_file_hash(path))
    return h.hexdigest()[:24]
