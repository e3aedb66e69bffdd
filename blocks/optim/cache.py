"""Compiled CasADi functions of a diagram, kept on the diagram and on disk under its declaration key.

The fused path's machinery (:mod:`blocks.compiled.compile`, :mod:`blocks.compiled.declaration`):
the C of a function is compiled once into :func:`~blocks.compiled.compile.cache_dir`, keyed by
its source; an entry keyed by the diagram's declaration (its blocks, their code) and by what the
function is for names that library, so a warm start (another process) loads it without fusing
the diagram or generating C.
"""

from __future__ import annotations

import pickle
import time as _time
from pathlib import Path
from typing import Any, Callable

__all__ = ["compiled_function"]


def compiled_function(diagram: Any, parts: tuple, build: Callable[[], tuple[Any, dict]],
                      what: str) -> tuple[Any, dict, dict]:
    """The compiled ``casadi.Function`` that ``build()`` makes, from the process, the disk or the compiler.

    Parameters
    ----------
    diagram : Diagram
        The diagram the function is derived from.
    parts : tuple
        Everything else the function depends on (values with a stable ``repr``).
    build : callable
        ``build() -> (casadi.Function, meta)``; ``meta`` (picklable) is kept with the library. A
        tuple of functions in place of the one compiles them together (the derivative functions
        ``jac_<name>``, ``jac_jac_<name>`` of the first, which CasADi then finds in the library);
        the first is returned.
    what : str
        What the function is, for the log line of a compilation.

    Returns
    -------
    (casadi.Function, meta, info)
        ``info`` holds ``compile_s`` (0 when nothing was compiled), ``cached`` (loaded from disk or
        from this process) and ``library``.
    """
    fresh: list[Any] = []

    def make() -> tuple[Any, dict, dict]:
        fresh.append(True)
        return _load_or_compile(diagram, parts, build, what)

    fn, meta, info = diagram.cached(("optim",) + parts, make)
    if not fresh:
        info = dict(info, compile_s=0.0, cached=True)
    return fn, meta, info


def _load_or_compile(diagram: Any, parts: tuple, build: Callable[[], tuple[Any, dict]],
                     what: str) -> tuple[Any, dict, dict]:
    import casadi as ca

    from ..compiled.compile import cache_dir, compile_source, generate_c, optimisation_flags
    from ..compiled.declaration import declaration_key
    from ..errors import BlocksError
    from ..files import atomic_write
    decl = declaration_key(diagram, "optim", *parts)
    entry = cache_dir() / f"optim_{decl}.pkl" if decl is not None else None
    if entry is not None and entry.exists():
        try:
            data = pickle.loads(entry.read_bytes())
            lib = entry.parent / data["library"]
            if lib.exists():
                fn = ca.external(data["name"], str(lib))
                return fn, data["meta"], {"compile_s": 0.0, "cached": True, "library": str(lib)}
        except Exception:  # an entry of another version or a damaged file: rebuild it
            pass
    started = _time.perf_counter()
    fns, meta = build()
    fns = fns if isinstance(fns, tuple) else (fns,)
    fn = fns[0]
    lib, compile_s, cached = compile_source(generate_c(*fns), optimisation_flags(fn.n_instructions()),
                                            stem=fn.name(), what=what)
    if entry is not None:
        data = {"library": Path(lib).name, "name": fn.name(), "meta": meta}
        try:
            atomic_write(entry, lambda fh: pickle.dump(data, fh, protocol=4))
        except BlocksError:  # an unwritable cache costs the next process a build, nothing else
            pass
    info = {"compile_s": compile_s if not cached else 0.0, "build_s": _time.perf_counter() - started,
            "cached": cached, "library": lib}
    return ca.external(fn.name(), lib), meta, info
