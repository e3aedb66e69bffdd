"""Parameter checks for ``Block.declare_parameter(..., check=...)``: each returns None or what is wrong;
and :func:`reject_unknown`, the check of a block constructor's keywords.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from .errors import DeclarationError, suggest

__all__ = ["positive", "nonnegative", "finite", "positive_definite", "reject_unknown"]


def reject_unknown(block: Any, unknown: dict[str, Any], cls: type | None = None) -> None:
    """Raise :class:`~blocks.errors.DeclarationError` for keyword arguments a block's ``__init__`` does not take.

    Blocks collect stray keywords in ``**unknown`` instead of letting Python raise a bare
    ``TypeError``, so the error is typed, names the block, and suggests the keyword that was
    probably meant.

    Parameters
    ----------
    block : Block
        The block being constructed (its ``name`` must be set).
    unknown : dict
        The keywords ``__init__`` collected in ``**unknown``; nothing happens when empty.
    cls : type, optional
        The class whose ``__init__`` signature lists the accepted keywords (default: the block's own,
        for a subclass that forwards ``**kwargs`` to its base pass the base).

    Raises
    ------
    DeclarationError
        Naming the block, the unknown keyword(s) (``parameter`` is the first), the closest accepted
        one and all accepted keywords.

    Examples
    --------
    >>> import blocks
    >>> class Leak(blocks.Block):
    ...     def __init__(self, a=1.0, *, name=None, **unknown):
    ...         super().__init__(name)
    ...         blocks.reject_unknown(self, unknown)
    >>> Leak(b=2.0, name="leak")
    Traceback (most recent call last):
    ...
    blocks.errors.DeclarationError: Leak 'leak': unknown keyword argument 'b'. Accepted keywords: a, name
    """
    if not unknown:
        return
    init = (cls or type(block)).__init__
    accepted = [n for n, prm in inspect.signature(init).parameters.items()
                if n != "self" and prm.kind not in (prm.VAR_KEYWORD, prm.VAR_POSITIONAL)]
    bad = sorted(unknown)
    raise DeclarationError(
        f"{type(block).__name__} '{block.name}': unknown keyword argument"
        f"{'s' if len(bad) > 1 else ''} {', '.join(repr(b) for b in bad)}.{suggest(bad[0], accepted)}"
        f" Accepted keywords: {', '.join(accepted)}", block=block.name, parameter=bad[0])


def positive(value: np.ndarray) -> str | None:
    """Parameter check: every element > 0.

    Parameters
    ----------
    value : ndarray
        The parameter's value, any shape.

    Returns
    -------
    str or None
        None when the value passes, else what it must be (the block adds its name and the value).

    Examples
    --------
    >>> positive(np.array([1.0, 2.0])) is None, positive(np.array([1.0, 0.0]))
    (True, 'must be > 0')
    """
    return None if np.all(np.asarray(value) > 0) else "must be > 0"


def nonnegative(value: np.ndarray) -> str | None:
    """Parameter check: every element >= 0.

    Parameters
    ----------
    value : ndarray
        The parameter's value, any shape.

    Returns
    -------
    str or None
        None when the value passes, else what it must be (the block adds its name and the value).
    """
    return None if np.all(np.asarray(value) >= 0) else "must be >= 0"


def finite(value: np.ndarray) -> str | None:
    """Parameter check: every element finite.

    Parameters
    ----------
    value : ndarray
        The parameter's value, any shape.

    Returns
    -------
    str or None
        None when the value passes, else what it must be (the block adds its name and the value).
    """
    return None if np.all(np.isfinite(np.asarray(value, dtype=float))) else "must be finite"


def positive_definite(value: np.ndarray) -> str | None:
    """Parameter check: a symmetric positive-definite matrix (a vector means its diagonal).

    Parameters
    ----------
    value : ndarray, shape (n, n) or (n,)
        A square matrix, or the diagonal of a diagonal one.

    Returns
    -------
    str or None
        None when positive definite, else what is wrong (not square, not symmetric to
        1e-12 relative, or the smallest eigenvalue).

    Examples
    --------
    >>> positive_definite(np.array([[2.0, 1.0], [1.0, 2.0]])) is None
    True
    >>> positive_definite(np.array([[1.0, 2.0], [2.0, 1.0]]))
    'must be positive definite (smallest eigenvalue -1)'
    """
    a = np.asarray(value, dtype=float)
    if a.ndim <= 1:
        return None if np.all(a > 0) else "must be positive definite (all diagonal entries > 0)"
    if a.shape[0] != a.shape[1] or not np.allclose(a, a.T, atol=1e-12 * max(1.0, np.abs(a).max())):
        return "must be a symmetric square matrix"
    lo = np.linalg.eigvalsh(a).min()
    return None if lo > 0 else f"must be positive definite (smallest eigenvalue {lo:.3g})"
