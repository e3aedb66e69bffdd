"""Open an FMU file: check the archive, parse and validate ``modelDescription.xml``, find the binary.

Every defect is reported with a typed error from :mod:`fmu.importer.errors` that names the file and
says how to fix it, before FMPy or the shared library is touched.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import (InvalidModelDescriptionError, MissingModelDescriptionError, NoBinaryError,
                            NotAnFMUError, UnsupportedFMIVersionError, UnsupportedFMUError)

__all__ = ["FMUArchive", "open_archive", "library_suffix", "binary_folder"]

_SUPPORTED = ("2.0", "3.0")


def library_suffix() -> str:
    """Shared-library file suffix of this machine (``.so``, ``.dylib``, ``.dll``)."""
    import fmpy
    return fmpy.sharedLibraryExtension


def binary_folder(fmi_major: int) -> str:
    """The ``binaries/`` sub-folder this machine loads for FMI 2 (``linux64``) or FMI 3 (``x86_64-linux``)."""
    import fmpy
    return fmpy.platform if fmi_major == 2 else fmpy.platform_tuple


@dataclass
class FMUArchive:
    """A checked FMU file and its model description.

    Attributes
    ----------
    path : str
        Absolute path of the ``.fmu`` file.
    md : fmpy.model_description.ModelDescription
        The parsed model description.
    fmi_major : int
        2 or 3.
    kinds : tuple of str
        Interface types with a binary for this machine: ``"cs"`` and/or ``"me"``.
    """

    path: str
    md: Any
    fmi_major: int
    kinds: tuple[str, ...]
    _unzip: str | None = field(default=None, repr=False)

    def model_identifier(self, kind: str) -> str:
        """``modelIdentifier`` of interface ``kind`` (``"cs"`` or ``"me"``)."""
        return (self.md.coSimulation if kind == "cs" else self.md.modelExchange).modelIdentifier

    def extract(self) -> str:
        """Extract the FMU into a fresh temporary folder (once) and return it."""
        if self._unzip is None:
            target = tempfile.mkdtemp(prefix="fmublock_")
            with zipfile.ZipFile(self.path) as zf:
                zf.extractall(target)
            self._unzip = target
        return self._unzip

    def remove_extracted(self) -> None:
        """Delete the extraction folder (after the shared library has been unloaded)."""
        if self._unzip is not None:
            shutil.rmtree(self._unzip, ignore_errors=True)
            self._unzip = None


def open_archive(path: str | os.PathLike, *, validate: bool = True) -> FMUArchive:
    """Check ``path`` and read its model description.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.
    validate : bool
        Validate ``modelDescription.xml`` against the FMI XML schema (FMPy's validator).

    Raises
    ------
    NotAnFMUError
        The file does not exist or is not a zip archive.
    MissingModelDescriptionError
        No ``modelDescription.xml`` at the root of the archive.
    InvalidModelDescriptionError
        The XML is not well-formed, or (with ``validate``) violates the FMI schema.
    UnsupportedFMIVersionError
        ``fmiVersion`` is not 2.0 or 3.0.
    NoBinaryError
        No shared library for this machine (the message lists the platforms the FMU has and
        whether it includes sources, and how to compile them).
    """
    p = str(Path(path).resolve())
    if os.path.isdir(p):
        raise NotAnFMUError(f"'{p}' is a folder; expected an .fmu file (a zip archive). If it is an unzipped FMU, "
                            f"zip its contents (modelDescription.xml at the root) into a .fmu file.", path=p)
    if not os.path.isfile(p):
        raise NotAnFMUError(f"FMU file '{p}' does not exist; check the path.", path=p)
    if not zipfile.is_zipfile(p):
        raise NotAnFMUError(f"'{p}' is not an FMU: an FMU is a zip archive, and this file is not one. "
                            f"Check that the file was exported as an FMU and copied completely.", path=p)
    try:
        with zipfile.ZipFile(p) as zf:
            names = zf.namelist()
            if "modelDescription.xml" not in names:
                nested = [n for n in names if n.endswith("/modelDescription.xml")]
                hint = (f" It has '{nested[0]}' in a sub-folder: the FMU was zipped with its folder; zip the "
                        f"folder's contents instead.") if nested else ""
                raise MissingModelDescriptionError(
                    f"'{p}' is not a valid FMU: the archive has no modelDescription.xml at its root.{hint}", path=p)
            xml = zf.read("modelDescription.xml")
    except zipfile.BadZipFile as exc:
        raise NotAnFMUError(f"'{p}' is a damaged zip archive ({exc}); export the FMU again.", path=p) from None
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise InvalidModelDescriptionError(
            f"modelDescription.xml of '{p}' is not well-formed XML: {exc}. Fix or regenerate the FMU with its "
            f"exporting tool.", path=p, problems=[str(exc)]) from None
    version = root.get("fmiVersion")
    if root.tag != "fmiModelDescription" or version is None:
        raise InvalidModelDescriptionError(
            f"modelDescription.xml of '{p}' has no <fmiModelDescription fmiVersion=...> root element (found "
            f"<{root.tag}>); it is not an FMI model description.", path=p, problems=[f"root element {root.tag}"])
    if version not in _SUPPORTED and not version.startswith("3."):
        raise UnsupportedFMIVersionError(
            f"'{p}' is an FMI {version} FMU; fmu.FMUBlock supports FMI 2.0 and 3.0. Export the model as FMI 2.0 "
            f"or 3.0 from its tool (FMI 1.0 FMUs can be run with fmpy.simulate_fmu).", path=p, version=version)
    md = _read_model_description(p, validate)
    major = 2 if md.fmiVersion == "2.0" else 3
    kinds = _kinds_with_binary(p, md, major, names)
    return FMUArchive(p, md, major, kinds)


def _read_model_description(p: str, validate: bool) -> Any:
    st = os.stat(p)
    return _read_cached(p, st.st_mtime_ns, st.st_size, validate)


@functools.lru_cache(maxsize=32)
def _read_cached(p: str, mtime_ns: int, size: int, validate: bool) -> Any:
    """Parse (and schema-validate) once per file version: blocks only read the result."""
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError
    try:
        return read_model_description(p, validate=validate)
    except ValidationError as exc:
        problems = list(getattr(exc, "problems", []) or [str(exc)])
        shown = "\n  - ".join(problems[:8])
        raise InvalidModelDescriptionError(
            f"modelDescription.xml of '{p}' violates the FMI schema:\n  - {shown}\nFix the FMU, or pass "
            f"validate=False to fmu.FMUBlock to load it anyway.", path=p, problems=problems) from None
    except Exception as exc:  # lxml syntax errors and FMPy's own consistency checks
        raise InvalidModelDescriptionError(
            f"modelDescription.xml of '{p}' cannot be read: {exc}. Fix or regenerate the FMU.",
            path=p, problems=[str(exc)]) from None


def _kinds_with_binary(p: str, md: Any, major: int, names: list[str]) -> tuple[str, ...]:
    folder = binary_folder(major)
    suffix = library_suffix()
    declared = [(k, iface) for k, iface in (("cs", md.coSimulation), ("me", md.modelExchange)) if iface is not None]
    if not declared:
        raise UnsupportedFMUError(f"'{p}' declares neither co-simulation nor model exchange (an FMI 3 scheduled "
                                  f"execution FMU is imported with fmu.ScheduledFMUBlock(path, ticks=...)).", path=p)
    kinds = tuple(k for k, iface in declared if f"binaries/{folder}/{iface.modelIdentifier}{suffix}" in names)
    if kinds:
        return kinds
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                        and n.split("/")[1]})
    has_sources = any(n.startswith("sources/") and n.endswith((".c", ".cpp")) for n in names)
    have = ", ".join(platforms) if platforms else "none"
    ident = declared[0][1].modelIdentifier
    if has_sources:
        fix = (f"It includes C sources: compile them for this machine with `fmpy compile {Path(p).name}` (adds "
               f"binaries/{folder}/ to the file in place) or fmpy.build.build_platform_binary(<unzipped folder>).")
    else:
        fix = "It includes no sources: ask the FMU's supplier for a build for this platform or a source FMU."
    raise NoBinaryError(f"'{p}' has no binary for this platform: it needs binaries/{folder}/{ident}{suffix}, "
                        f"and the FMU has binaries for: {have}. {fix}", path=p, platform=folder,
                        platforms=platforms, has_sources=has_sources)
