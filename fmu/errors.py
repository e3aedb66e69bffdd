"""The root of the ``fmu`` error hierarchy.

:class:`FMUError` is a :class:`blocks.errors.BlocksError` (one hierarchy for the whole
library, with the ``block``/``port``/``parameter`` attributes), defined here because
``blocks`` knows nothing of FMUs. Export errors (:mod:`fmu.export.errors`) and import errors
(:mod:`fmu.importer.errors`) derive from it.
"""

from __future__ import annotations

from blocks.errors import BlocksError

__all__ = ["FMUError"]


class FMUError(BlocksError):
    """Base class of errors about FMU files and FMU calls (export and import)."""
