"""Unknown keywords of a function as a typed error: the decorator of the public entry points.

Python's own ``TypeError: got an unexpected keyword argument`` names no alternative; the entry
points (``simulate``, ``linearize``, ``trim``, the frequency responses, the stability checks) are
wrapped so a misspelt keyword is a :class:`~blocks.errors.UnknownKeywordError` that names the
closest keyword and lists them all. (A block constructor's keywords are checked by
:func:`blocks.checks.reject_unknown`, which names the block.)
"""

from __future__ import annotations

import functools
import inspect
from typing import Any, Callable

from .errors import UnknownKeywordError, suggest

__all__ = ["reject_unknown_keywords"]


def reject_unknown_keywords(fn: Callable[..., Any] | None = None, *,
                            meaning: Callable[[str], str] | None = None) -> Any:
    """Decorate ``fn`` so that an unknown keyword raises :class:`~blocks.errors.UnknownKeywordError`.

    Parameters
    ----------
    fn : callable
        The function; its keyword and positional-or-keyword parameters are the known keywords.
    meaning : callable, optional
        ``meaning(key)`` -> a hint for a name other tools use (``" Did you mean 'solver'?"``), or
        ``""`` to fall back on the closest known keyword.

    Examples
    --------
    >>> @reject_unknown_keywords
    ... def f(*, rtol=1e-6):
    ...     return rtol
    >>> f(rtoll=1.0)
    Traceback (most recent call last):
    ...
    blocks.errors.UnknownKeywordError: f() has no keyword 'rtoll' Did you mean 'rtol'? (keywords: rtol)
    """
    if fn is None:
        return functools.partial(reject_unknown_keywords, meaning=meaning)
    known = [n for n, p in inspect.signature(fn).parameters.items()
             if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        for key in kwargs:
            if key not in known:
                hint = (meaning(key) if meaning is not None else "") or suggest(key, known)
                raise UnknownKeywordError(f"{fn.__name__}() has no keyword '{key}'" + hint
                                          + f" (keywords: {', '.join(known)})", keyword=key)
        return fn(*args, **kwargs)
    return wrapper
