"""Typed errors specific to the BFNN blocks (all subclasses of :class:`blocks.errors.BlocksError`)."""

from __future__ import annotations

from blocks.errors import BlocksError

__all__ = ["NodeCapacityError"]


class NodeCapacityError(BlocksError, RuntimeError):
    """A growing BFNN network needed a new membership node but all ``N_max`` slots are in use.

    Raised by the node-growth update with ``capacity_policy="error"`` (the
    default). Fix: a larger ``N_max``, a larger threshold ``Theta``, or
    ``capacity_policy="saturate"`` (growth stops and the ``saturated`` output
    becomes 1).

    The interpreted engine raises it from the growth update; the compiled paths, which cannot
    raise from generated code, raise it from the ``capacity`` event that stands for it. Either
    way ``parameter`` is ``"N_max"`` and ``time`` and ``result`` are attached.

    Parameters
    ----------
    message : str
        What happened and how to fix it.
    block : str, optional
        Path of the estimator block.
    port : str, optional
        Port involved (none for this error).
    parameter : str
        The parameter to change (``"N_max"``).
    """

    def __init__(self, message: str, *, block: str | None = None, port: str | None = None,
                 parameter: str | None = "N_max") -> None:
        super().__init__(message, block=block, port=port, parameter=parameter)
