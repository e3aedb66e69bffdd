"""Helpers shared by the library blocks: argument checks, shapes, and CasADi lifting.

Nothing here is public API; the blocks in the sibling modules are.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any, Callable, Iterable, Mapping, NamedTuple, Sequence

import numpy as np

from ..backend import is_symbolic
from ..block import Block, as_shape
from ..checks import Relation, ordered
from ..errors import DeclarationError, ParameterError, plain, suggest

try:
    import casadi as ca
except ImportError:  # pragma: no cover
    ca = None

Shape = tuple[int, ...]


def block_shape(block: Block, shape: Any, what: str = "shape") -> Shape:
    """Normalise a shape argument; the library supports scalars, vectors and matrices (ndim <= 2)."""
    try:
        shp = as_shape(shape)
    except (TypeError, ValueError, DeclarationError):
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be an int or a tuple of "
                               f"non-negative ints, got {shape!r}", block=block.name) from None
    if len(shp) > 2:
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} {shp} has more than 2 dimensions; "
                               "the CasADi backend holds scalars, vectors and matrices only", block=block.name)
    return shp


def numeric(block: Block, name: str, value: Any) -> np.ndarray:
    """``value`` as a finite float array, or :class:`ParameterError` naming ``name``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be numeric, got {value!r}",
                             block=block.name, parameter=name) from None
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be finite, got {plain(value)}",
                             block=block.name, parameter=name)
    return arr


def broadcast_values(block: Block, values: dict[str, Any], shape: Any = None) -> tuple[Shape, dict[str, np.ndarray]]:
    """Broadcast named numeric arguments to one shape (``shape`` if given, else their common shape).

    Returns the shape and the arguments as float arrays of exactly that shape, so each
    element becomes its own entry of the declared parameter (sweepable element-wise).
    """
    arrays = {k: numeric(block, k, v) for k, v in values.items()}
    if shape is None:
        try:
            shp = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        except ValueError:
            desc = ", ".join(f"{k} {a.shape}" for k, a in arrays.items())
            raise ParameterError(f"{type(block).__name__} '{block.name}': argument shapes do not broadcast: {desc}",
                                 block=block.name, parameter=next(iter(arrays))) from None
        shp = block_shape(block, shp)
    else:
        shp = block_shape(block, shape)
    out = {}
    for k, a in arrays.items():
        try:
            out[k] = np.array(np.broadcast_to(a, shp), dtype=float)
        except ValueError:
            raise ParameterError(f"{type(block).__name__} '{block.name}': {k} of shape {a.shape} does not fit "
                                 f"the block shape {shp}", block=block.name, parameter=k) from None
    return shp, out


def casadi_shape(shape: Shape) -> tuple[int, int]:
    """The CasADi (rows, cols) of a numpy shape: scalars are 1x1, vectors are columns."""
    if len(shape) == 0:
        return (1, 1)
    if len(shape) == 1:
        return (shape[0], 1)
    return (shape[0], shape[1])


def lift(xp: Any, value: Any) -> Any:
    """On the CasADi backend turn a numeric value into a ``casadi.DM`` (vectors as columns).

    Library functions whose result is built from parameters alone (``Constant``) return
    a CasADi type on the symbolic path whatever the engine passes as parameter values.
    """
    if not xp.symbolic or is_symbolic(value) or isinstance(value, ca.DM):
        return value
    return ca.DM(np.asarray(value, dtype=float))


def element_indices(shape: Shape) -> list[tuple[str, Any]]:
    """``(label, index)`` pairs addressing each element of a value of ``shape`` on both backends.

    A scalar has the single pair ``("", None)``; a vector ``("[i]", i)``; a matrix
    ``("[i,j]", (i, j))``. ``u[i]`` on a CasADi column and ``u[i, j]`` on a CasADi matrix
    address the same element as on the numpy array.
    """
    if len(shape) == 0:
        return [("", None)]
    if len(shape) == 1:
        return [(f"[{i}]", i) for i in range(shape[0])]
    return [(f"[{i},{j}]", (i, j)) for i in range(shape[0]) for j in range(shape[1])]


def pick(value: Any, index: Any) -> Any:
    """Element ``index`` (from :func:`element_indices`) of ``value``."""
    return value if index is None else value[index]


