"""C code of CasADi functions, compiled with the system C compiler and cached on disk by source hash.

Used by the compiled simulation paths (:mod:`blocks.compiled.kernel`, :mod:`blocks.compiled.fused`). A library is
keyed by its source, compiler, flags and CasADi version, written atomically, so concurrent
processes share it and a second run only loads it.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time as _time
from pathlib import Path
from typing import Any

import casadi as ca

from ..errors import BlocksError, OutputFileError
from ..files import atomic_write
from ..toolchain import c_compiler, compiler_words
from . import c_bodies
from .translation_units import split_units

_log = logging.getLogger("blocks")

__all__ = ["NEUTRAL_FLAGS", "cache_dir", "generate_c", "compile_source", "compile_function",
           "library_intact", "optimisation_flags"]

# Flags that change no result: errno is never read (lets gcc inline sqrt); CasADi's helpers
# (casadi_sq, ...) are exported, and without -fno-semantic-interposition each call goes through the PLT.
NEUTRAL_FLAGS = ("-fno-math-errno", "-fno-semantic-interposition")


_private_cache: list[Path] = []  # the fallback of this process, made once


def cache_dir() -> Path:
    """Folder of compiled functions: ``$BFNN_CACHE`` or ``~/.cache/bfnn-cosim``.

    If that folder cannot be created or written (a read-only file system, no permission), a private
    temporary folder of this process is used instead, with a one-line warning on the ``blocks`` logger;
    it is removed when the process exits.
    """
    root = os.environ.get("BFNN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "bfnn-cosim")
    p = Path(root)
    try:
        p.mkdir(parents=True, exist_ok=True)
        reason = None if os.access(p, os.W_OK | os.X_OK) else "not writable"
    except OSError as e:
        reason = e.strerror or str(e)
    if reason is None:
        return p
    if not _private_cache:
        import atexit
        _private_cache.append(Path(tempfile.mkdtemp(prefix="bfnn-cache-")))
        atexit.register(shutil.rmtree, _private_cache[0], True)
        _log.warning("compile cache %s cannot be used (%s); compiling into a private temporary cache for this "
                     "process (set BFNN_CACHE to a writable folder to keep compiled code)", p, reason)
    return _private_cache[0]


def optimisation_flags(n_instructions: int) -> tuple[str, ...]:
    """``-O2``, or ``-O1 -ftree-vectorize`` above 5000 SX instructions (or C statements).

    There gcc's -O2 takes minutes for no faster code; vectorization (of loops and of like
    statements side by side) costs no compile time there and does the same IEEE operations
    (without -ffast-math no sum is reordered): the paper loop runs 6 % faster with it, bit for bit.
    """
    return (("-O1", "-ftree-vectorize") if n_instructions > 5000 else ("-O2",)) + NEUTRAL_FLAGS


def generate_c(fn: Any, *more: Any) -> str:
    """C source of CasADi Function ``fn`` and of any ``more`` (one file: shared helpers, each exported).

    Functions with a registered C body (:mod:`.c_bodies`: loops of run-time length) get it in place of
    CasADi's code, and the generated functions nothing calls any more are left out.
    """
    name = fn.name()
    with tempfile.TemporaryDirectory() as tmp:  # CasADi's code generator writes into the working folder
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in (fn,) + more:
            cg.add(f)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg.generate()
        finally:
            os.chdir(cwd)
        return c_bodies.apply(_nan_propagating(Path(tmp, f"{name}.c").read_text()))


def _nan_propagating(src: str) -> str:
    """C99 fmax/fmin return the other argument for a NaN; numpy's maximum/minimum return NaN.

    The compiled paths must stop on a NaN where the interpreted engine does, so the generated
    helpers are rewritten to propagate it.
    """
    for fn in ("fmax", "fmin"):
        src = src.replace(f"  return {fn}(x, y);\n", f"  return (x != x || y != y) ? x + y : {fn}(x, y);\n")
    return src


def compile_source(source: str, flags: tuple[str, ...], libs: tuple[str, ...] = (),
                   stem: str = "lib", what: str | None = None) -> tuple[str, float, bool]:
    """Compile C ``source`` into a shared library in :func:`cache_dir` (reused when present and intact).

    A cached library whose size or SHA-256 differs from the ones recorded beside it when it was
    compiled (:func:`library_intact`) is compiled again, with a warning on the ``blocks`` logger.
    A compilation (not a cache hit) is logged at INFO level on the ``blocks`` logger, naming ``what``.

    Returns
    -------
    (path, compile_s, cached)
        ``compile_s`` is 0 for a library found in the cache.
    """
    src = source.encode()
    cc = compiler_words()  # in the key without looking it up: a cached library needs no compiler
    n_units = _unit_count(len(src))
    salt = f" units={n_units}".encode() if n_units > 1 else b""
    key = hashlib.sha256(src + " ".join(tuple(cc) + flags + libs).encode() + ca.__version__.encode()
                         + salt).hexdigest()[:20]
    lib = cache_dir() / f"{stem}_{key}.so"
    if lib.exists():
        if library_intact(lib):
            return str(lib), 0.0, True
        _log.warning("the cached library %s is damaged (its size or SHA-256 differs from what was compiled); "
                     "compiling it again", lib)
    cc = c_compiler()
    _log.info("compiling %s (%d kB of C, %s %s%s) once; cached in %s", what or stem, len(src) // 1024, " ".join(cc),
              " ".join(flags), f", {n_units} units in parallel" if n_units > 1 else "", lib.parent)
    t0 = _time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp, "lib.so")
        units = split_units(source, n_units) if n_units > 1 else None
        if units is None or not _compile_units(cc, flags, libs, units, Path(tmp), out):
            c_file = Path(tmp, f"{stem}.c")
            c_file.write_bytes(src)
            proc = subprocess.run([*cc, *flags, "-fPIC", "-shared", str(c_file), "-o", str(out), *libs, "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise BlocksError(f"compiling {stem} failed ({' '.join(cc)}):\n{proc.stderr[-4000:]}")
        data = out.read_bytes()
        try:  # atomic, and no temporary left on a full disk: a concurrent process never loads a partial library
            # the digest first: a reader that sees the library also sees the digest it is checked against
            atomic_write(_digest_file(lib), lambda fh: fh.write(_digest(data).encode()))
            try:
                atomic_write(lib, lambda fh: fh.write(data))
            except OutputFileError:
                _digest_file(lib).unlink(missing_ok=True)
                raise
        except OutputFileError as e:
            raise BlocksError(f"the compiled {what or stem} cannot be stored in the cache: {e} (or set BFNN_CACHE "
                              f"to another folder)") from None
    _log.info("compiled %s in %.1f s", what or stem, _time.perf_counter() - t0)
    return str(lib), _time.perf_counter() - t0, False


def _digest(data: bytes) -> str:
    return f"{len(data)} {hashlib.sha256(data).hexdigest()}\n"


def _digest_file(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def library_intact(lib: str | os.PathLike) -> bool:
    """Whether cached library ``lib`` has the size and SHA-256 recorded when it was compiled.

    A truncated, zeroed or garbled file (a disk error, a copy cut short, an editor) would otherwise be
    loaded by every later run and fail there (or crash); a library without its digest file (one cached by
    an older version) counts as damaged and is compiled again once.
    """
    lib = Path(lib)
    try:
        return _digest_file(lib).read_text() == _digest(lib.read_bytes())
    except (OSError, UnicodeDecodeError):
        return False


#: C sources at least this large (bytes) are compiled as several translation units in parallel
SPLIT_BYTES = 200_000


def _unit_count(n_bytes: int) -> int:
    """How many translation units a source of ``n_bytes`` is compiled as: one per core, >= 100 kB each."""
    if n_bytes < SPLIT_BYTES:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(cores, 4, n_bytes // 100_000))


def _compile_units(cc: list[str], flags: tuple[str, ...], libs: tuple[str, ...], units: list[str], tmp: Path,
                   out: Path) -> bool:
    """Compile ``units`` in parallel and link them into ``out``; False if any step fails (then compile whole)."""
    objects, procs = [], []
    for k, text in enumerate(units):
        c_file, obj = tmp / f"unit{k}.c", tmp / f"unit{k}.o"
        c_file.write_text(text)
        objects.append(str(obj))
        procs.append(subprocess.Popen([*cc, *flags, "-fPIC", "-c", str(c_file), "-o", str(obj)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
    failed = False
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            failed = True
            _log.debug("a translation unit failed to compile (compiling the source whole instead): %s",
                       err.decode(errors="replace")[-2000:])
    if failed:
        return False
    proc = subprocess.run([*cc, *flags, "-fPIC", "-shared", *objects, "-o", str(out), *libs, "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        _log.debug("linking the translation units failed (compiling the source whole instead): %s",
                   proc.stderr[-2000:])
        return False
    return True


def compile_function(fn: Any, flags: tuple[str, ...] | None = None) -> tuple[Any, dict[str, Any]]:
    """Generate C for CasADi Function ``fn``, compile it (cached) and load it as a CasADi Function.

    ``flags`` default to :func:`optimisation_flags` of the function's size.

    Returns
    -------
    (casadi.Function, info)
        ``info`` holds ``compile_s`` (0 when loaded from the cache), ``cached`` and ``library``.
    """
    if flags is None:
        flags = optimisation_flags(fn.n_instructions())
    lib, compile_s, cached = compile_source(generate_c(fn), flags, stem=fn.name())
    return ca.external(fn.name(), lib), {"library": lib, "cached": cached, "compile_s": compile_s}
