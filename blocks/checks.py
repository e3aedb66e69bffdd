"""Parameter checks for ``Block.declare_parameter(..., check=...)``: each returns None or what is wrong."""

from __future__ import annotations

import numpy as np

__all__ = ["positive", "nonnegative", "finite", "positive_definite"]


def positive(value: np.ndarray) -> str | None:
    """Parameter check: every element > 0."""
    return None if np.all(np.asarray(value) > 0) else "must be > 0"


def nonnegative(value: np.ndarray) -> str | None:
    """Parameter check: every element >= 0."""
    return None if np.all(np.asarray(value) >= 0) else "must be >= 0"


def finite(value: np.ndarray) -> str | None:
    """Parameter check: every element finite."""
    return None if np.all(np.isfinite(np.asarray(value, dtype=float))) else "must be finite"


def positive_definite(value: np.ndarray) -> str | None:
    """Parameter check: a symmetric positive-definite matrix (a vector means its diagonal)."""
    a = np.asarray(value, dtype=float)
    if a.ndim <= 1:
        return None if np.all(a > 0) else "must be positive definite (all diagonal entries > 0)"
    if a.shape[0] != a.shape[1] or not np.allclose(a, a.T, atol=1e-12 * max(1.0, np.abs(a).max())):
        return "must be a symmetric square matrix"
    lo = np.linalg.eigvalsh(a).min()
    return None if lo > 0 else f"must be positive definite (smallest eigenvalue {lo:.3g})"
