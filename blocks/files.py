"""Result files written whole or not at all, readable like any file the user writes.

Every result file of the package (CSV, JSON, NPZ, PNG, compiled libraries) goes through
:func:`atomic_write`: the content is written to a hidden temporary beside the target,
``.NAME.XXXXXXXX.part`` (a name no ``*.csv``/``*.png``/``*.json`` pattern matches), which is then
renamed onto the target, so a reader sees the old file or the new one, never a partial one. The
temporary is removed if writing fails or is interrupted (Ctrl-C); after a hard kill only a hidden
``.part`` file can remain. Files are created with mode ``0o666`` minus the umask (``0644`` under the
usual umask 022), as ``open()`` would. Failures (a folder where a file is asked, no permission, a
read-only file system, a full disk) raise :class:`~blocks.errors.OutputFileError` naming the path.
"""

from __future__ import annotations

import errno as _errno
import os
import secrets
import stat
from pathlib import Path
from typing import BinaryIO, Callable

from .errors import OutputFileError

__all__ = ["atomic_write", "ensure_folder", "output_error", "TEMP_SUFFIX"]

TEMP_SUFFIX = ".part"
"""Suffix of the temporaries of :func:`atomic_write` (their names also start with a dot)."""

_REASONS = {
    _errno.ENOSPC: ("no space is left on the device", "free some space or write somewhere else"),
    _errno.EDQUOT: ("the disk quota is exceeded", "free some space or write somewhere else"),
    _errno.EROFS: ("the file system is read-only", "write to a writable folder"),
    _errno.EACCES: ("permission denied", "write to a folder you can write to, or change its permissions"),
    _errno.EPERM: ("operation not permitted", "write to a folder you can write to, or change its permissions"),
    _errno.EISDIR: ("it is a folder", "give a file name"),
    _errno.ENOTDIR: ("a part of the path is a file, not a folder", "give a path whose folders are folders"),
    _errno.EEXIST: ("a file of that name exists and is not a folder", "give a folder name or remove the file"),
    _errno.ENAMETOOLONG: ("the name is too long", "give a shorter path"),
}


def output_error(exc: OSError, path: str | os.PathLike, what: str = "file", action: str = "write") -> OutputFileError:
    """The :class:`~blocks.errors.OutputFileError` for an ``OSError`` met while writing ``path``.

    Parameters
    ----------
    exc : OSError
        The operating system's error.
    path : str or os.PathLike
        The file or folder being written.
    what : str
        What ``path`` is, for the message (``"file"``, ``"output folder"``).
    action : str
        What was being done (``"write"``, ``"create"``).

    Returns
    -------
    OutputFileError
        With a message that says why and what to do.
    """
    reason, fix = _REASONS.get(exc.errno, (exc.strerror or str(exc), "check the path and the disk"))
    return OutputFileError(f"cannot {action} {what} '{os.fspath(path)}': {reason}; {fix}.", path=os.fspath(path),
                           errno=exc.errno)


def ensure_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """Create folder ``path`` (and its parents) if needed.

    Parameters
    ----------
    path : str or os.PathLike
        The folder.
    what : str
        What the folder is for, for the message.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputFileError
        ``path`` (or one of its parents) is a file, or the folder cannot be created or written.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputFileError(f"cannot use '{p}' as the {what}: it is a file, not a folder; give a folder name "
                              f"(it is created if missing).", path=str(p), errno=_errno.ENOTDIR)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(exc, p, what, "create") from None
    if not os.access(p, os.W_OK | os.X_OK):  # said now, not after a long run that has nowhere to go
        code = _errno.EROFS if os.statvfs(p).f_flag & os.ST_RDONLY else _errno.EACCES
        raise output_error(OSError(code, os.strerror(code)), p, what, "write into")
    return p


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """Write file ``path`` whole or not at all (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The target file; its folder is created if missing. A symbolic link is followed (the file it
        points to is replaced); an existing device or pipe (``/dev/null``) is written in place.
    write : callable
        ``write(fh)`` writes the content into the binary file object ``fh``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputFileError
        ``path`` is a folder, or its folder cannot be created or written (permission, read-only
        file system, full disk); nothing is left behind.
    """
    path = Path(path)
    target = Path(os.path.realpath(path))
    if target.is_dir():
        raise OutputFileError(f"cannot write file '{path}': it is a folder; give a file name inside it.",
                              path=str(path), errno=_errno.EISDIR)
    ensure_folder(target.parent, "folder")
    if target.exists() and not stat.S_ISREG(target.stat().st_mode):  # /dev/null, a named pipe
        try:
            with open(target, "wb") as fh:
                write(fh)
        except OSError as exc:
            raise output_error(exc, path) from None
        return path
    tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}{TEMP_SUFFIX}"
    try:
        try:
            # O_EXCL on a fresh random name; mode 0o666 lets the kernel apply the umask
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
            with os.fdopen(fd, "wb") as fh:
                write(fh)
            os.replace(tmp, target)
        except OSError as exc:
            raise output_error(exc, path) from None
    except BaseException:  # an error or Ctrl-C: no temporary is left behind
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path