def accepts_keyword(fn: Callable, keyword: str) -> bool:
    """True if ``fn`` has a parameter explicitly named ``keyword`` that can be passed by keyword.

    A bare ``**kwargs`` does not count: passing ``xp`` to such a callable would silently
    declare it symbolic-capable.
    """
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    prm = params.get(keyword)
    return prm is not None and prm.kind in (prm.POSITIONAL_OR_KEYWORD, prm.KEYWORD_ONLY)


def check_call_signature(block: Block, fn: Callable, n_positional: int, keywords: Iterable[str],
                         what: str) -> None:
    """Raise :class:`DeclarationError` now if ``fn`` cannot be called as the block will call it.

    Callables without an inspectable signature (some builtins) are accepted unchecked.
    """
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return
    kws = list(keywords)
    try:
        sig.bind(*range(n_positional), **{k: None for k in kws})
    except TypeError as exc:
        call = ", ".join([what] + [f"{k}=..." for k in kws]) if what else ", ".join(f"{k}=..." for k in kws)
        raise DeclarationError(f"{type(block).__name__} '{block.name}': the callable {getattr(fn, '__name__', fn)!r}"
                               f"{sig} cannot be called as fn({call}): {exc}", block=block.name) from None


def fix_result_shape(block: Block, value: Any, shape: Shape, what: str) -> Any:
    """Reshape a callable's result to the declared ``shape`` (numpy) or check its size (CasADi)."""
    if is_symbolic(value) or (ca is not None and isinstance(value, ca.DM)):
        want = casadi_shape(shape)
        if value.shape == want:
            return value
        if value.numel() == want[0] * want[1] and (value.shape[1] == 1 or value.shape[0] == 1):
            return ca.reshape(value, *want)
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} returned a CasADi value of shape "
                               f"{value.shape}, the declared shape is {shape}", block=block.name)
    arr = np.asarray(value, dtype=float)
    if arr.shape == shape:
        return arr
    if arr.size == int(np.prod(shape)) and (arr.ndim <= 1 or len(shape) <= 1):
        return arr.reshape(shape)
    raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} returned shape {arr.shape}, "
                           f"the declared shape is {shape}", block=block.name)


def variadic_names(prefix: str, count: int) -> list[str]:
    """Port names of a variadic block: ``u0, u1, ...``, or just ``u`` when there is one port.

    The one-port case follows the library rule that single-input/single-output
    blocks name their ports ``u`` and ``y``.
    """
    return [prefix] if count == 1 else [f"{prefix}{i}" for i in range(count)]


def shapes_argument(block: Block, shapes: int | Sequence[Any], what: str, allow_empty: bool = False) -> list[Shape]:
    """A list of port shapes from ``k`` (k scalars) or a sequence of shapes (an int n means ``(n,)``)."""
    if isinstance(shapes, (int, np.integer)) and not isinstance(shapes, bool):
        if shapes < 1:
            raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be >= 1, got {shapes}",
                                   block=block.name)
        return [()] * int(shapes)
    if isinstance(shapes, (str, bytes)) or not isinstance(shapes, Sequence) or (len(shapes) == 0 and not allow_empty):
        raise DeclarationError(f"{type(block).__name__} '{block.name}': {what} must be a count or a non-empty "
                               f"sequence of shapes, got {shapes!r}", block=block.name)
    return [block_shape(block, s, f"{what}[{i}]") for i, s in enumerate(shapes)]


def floor(xp: Any, value: Any) -> Any:
    """``floor`` on both backends (the namespace has none)."""
    return ca.floor(value) if xp.symbolic else np.floor(value)


def fmod(xp: Any, a: Any, b: Any) -> Any:
    """C's ``fmod`` (exact, the sign of ``a``) on both backends."""
    return ca.fmod(a, b) if xp.symbolic else np.fmod(a, b)


def scalar(block: Block, name: str, value: Any, check: Callable[[np.ndarray], str | None] | None = None) -> float:
    """A finite float argument (a time, a period, a threshold) passing ``check``, or :class:`ParameterError` naming it.

    For arguments that fix the block's structure (a sample period) and so are checked before they
    are declared; the message is the check's, as for a declared parameter.
    """
    arr = numeric(block, name, value)
    if arr.shape != ():
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be a scalar, got shape {arr.shape}",
                             block=block.name, parameter=name)
    msg = check(arr) if check is not None else None
    if msg:
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} {msg}, got {plain(value)}",
                             block=block.name, parameter=name)
    return float(arr)


