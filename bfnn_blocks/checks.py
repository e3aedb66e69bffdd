"""Parameter checks used by the BFNN blocks (in the style of :func:`blocks.positive_definite`)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["diagonal_positive", "symmetric_psd"]


def diagonal_positive(value: np.ndarray) -> str | None:
    """A diagonal matrix with positive diagonal (a gain whose BLF/sign-term proof needs diagonality)."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        return "must be a square matrix"
    off = a - np.diag(np.diag(a))
    if np.any(off != 0.0):
        return "must be diagonal (the Lyapunov argument of Section III needs a diagonal gain)"
    if not np.all(np.diag(a) > 0):
        return "must be positive definite (all diagonal entries > 0)"
    return None


def symmetric_psd(value: np.ndarray) -> str | None:
    """A symmetric positive semi-definite matrix."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or not np.allclose(a, a.T, atol=1e-12 * max(1.0, np.abs(a).max())):
        return "must be a symmetric square matrix"
    lo = np.linalg.eigvalsh(a).min()
    return None if lo >= 0 else f"must be positive semi-definite (smallest eigenvalue {lo:.3g})"
