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
    """
