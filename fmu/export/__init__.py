"""FMU export: a symbolic model (or diagram) as a Python-free FMI 2.0 / 3.0 co-simulation FMU."""

from .export import export_fmu

__all__ = ["export_fmu"]
