"""A memoryless block wrapping a user callable: ``y = fn(u0, u1, ...)``."""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping, Sequence

from ..block import ALL, Block, LocalContext
from ..errors import DeclarationError
from ._common import (accepts_keyword, block_shape, check_call_signature, fix_result_shape, lift, numeric,
                      shapes_argument, variadic_names)

__all__ = ["Function"]


class Function(Block):
    """A user function of the inputs, ``y = fn([t,] u0, u1, ..., **params)``, without state.

    Symbolic capability follows the rule of :class:`~blocks.library.FromFunction`: the block
    is symbolic-capable when ``fn`` has a parameter explicitly named ``xp`` (it is then
    called with ``xp=`` the array namespace and must write its math with it); otherwise it
    is numeric-only, unless ``symbolic=True`` vouches that ``fn`` uses only operators that
    also work on CasADi symbols (``+ - * / @ **``, indexing).

    Parameters
    ----------
    fn : callable
        Called with the input values as positional arguments in port order (vectors are
        ``(n,)`` arrays on numpy and ``(n, 1)`` columns on CasADi), preceded by ``t`` [s]
        if ``time=True``, followed by ``params`` as keywords and ``xp=`` if accepted.
        Returns an array_like of shape ``output_shape``. Must be pure.
    input_shapes : int, sequence of shapes or mapping of str to shape, default ()
        A sequence gives inputs ``u0, u1, ...`` (one input is named ``u``); an int entry
        ``n`` means ``(n,)`` and ``()`` a scalar. An int ``k`` alone means ``k`` scalar
        inputs. A mapping names the inputs itself. An empty sequence makes a block
        without inputs.
    output_shape : int or tuple of int, default ()
        Shape of ``y``.
    feedthrough : bool, str or iterable of str, default True
        Inputs ``y`` depends on directly: ``True`` (all, the safe default), ``False`` (none)
        or input names. The block has no state, so an input left out of ``feedthrough``
        must not influence ``y``: the simulator may compute ``y`` before that input is
        known (it is then passed as ``None``). Declare it exactly, since algebraic loops
        are found from it.
    time : bool, default False
        Pass the time ``t`` [s] as the first positional argument.
    params : mapping of str to array_like, optional
        Extra keyword arguments of ``fn``, declared as block parameters (so they live in
        the context and can be swept).
    symbolic : bool, optional
        Override the ``xp`` detection.
    name : str, optional
        Block name.

    Ports: inputs : as given by ``input_shapes``; y : output, ``output_shape``; Sample time: inherited.
    """

    def __init__(self, fn: Callable[..., Any], input_shapes: int | Sequence[Any] | Mapping[str, Any] = (),
                 output_shape: Any = (), feedthrough: bool | str | Iterable[str] = True, *, time: bool = False,
                 params: Mapping[str, Any] | None = None, symbolic: bool | None = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        if not callable(fn):
            raise DeclarationError(f"Function '{self.name}': fn must be callable, got {fn!r}", block=self.name)
        self._fn = fn
        if isinstance(input_shapes, Mapping):
            ports = {str(k): block_shape(self, v, f"input_shapes[{k!r}]") for k, v in input_shapes.items()}
        else:
            shapes = shapes_argument(self, input_shapes, "input_shapes", allow_empty=True)
            ports = dict(zip(variadic_names("u", len(shapes)), shapes))
        for pname, shp in ports.items():
            self.declare_input(pname, shp)
        self._inputs_order = tuple(ports)
        self._time = bool(time)
        self._param_names = tuple(params or {})
        for pname in self._param_names:
            self.declare_parameter(pname, numeric(self, pname, params[pname]))  # type: ignore[index]
        self._pass_xp = accepts_keyword(fn, "xp")
        keywords = list(self._param_names) + (["xp"] if self._pass_xp else [])
        positional = ["t"] * self._time + list(self._inputs_order)
        try:
            check_call_signature(self, fn, len(positional), keywords, ", ".join(positional))
        except DeclarationError as exc:
            raise DeclarationError(f"{exc}. input_shapes declares the inputs fn is called with, {len(self._inputs_order)} "
                                   f"here ({', '.join(self._inputs_order) or 'none'}): e.g. input_shapes=[()] for one "
                                   f"scalar input u, input_shapes=[3] for one (3,) vector, input_shapes=[(), 2] for "
                                   f"inputs u0 (scalar) and u1 (2,)", block=self.name) from None
        self.symbolic = self._pass_xp if symbolic is None else bool(symbolic)
        self._shape = block_shape(self, output_shape, "output_shape")
        self.declare_output("y", self._shape, self.calc_y, feedthrough=_feedthrough(self, feedthrough))

    def calc_y(self, ctx: LocalContext) -> Any:
        u = ctx.u
        args = [u.get(n) for n in self._inputs_order]
        if self._time:
            args.insert(0, ctx.t)
        kw = {n: ctx.p[n] for n in self._param_names}
        if self._pass_xp:
            kw["xp"] = ctx.xp
        value = self._fn(*args, **kw)
        return fix_result_shape(self, lift(ctx.xp, value), self._shape, "fn")


def _feedthrough(block: Block, feedthrough: Any) -> Any:
    if feedthrough is True or feedthrough == ALL:
        return ALL
    if feedthrough is False or feedthrough is None:
        return ()
    if isinstance(feedthrough, str):
        return (feedthrough,)
    try:
        return tuple(feedthrough)
    except TypeError:
        raise DeclarationError(f"Function '{block.name}': feedthrough must be True, False or input names, "
                               f"got {feedthrough!r}", block=block.name) from None
