"""Parameter checks for ``Block.declare_parameter(..., check=...)``, and the check of a constructor's keywords.

A *value check* (:func:`positive`, :func:`nonnegative`, :func:`integer`, :func:`at_least`,
:func:`in_range`, ...) is ``check(value) -> None or what the value must be``; the block adds its
name, the parameter's and the value to make the message. A *relation* (:func:`ordered`) checks
several parameters of one block together (``lower <= upper``); it is declared on the last of them
and run whenever one of them changes. :func:`all_of` joins checks.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .errors import DeclarationError, suggest

__all__ = ["positive", "nonnegative", "negative", "finite", "positive_definite", "integer", "at_least", "in_range", "ordered",
           "all_of", "Relation", "Ordered", "AtLeast", "InRange", "AllOf", "reject_unknown", "unknown_keyword_error"]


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
    if unknown:
        raise unknown_keyword_error(type(block).__name__, block.name, sorted(unknown), (cls or type(block)).__init__)


def unknown_keyword_error(cls_name: str, block_name: str, bad: list[str], init: Any) -> DeclarationError:
    """The error for keywords ``bad`` that ``init`` does not take (the closest accepted one suggested).

    Parameters
    ----------
    cls_name, block_name : str
        The block's class and name, for the message.
    bad : list of str
        The keywords refused.
    init : callable
        The constructor whose signature lists the accepted keywords.

    Returns
    -------
    DeclarationError
        Naming the block, the keyword(s) (``parameter`` is the first) and every accepted keyword.
    """
    accepted = [n for n, prm in inspect.signature(init).parameters.items()
                if n != "self" and not n.startswith("_") and prm.kind not in (prm.VAR_KEYWORD, prm.VAR_POSITIONAL)]
    return DeclarationError(
        f"{cls_name} '{block_name}': unknown keyword argument"
        f"{'s' if len(bad) > 1 else ''} {', '.join(repr(b) for b in bad)}.{suggest(bad[0], accepted)}"
        f" Accepted keywords: {', '.join(accepted)}", block=block_name, parameter=bad[0])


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


def negative(value: np.ndarray) -> str | None:
    """Parameter check: every element < 0.

    Parameters
    ----------
    value : ndarray
        The parameter's value, any shape.

    Returns
    -------
    str or None
        None when the value passes, else what it must be.
    """
    return None if np.all(np.asarray(value) < 0) else "must be < 0"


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


def integer(value: np.ndarray) -> str | None:
    """Parameter check: every element a whole number (a count, a seed, a number of samples).

    Parameters
    ----------
    value : ndarray
        The parameter's value, any shape.

    Returns
    -------
    str or None
        None when the value passes, else what it must be.

    Examples
    --------
    >>> integer(np.array(3.0)) is None, integer(np.array(2.5))
    (True, 'must be a whole number')
    """
    v = np.asarray(value, dtype=float)
    return None if np.all(v == np.round(v)) else "must be a whole number"


def at_least(bound: float) -> "AtLeast":
    """Parameter check: every element ``>= bound``.

    Parameters
    ----------
    bound : float
        The smallest value allowed.

    Returns
    -------
    AtLeast
        The check, ``check(value) -> None or message``.

    Examples
    --------
    >>> at_least(1)(np.array(0.0))
    'must be >= 1'
    """
    return AtLeast(float(bound))


@dataclass(frozen=True)
class AtLeast:
    """The check of :func:`at_least` (a class, not a closure: diagrams pickle)."""

    bound: float

    def __call__(self, value: np.ndarray) -> str | None:
        return None if np.all(np.asarray(value) >= self.bound) else f"must be >= {self.bound:g}"


def in_range(low: float, high: float, *, low_open: bool = False, high_open: bool = False) -> "InRange":
    """Parameter check: every element in the interval from ``low`` to ``high``.

    Parameters
    ----------
    low, high : float
        The ends of the interval.
    low_open, high_open : bool, default False
        Exclude that end.

    Returns
    -------
    InRange
        The check, ``check(value) -> None or message`` (the message writes the interval).

    Examples
    --------
    >>> in_range(0, 1, low_open=True)(np.array(0.0))
    'must be in (0, 1]'
    """
    return InRange(float(low), float(high), low_open, high_open)


@dataclass(frozen=True)
class InRange:
    """The check of :func:`in_range`."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def __call__(self, value: np.ndarray) -> str | None:
        v = np.asarray(value)
        ok = (v > self.low if self.low_open else v >= self.low) & (v < self.high if self.high_open else v <= self.high)
        if np.all(ok):
            return None
        return (f"must be in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                f"{')' if self.high_open else ']'}")


def all_of(*checks: Callable[[np.ndarray], str | None]) -> "AllOf":
    """Parameter check: every one of ``checks`` (the first failure's message).

    Parameters
    ----------
    *checks : callable
        Value checks.

    Returns
    -------
    AllOf
        The joined check.

    Examples
    --------
    >>> all_of(nonnegative, integer)(np.array(1.5))
    'must be a whole number'
    """
    return AllOf(tuple(checks))


@dataclass(frozen=True)
class AllOf:
    """The check of :func:`all_of`."""

    checks: tuple[Callable[[np.ndarray], str | None], ...]

    def __call__(self, value: np.ndarray) -> str | None:
        for c in self.checks:
            msg = c(value)
            if msg:
                return msg
        return None


class Relation:
    """A check of several parameters of one block together (see :func:`ordered`).

    Subclasses set ``names`` (the parameters it reads) and write :meth:`test` on their values.
    """

    names: tuple[str, ...] = ()

    def __call__(self, p: dict[str, np.ndarray]) -> str | None:
        """The message of a failure for the parameter values ``p`` (None when they pass or one is absent).

        Parameters
        ----------
        p : dict of str to ndarray
            Parameter values by name.
        """
        if any(n not in p for n in self.names):
            return None
        return self.test(*(np.asarray(p[n], dtype=float) for n in self.names))

    def test(self, *values: np.ndarray) -> str | None:
        """None, or what is wrong with ``values`` (in the order of ``names``)."""
        raise NotImplementedError


def ordered(*names: str, strict: bool = False) -> "Ordered":
    """Relation check: the parameters ``names`` are in order element-wise, ``lower <= upper``.

    Declare it on the last of them: ``declare_parameter("upper", upper, check=ordered("lower",
    "upper"))``. An absent parameter (a one-sided limit) passes.

    Parameters
    ----------
    *names : str
        Parameter names, smallest first.
    strict : bool, default False
        Require ``<`` instead of ``<=``.

    Returns
    -------
    Ordered
        The check.

    Examples
    --------
    >>> ordered("lower", "upper")({"lower": np.array([0.0, 2.0]), "upper": np.array([1.0, 1.0])})
    'lower must be <= upper element-wise, but lower[1] = 2 > upper[1] = 1'
    """
    return Ordered(tuple(names), strict)


@dataclass(frozen=True)
class Ordered(Relation):
    """The relation of :func:`ordered`."""

    names: tuple[str, ...]
    strict: bool = False

    def test(self, *values: np.ndarray) -> str | None:
        op, bad_op = ("<", ">=") if self.strict else ("<=", ">")
        for (a, va), (b, vb) in zip(zip(self.names, values), zip(self.names[1:], values[1:])):
            shape = np.broadcast_shapes(va.shape, vb.shape)
            x, y = np.broadcast_to(va, shape), np.broadcast_to(vb, shape)
            bad = np.argwhere(np.atleast_1d(x >= y if self.strict else x > y))
            if bad.size:
                idx = tuple(int(i) for i in bad[0]) if shape else ()
                at = f"[{', '.join(map(str, idx))}]" if shape else ""
                return (f"{a} must be {op} {b}{' element-wise' if shape else ''}, but {a}{at} = {x[idx]:g} "
                        f"{bad_op} {b}{at} = {y[idx]:g}")
        return None