class Param(NamedTuple):
    """A parameter of a :class:`FeedthroughBlock`: its value, a line saying what it is, its check.

    Parameters
    ----------
    value : array_like
        The value given to the constructor (broadcast with the block's other parameters).
    doc : str
        What it is, with its unit.
    check : callable or Relation, optional
        As for :meth:`blocks.Block.declare_parameter`.
    scalar : bool, default False
        A scalar of its own (a time, a period), not broadcast to the block's shape.
    """

    value: Any
    doc: str = ""
    check: Callable[[np.ndarray], str | None] | Relation | None = None
    scalar: bool = False


def limit_parameters(lower: Any, upper: Any, what: str = "limit") -> dict[str, Param]:
    """``lower`` and ``upper`` as parameters (each left out when None), ``upper`` checked ``>= lower``."""
    limits = {k: Param(v, f"{k} {what}") for k, v in (("lower", lower), ("upper", upper)) if v is not None}
    if len(limits) == 2:
        limits["upper"] = limits["upper"]._replace(check=ordered("lower", "upper"))
    return limits


def clip(xp: Any, value: Any, p: Mapping[str, Any], lower: bool, upper: bool) -> Any:
    """``value`` clipped to the parameters ``p["lower"]`` and ``p["upper"]`` where the block has them."""
    if lower:
        value = xp.maximum(value, p["lower"])
    if upper:
        value = xp.minimum(value, p["upper"])
    return value


def shape_is_open(shape: Any, values: Mapping[str, Any]) -> bool:
    """True when neither ``shape`` nor a value fixes the block's shape (it then comes from the wiring)."""
    given = [v if isinstance(v, Param) else Param(v) for v in values.values()]
    return shape is None and all(np.ndim(v.value) == 0 for v in given if not v.scalar)


def declare_shaped(block: Block, shape: Any, parameters: Mapping[str, Any], inputs: Sequence[str] = ("u",)) -> Shape:
    """Declare ``parameters`` broadcast to one shape, then the ``inputs`` of that shape; return the shape.

    The shape is ``shape``, else the broadcast shape of the values; each value is a
    :class:`~blocks.library.feedthrough.Param` (value, doc, check, scalar) or a plain value. The
    ``scalar`` ones (a time, a period) are declared first, as scalars. When :func:`shape_is_open`,
    the caller declares its outputs and then ``declare_inferred_shape``.
    """
    given = {k: v if isinstance(v, Param) else Param(v) for k, v in parameters.items()}
    for k, v in given.items():
        if v.scalar:
            block.declare_parameter(k, scalar(block, k, v.value), check=v.check, doc=v.doc)
    values = {k: v.value for k, v in given.items() if not v.scalar}
    shp, arrays = broadcast_values(block, values, shape) if values else (block_shape(block, () if shape is None
                                                                                        else shape), {})
    for k, v in arrays.items():
        block.declare_parameter(k, v, check=given[k].check, doc=given[k].doc)
    for n in inputs:
        block.declare_input(n, shp)
    return shp


def parameter_value(pname: str) -> Callable[[dict[str, np.ndarray]], np.ndarray]:
    """``initial(p) = p[pname]``: an initial state that follows a parameter (a partial, not a closure: diagrams pickle)."""
    return functools.partial(_parameter_value, pname)


def _parameter_value(pname: str, p: dict[str, np.ndarray]) -> np.ndarray:
    return p[pname]


def declare_shaped_state(block: Block, shape: Any, parameters: Mapping[str, Any], calc: Callable[..., Any],
                         feedthrough: Any = "all") -> Shape:
    """An element-wise block with a continuous state: ``u``, state and ``y`` of one shape, state from ``x0``.

    Declares ``parameters`` (they include ``x0``) and ``u`` with :func:`declare_shaped`, the
    state initialised from parameter ``x0``, the output ``y = calc(ctx)`` and the inferred shape
    when it is open. Returns the shape.
    """
    shp = declare_shaped(block, shape, parameters)
    block.declare_state(shp, initial=parameter_value("x0"))
    block.declare_output("y", shp, calc, feedthrough=feedthrough)
    if shape_is_open(shape, parameters):
        block.declare_inferred_shape()
    return shp


def vector_argument(block: Block, name: str, value: Any) -> np.ndarray:
    """A non-empty 1-D float array (coefficients, a cycle of values), or :class:`ParameterError` naming ``name``."""
    arr = numeric(block, name, value)
    if arr.ndim != 1 or arr.size == 0:
        raise ParameterError(f"{type(block).__name__} '{block.name}': {name} must be a non-empty 1-D sequence, got "
                             f"shape {arr.shape}", block=block.name, parameter=name)
    return arr
