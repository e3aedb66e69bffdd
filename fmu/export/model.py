"""The symbolic model that :func:`fmu.export_fmu` turns into an FMU.

A :class:`SymbolicModel` is an explicit ODE with an output map,

    xdot = f(t, x, u, p),    y = g(t, x, u, p),

given as two CasADi Functions on flat column vectors, plus one variable table per
vector (names, start values, units, descriptions). The same table generates the
``modelDescription.xml`` and the C defaults, so the two cannot disagree.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Literal, Sequence

import casadi
import numpy as np

from blocks.errors import ParameterError

from .errors import InvalidModelError

__all__ = ["Variable", "Parameter", "SymbolicModel", "is_structured_name", "to_structured_name",
           "RESERVED_NAMES"]

#: Names the exporter itself uses for the independent variable and the solver parameters.
RESERVED_NAMES = frozenset({"time", "fixedInternalStepSize", "maxInternalStepSize", "relativeTolerance",
                            "absoluteTolerance"})

_BNAME = r"(?:[A-Za-z_][A-Za-z0-9_]*|'(?:[A-Za-z0-9_!#$%&()*+,\-./:;<=>?@\[\]^{}|~ ]|\\['\"?\\abfnrtv])+')"
_INDICES = r"(?:\[[0-9]+(?:,[0-9]+)*\])"
_IDENT = rf"{_BNAME}{_INDICES}?(?:\.{_BNAME}{_INDICES}?)*"
_STRUCTURED = re.compile(rf"^(?:{_IDENT}|der\({_IDENT}(?:,[0-9]+)?\))$")
_C_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


def is_structured_name(name: str) -> bool:
    """Whether ``name`` is legal under FMI's ``variableNamingConvention="structured"``.

    Examples of legal names: ``"q"``, ``"arm.q[0]"``, ``"ctrl.K[0,1]"``, ``"der(arm.q[0])"``.
    """
    return bool(_STRUCTURED.match(name))


def to_structured_name(name: str) -> str:
    """Map a flat element name (e.g. ``"arm.q[0]"``, ``"sum 1.y"``) to a legal structured name.

    Legal names are kept as they are. Otherwise every character outside
    ``[A-Za-z0-9_.[],]`` becomes ``_`` and a path component that starts with a
    digit gets a ``_`` prefix.

    Parameters
    ----------
    name : str
        A flat element name: a port or parameter path, with ``[i]`` or ``[i,j]`` indices.

    Returns
    -------
    str
        A name :func:`is_structured_name` accepts.

    Examples
    --------
    >>> to_structured_name("arm.q[0]"), to_structured_name("sum 1.y"), to_structured_name("2nd.y")
    ('arm.q[0]', 'sum_1.y', '_2nd.y')
    """
    if is_structured_name(name) and not name.startswith("der("):
        return name
    cleaned = re.sub(r"[^A-Za-z0-9_.\[\],]", "_", name)
    parts = []
    for part in cleaned.split("."):
        if not part or not (part[0].isalpha() or part[0] == "_"):
            part = "_" + part
        parts.append(part)
    candidate = ".".join(parts)
    if not is_structured_name(candidate):
        candidate = re.sub(r"[^A-Za-z0-9_]", "_", name)
        if not (candidate[:1].isalpha() or candidate[:1] == "_"):
            candidate = "_" + candidate
    return candidate


@dataclass(frozen=True)
class Variable:
    """One scalar FMU variable (a state, an input or an output).

    Parameters
    ----------
    name : str
        Structured FMI name, e.g. ``"q[0]"`` or ``"arm.q[0]"``.
    start : float
        Start value (states: initial state; inputs: value until set). Ignored for outputs,
        which are calculated.
    unit : str
        Unit string, e.g. ``"rad"``, ``"N.m"``; ``""`` for none.
    description : str
        Free text shown by FMU tools.
    """

    name: str
    start: float = 0.0
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Parameter(Variable):
    """One scalar FMU parameter.

    Parameters
    ----------
    name : str
        Structured FMI name, e.g. ``"arm.m1"`` or ``"ctrl.K[0,1]"``.
    start : float
        Value the FMU starts with (the block's default).
    unit : str
        Unit string, e.g. ``"kg"``; ``""`` for none.
    description : str
        Free text shown by FMU tools (the block's parameter ``doc``).
    variability : {"tunable", "fixed"}
        ``"tunable"`` parameters may be changed between communication steps;
        ``"fixed"`` ones only before initialization ends.
    check : {"", "positive", "nonnegative"}
        Range the FMU enforces when the parameter is set (``fmi2SetReal`` / ``fmi3SetFloat64``
        return Error with a log message naming it); ``""`` for none. Finiteness is always enforced.
    """

    variability: Literal["fixed", "tunable"] = "tunable"
    check: Literal["", "positive", "nonnegative"] = ""


#: Element-wise checks an exported FMU can enforce, and the comparison each one means.
ELEMENT_CHECKS = {"": None, "positive": "> 0", "nonnegative": ">= 0"}


def _coerce(items: Iterable[Any] | None, cls: type, role: str, block: str) -> tuple:
    out = []
    for item in items or ():
        if isinstance(item, cls):
            out.append(item)
        elif isinstance(item, str):
            out.append(cls(item))
        elif isinstance(item, dict):
            out.append(cls(**item))
        elif isinstance(item, (tuple, list)):
            out.append(cls(*item))
        else:
            raise InvalidModelError(
                f"{role} entry {item!r} of model '{block}' is not a {cls.__name__}, a name, a dict "
                f"or a tuple (name, start, unit, description).", block=block)
    return tuple(out)


def _reject_discrete_parts(fz: Any, name: str) -> None:
    """Events with a reset map or a terminal flag cannot be exported (periodic updates can)."""
    for path, ev, _ in list(getattr(fz, "guards", None) or []):
        if ev is None or getattr(ev, "reset", None) is not None or getattr(ev, "terminal", False):
            what = ("a reset map" if getattr(ev, "reset", None) is not None
                    else "a terminal flag" if getattr(ev, "terminal", False) else "no event declaration")
            raise InvalidModelError(
                f"Fused model '{name}': event '{getattr(ev, 'name', '?')}' of block '{path}' has {what}; an "
                f"exported FMU takes witness events only (zero crossings that change nothing). Export the "
                f"continuous part only, or replace that block.", block=str(path))


def _as_four_argument(fun: Any, which: str, name: str, discrete: Sequence[str] = ()) -> casadi.Function:
    """``fun`` as a Function of (t, x, u, p); a (t, x, z, u, p) one needs an empty z."""
    if not isinstance(fun, casadi.Function) or fun.n_in() != 5:
        return fun
    nz = fun.sparsity_in(2).numel()
    if nz:
        raise InvalidModelError(f"Fused model '{name}' has {nz} discrete states {list(discrete)[:4]}; an exported "
                                f"FMU supports continuous states only.", block=name)
    sym = casadi.SX if fun.is_a("SXFunction") else casadi.MX
    args = [sym.sym("t", fun.sparsity_in(0).size1(), fun.sparsity_in(0).size2()),
            sym.sym("x", fun.sparsity_in(1).numel()), sym(fun.sparsity_in(2).size1(), fun.sparsity_in(2).size2()),
            sym.sym("u", fun.sparsity_in(3).numel()), sym.sym("p", fun.sparsity_in(4).numel())]
    x_arg = casadi.reshape(args[1], fun.sparsity_in(1).size1(), fun.sparsity_in(1).size2())
    u_arg = casadi.reshape(args[3], fun.sparsity_in(3).size1(), fun.sparsity_in(3).size2())
    p_arg = casadi.reshape(args[4], fun.sparsity_in(4).size1(), fun.sparsity_in(4).size2())
    out = casadi.vec(fun(args[0], x_arg, args[2], u_arg, p_arg))
    return casadi.Function(which, [args[0], args[1], args[3], args[4]], [out], ["t", "x", "u", "p"], [which])


def _as_five_argument(fun: Any, which: str, name: str, discrete: Sequence[str] = ()) -> casadi.Function:
    """A Function of (t, x, z, u, p), as :class:`blocks.symbolic.FusedSystem` has them, as one of (t, x, u, p, z)."""
    if not isinstance(fun, casadi.Function) or fun.n_in() != 5:
        return fun
    sym = casadi.SX if fun.is_a("SXFunction") else casadi.MX
    t = sym.sym("t", fun.sparsity_in(0).size1(), fun.sparsity_in(0).size2())
    x, z, u, p = (sym.sym(n, fun.sparsity_in(i).numel()) for n, i in (("x", 1), ("z", 2), ("u", 3), ("p", 4)))
    shaped = [casadi.reshape(a, fun.sparsity_in(i).size1(), fun.sparsity_in(i).size2())
              for a, i in ((x, 1), (z, 2), (u, 3), (p, 4))]
    out = casadi.vec(fun(t, shaped[0], shaped[1], shaped[2], shaped[3]))
    return casadi.Function(which, [t, x, u, p, z], [out], ["t", "x", "u", "p", "z"], [which])


def _update_function(fz: Any) -> casadi.Function:
    """``update(t, x, u, p, z, flags) -> z``: the discrete work of an instant (one flag per ``fz.updates`` entry)."""
    from blocks.symbolic.step import discrete_work
    flags = casadi.SX.sym("flags", len(fz.updates))
    z_next = casadi.vec(casadi.densify(discrete_work(fz, flags)))
    return casadi.Function("update", [fz.t, fz.x, fz.u, fz.p, fz.z, flags], [z_next],
                           ["t", "x", "u", "p", "z", "flags"], ["update"])


def _indicator_function(fz: Any) -> casadi.Function | None:
    """The witness guards of a fused system as one Function of (t, x, z, u, p), or None."""
    guards = list(getattr(fz, "guards", None) or [])
    if not guards:
        return None
    exprs = [casadi.SX(expr)[0] for _, _, expr in guards]
    return casadi.Function("e", list(fz.args), [casadi.vertcat(*exprs)], ["t", "x", "z", "u", "p"], ["e"])


def _without_unused_parameters(funs: Sequence[casadi.Function], p0: np.ndarray):
    """The functions of (t, x, u, p_kept) and the kept indices; dropped parameters are fixed at p0."""
    used: set[int] = set()
    for fun in funs:
        if fun.sparsity_out(0).numel() and fun.sparsity_in(3).numel():
            used.update(int(c) for c in fun.jac_sparsity(0, 3).get_triplet()[1])
    keep = sorted(used)
    if len(keep) == p0.size:
        return list(funs), keep
    sym = casadi.SX if all(fun.is_a("SXFunction") for fun in funs) else casadi.MX
    pk = sym.sym("p", len(keep))
    slot = {i: j for j, i in enumerate(keep)}
    p_full = casadi.vertcat(*[pk[slot[i]] if i in slot else sym(float(p0[i])) for i in range(p0.size)]) \
        if p0.size else sym(0, 1)
    out = []
    for fun in funs:  # (t, x, u, p[, z[, flags]]): p is the fourth argument of each
        names = [fun.name_in(i) for i in range(fun.n_in())]
        args = [sym.sym(names[i], fun.sparsity_in(i).numel()) for i in range(fun.n_in())]
        args[0] = sym.sym("t")
        call = list(args)
        call[3] = p_full
        args[3] = pk
        out.append(casadi.Function(fun.name(), args, [fun(*call)], names, [fun.name_out(0)]))
    return out, keep


def _declared_checks(leaves: dict[str, Any], param_names: list[str]) -> tuple[dict[str, str], list[list[str]]]:
    """The blocks' declared parameter checks that an FMU can enforce, by flat element name.

    ``blocks.positive`` and ``blocks.nonnegative`` hold element-wise; ``blocks.positive_definite``
    is element-wise positive on a scalar or vector (its diagonal) and a matrix check on a square
    matrix. ``blocks.finite`` is always enforced. Other (custom) checks are not carried into the FMU.
    """
    from blocks import checks as declared

    element = {declared.positive: "positive", declared.nonnegative: "nonnegative"}
    names = set(param_names)
    checks: dict[str, str] = {}
    groups: list[list[str]] = []
    for path, block in leaves.items():
        for pname, spec in getattr(block, "parameters", {}).items():
            check = getattr(spec, "check", None)
            prefix = f"{path}.{pname}"
            elements = [n for n in param_names if n == prefix or n.startswith(prefix + "[")]
            shape = tuple(getattr(spec, "shape", ()) or ())
            if check in element:
                checks.update({n: element[check] for n in elements})
            elif check is declared.positive_definite:
                if len(shape) == 2 and shape[0] == shape[1] and shape[0] > 1:
                    groups.append(elements)
                else:
                    checks.update({n: "positive" for n in elements})
    return checks, [g for g in groups if set(g) <= names]


def _column_size(sp: casadi.Sparsity, what: str, block: str) -> int:
    rows, cols = sp.size1(), sp.size2()
    if rows * cols == 0:
        return 0
    if cols != 1:
        raise InvalidModelError(f"{what} of model '{block}' has shape ({rows}, {cols}); FMU export needs "
                                f"flat column vectors (n, 1). Reshape it with casadi.vec().", block=block)
    return rows


@dataclass
class SymbolicModel:
    """An explicit ODE with outputs, ready for :func:`fmu.export_fmu`.

    Parameters
    ----------
    name : str
        Model identifier: a C identifier (``[A-Za-z_][A-Za-z0-9_]*``, at most 64 characters); it
        names the shared library and prefixes the generated C functions.
    f : casadi.Function
        ``f(t, x, u, p) -> xdot``: t (1, 1) [s], x (nx, 1), u (nu, 1), p (np, 1) -> (nx, 1).
    g : casadi.Function
        ``g(t, x, u, p) -> y`` with y (ny, 1). Its structural Jacobian sparsity gives the FMU's
        output dependencies (direct feedthrough only where ``dg/du`` is structurally nonzero).
    states, inputs, outputs : sequence of Variable (or names / tuples / dicts)
        One entry per element of x, u, y, in order.
    parameters : sequence of Parameter (or names / tuples / dicts)
        One entry per element of p, in order.
    description : str
        Model description written into ``modelDescription.xml``.
    source_names : dict of str to str
        FMU variable name -> name in the source (set by :meth:`from_fused`).
    event_indicators : casadi.Function, optional
        ``e(t, x, u, p) -> z`` (ni, 1): the guards of witness events (zero crossings that change
        nothing). A model-exchange FMU reports them as event indicators; inside a co-simulation
        ``doStep`` they are stepped over, as the engine's fixed-step solvers do.
    events : sequence of str
        One structured name per element of z (e.g. ``"wall.contact"``).
    positive_definite : sequence of sequences of str
        Groups of parameter names, each an n x n matrix in row-major order, that the FMU keeps
        symmetric positive definite when they are set.
    discrete : sequence of Variable (or names / tuples / dicts)
        One entry per element of the discrete state z (held outputs, controller states), with its
        start value. With a discrete state, f, g and event_indicators take it as a fifth argument,
        ``f(t, x, u, p, z)``.
    update : casadi.Function, optional
        ``update(t, x, u, p, z, flags) -> z_next`` (nd, 1): the discrete work of an instant, where
        ``flags`` (one per timer) is 1 for the timers that hit. A co-simulation FMU applies it at
        every hit: at the start time when it leaves initialization, and inside ``doStep``, whose
        integration it splits there (inputs are those of the communication step).
    timers : sequence of (period, offset)
        The hits ``offset + k period`` (k = 0, 1, ...) [s] of each flag of ``update``.

    Raises
    ------
    InvalidModelError
        Illegal or duplicate names, sizes that do not match the Functions, free symbols.
    blocks.errors.ParameterError
        A non-finite start value.
    """

    name: str
    f: casadi.Function
    g: casadi.Function
    states: Sequence[Variable] = field(default_factory=tuple)
    inputs: Sequence[Variable] = field(default_factory=tuple)
    outputs: Sequence[Variable] = field(default_factory=tuple)
    parameters: Sequence[Parameter] = field(default_factory=tuple)
    description: str = ""
    source_names: dict[str, str] = field(default_factory=dict, repr=False)
    event_indicators: casadi.Function | None = None
    events: Sequence[str] = field(default_factory=tuple)
    positive_definite: Sequence[Sequence[str]] = field(default_factory=tuple)
    discrete: Sequence[Variable] = field(default_factory=tuple)
    update: casadi.Function | None = None
    timers: Sequence[tuple[float, float]] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        self.events = tuple(str(e) for e in self.events)
        self.positive_definite = tuple(tuple(str(n) for n in group) for group in self.positive_definite)
        self.states = _coerce(self.states, Variable, "states", str(self.name))
        self.inputs = _coerce(self.inputs, Variable, "inputs", str(self.name))
        self.outputs = _coerce(self.outputs, Variable, "outputs", str(self.name))
        self.parameters = _coerce(self.parameters, Parameter, "parameters", str(self.name))
        self.discrete = _coerce(self.discrete, Variable, "discrete", str(self.name))
        self.timers = tuple((float(a), float(b)) for a, b in self.timers)
        self.validate()

    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def ny(self) -> int:
        """Number of outputs."""
        return len(self.outputs)

    @property
    def np(self) -> int:
        """Number of parameters."""
        return len(self.parameters)

    @property
    def nd(self) -> int:
        """Number of discrete states."""
        return len(self.discrete)

    @property
    def ni(self) -> int:
        """Number of event indicators."""
        return len(self.events)

    def validate(self) -> None:
        """Check names, sizes and start values; raise a typed error naming the culprit."""
        if not isinstance(self.name, str) or not _C_IDENTIFIER.match(self.name):
            raise InvalidModelError(
                f"Model name {self.name!r} is not a C identifier of at most 64 characters "
                f"([A-Za-z_][A-Za-z0-9_]*); it becomes the FMU's modelIdentifier.", block=str(self.name))
        seen: dict[str, str] = {}
        for role, table in (("state", self.states), ("input", self.inputs), ("output", self.outputs),
                            ("parameter", self.parameters), ("discrete state", self.discrete)):
            for v in table:
                if not isinstance(v.name, str) or not is_structured_name(v.name) or v.name.startswith("der("):
                    raise InvalidModelError(
                        f"{role} name {v.name!r} of model '{self.name}' is not a legal FMI structured name "
                        f"(e.g. 'q', 'arm.q[0]'); use fmu.to_structured_name() to convert it "
                        f"(suggestion: {to_structured_name(str(v.name))!r}).", block=self.name)
                if v.name in RESERVED_NAMES:
                    raise InvalidModelError(f"{role} name '{v.name}' of model '{self.name}' is reserved by the "
                                            f"exporter ({', '.join(sorted(RESERVED_NAMES))}); rename it.",
                                            block=self.name)
                if v.name in seen:
                    raise InvalidModelError(f"Name '{v.name}' of model '{self.name}' is used by a {seen[v.name]} "
                                            f"and a {role}; FMU variable names must be unique.", block=self.name)
                seen[v.name] = role
                if role != "output":
                    try:
                        start = float(v.start)
                    except (TypeError, ValueError):
                        start = math.nan
                    if not math.isfinite(start):
                        raise ParameterError(f"Start value {v.start!r} of {role} '{v.name}' of model "
                                             f"'{self.name}' must be a finite number.",
                                             block=self.name, parameter=v.name)
                if role == "parameter" and v.variability not in ("fixed", "tunable"):
                    raise InvalidModelError(f"Parameter '{v.name}' of model '{self.name}' has variability "
                                            f"{v.variability!r}; use 'fixed' or 'tunable'.", block=self.name)
        self._validate_checks()
        for e in self.events:
            if not is_structured_name(e) or e.startswith("der(") or e in seen or e in RESERVED_NAMES:
                fix = to_structured_name(e)
                while fix in seen or fix in RESERVED_NAMES:
                    fix = to_structured_name(fix + "_guard")
                why = f"used by a {seen[e]}" if e in seen else "not a legal FMI structured name"
                raise InvalidModelError(f"Event indicator name {e!r} of model '{self.name}' is {why}; event "
                                        f"indicators need legal, unused FMI structured names (suggestion: {fix!r}).",
                                        block=self.name)
            seen[e] = "event indicator"
        if (self.event_indicators is None) != (not self.events):
            raise InvalidModelError(f"Model '{self.name}' needs both event_indicators (a casadi.Function) and "
                                    f"their names in events, or neither.", block=self.name)
        self._validate_discrete()
        expected_in = (("t", 1), ("x", self.nx), ("u", self.nu), ("p", self.np)) + ((("z", self.nd),) if self.nd
                                                                                    else ())
        signature = "(t, x, u, p, z)" if self.nd else "(t, x, u, p)"
        functions = [("f", self.f, self.nx, expected_in), ("g", self.g, self.ny, expected_in)]
        if self.event_indicators is not None:
            functions.append(("event_indicators", self.event_indicators, self.ni, expected_in))
        if self.update is not None:
            functions.append(("update", self.update, self.nd, expected_in[:4] + (("z", self.nd),
                                                                                ("flags", len(self.timers)))))
        for fname, fun, n_out, expected in functions:
            sig = "(t, x, u, p, z, flags)" if fname == "update" else signature
            if not isinstance(fun, casadi.Function):
                raise InvalidModelError(f"{fname} of model '{self.name}' must be a casadi.Function "
                                        f"{fname}{sig}, got {type(fun).__name__}.", block=self.name)
            if fun.n_in() != len(expected) or fun.n_out() != 1:
                raise InvalidModelError(
                    f"{fname} of model '{self.name}' has {fun.n_in()} inputs and {fun.n_out()} outputs; it must "
                    f"be {fname}{sig} with one output.", block=self.name)
            for i, (arg, n) in enumerate(expected):
                size = _column_size(fun.sparsity_in(i), f"Input {arg} of {fname}", self.name)
                if size != n:
                    raise InvalidModelError(
                        f"Input {arg} of {fname} of model '{self.name}' has {size} elements but the model "
                        f"declares {n} ({'time' if arg == 't' else 'see its variable table'}).", block=self.name)
            size = _column_size(fun.sparsity_out(0), f"Output of {fname}", self.name)
            if size != n_out:
                what = {"f": "states", "g": "outputs", "update": "discrete states"}.get(fname, "events")
                raise InvalidModelError(
                    f"{fname} of model '{self.name}' returns {size} elements but the model declares "
                    f"{n_out} {what}.", block=self.name)
            if fun.has_free():
                raise InvalidModelError(f"{fname} of model '{self.name}' has free symbols "
                                        f"{fun.get_free()}; make them parameters.", block=self.name)

    def _validate_discrete(self) -> None:
        if (self.update is None) != (not self.timers) or (self.nd and self.update is None):
            raise InvalidModelError(f"Model '{self.name}' needs an update function, its timers and its discrete "
                                    f"states together, or none of them.", block=self.name)
        for period, offset in self.timers:
            if not (math.isfinite(period) and period > 0 and 0 <= offset < period):
                raise InvalidModelError(f"Timer (period {period}, offset {offset}) of model '{self.name}' needs a "
                                        f"finite period > 0 [s] and 0 <= offset < period.", block=self.name)

    def _validate_checks(self) -> None:
        names = [v.name for v in self.parameters]
        for v in self.parameters:
            if v.check not in ELEMENT_CHECKS:
                raise InvalidModelError(f"Parameter '{v.name}' of model '{self.name}' has check {v.check!r}; use "
                                        f"one of {sorted(ELEMENT_CHECKS)}.", block=self.name)
            start = float(v.start)
            if (v.check == "positive" and not start > 0) or (v.check == "nonnegative" and not start >= 0):
                raise ParameterError(f"Start value {v.start!r} of parameter '{v.name}' of model '{self.name}' "
                                     f"must be {ELEMENT_CHECKS[v.check]}.", block=self.name, parameter=v.name)
        for group in self.positive_definite:
            n = math.isqrt(len(group))
            index = [names.index(g) if g in names else -1 for g in group]
            if n * n != len(group) or n == 0 or -1 in index or index != list(range(index[0], index[0] + n * n)):
                raise InvalidModelError(f"positive_definite group {list(group)} of model '{self.name}' must name "
                                        f"n*n consecutive parameters (an n x n matrix, row-major).", block=self.name)
            a = np.array([float(self.parameters[i].start) for i in index]).reshape(n, n)
            if not (np.allclose(a, a.T) and np.linalg.eigvalsh((a + a.T) / 2).min() > 0):
                raise ParameterError(f"Start values of parameter matrix {list(group)} of model '{self.name}' are not "
                                     f"symmetric positive definite.", block=self.name, parameter=group[0])

    @classmethod
    def from_diagram(cls, diagram: Any, name: str | None = None, *, context: Any = None,
                     description: str = "", units: dict[str, str] | None = None,
                     descriptions: dict[str, str] | None = None, fixed: Iterable[str] = (),
                     drop_unused_parameters: bool = True) -> "SymbolicModel":
        """Build a model from a diagram of symbolic-capable blocks (via ``blocks.symbolic.fuse``).

        Parameter descriptions and units default to the blocks' parameter docs: ``"length of link 1
        [m]"`` gives the description and the unit ``m``.

        Parameters
        ----------
        diagram : blocks.Diagram
            Its exported inputs and outputs become the FMU's inputs and outputs.
        name : str, optional
            Model identifier; default: the diagram's name (non-identifier characters become ``_``).
        context : blocks.Context, optional
            Source of the start values (default: the diagram's defaults).
        description, units, descriptions, fixed, drop_unused_parameters
            As in :meth:`from_fused`; explicit ``units``/``descriptions`` win over the docs.

        Raises
        ------
        blocks.errors.SymbolicUnsupportedError
            A block is not symbolic-capable (raised by ``fuse``).
        InvalidModelError
            As in :meth:`from_fused`.
        """
        from blocks.symbolic.fusion import fuse

        fz = fuse(diagram, context)
        doc_units: dict[str, str] = {}
        doc_text: dict[str, str] = {}
        leaves = getattr(getattr(diagram, "flat", None), "leaves", {}) or {}
        for path, block in leaves.items():
            for pname, spec in getattr(block, "parameters", {}).items():
                doc = str(getattr(spec, "doc", "") or "")
                if not doc:
                    continue
                unit = re.findall(r"\[([A-Za-z0-9/.^* -]+)\]\s*$", doc)
                for element in (n for n in fz.param_names if n == f"{path}.{pname}"
                                or n.startswith(f"{path}.{pname}[")):
                    doc_text[element] = doc
                    if unit:
                        doc_units[element] = unit[0].strip()
        if name is None:
            name = re.sub(r"[^A-Za-z0-9_]", "_", str(getattr(diagram, "name", "") or "model"))
            if not (name[:1].isalpha() or name[:1] == "_"):
                name = "m_" + name
        checks, groups = _declared_checks(leaves, list(fz.param_names))
        return cls.from_fused(fz, name, description=description, units={**doc_units, **(units or {})},
                              descriptions={**doc_text, **(descriptions or {})}, fixed=fixed,
                              drop_unused_parameters=drop_unused_parameters, checks=checks,
                              positive_definite=groups)

    @classmethod
    def from_fused(cls, fz: Any, name: str, *, description: str = "",
                   units: dict[str, str] | None = None, descriptions: dict[str, str] | None = None,
                   fixed: Iterable[str] = (), drop_unused_parameters: bool = True,
                   checks: dict[str, str] | None = None,
                   positive_definite: Iterable[Sequence[str]] = ()) -> "SymbolicModel":
        """Build a model from the result of ``blocks.symbolic.fuse(diagram)``.

        Parameters
        ----------
        fz : object
            Has ``f``, ``g`` (casadi.Function of (t, x, u, p), or of (t, x, z, u, p) as
            :class:`blocks.symbolic.FusedSystem` has them), ``state_names``, ``input_names``,
            ``output_names``, ``param_names`` (one str per flat element, e.g. ``"arm.q[0]"``) and
            ``x0``, ``u0``, ``p0`` (numpy arrays of the defaults). A FusedSystem with periodic
            updates (``updates``) gives a model with discrete states (``discrete_names``, ``z0``),
            its ``update`` function and one timer per update.
        name : str
            Model identifier (a C identifier).
        description : str
            Model description.
        units, descriptions : dict, optional
            Unit and description by original element name.
        fixed : iterable of str
            Original parameter names to export as ``variability="fixed"``; the others are tunable.
        drop_unused_parameters : bool
            Leave out parameters that neither f nor g depends on (structurally), e.g. a block's
            initial-state parameters such as ``arm.q0[0]``: in the FMU the initial state is set
            through the state variables, and such a parameter would silently do nothing.
        checks : dict of str to str, optional
            Original parameter element name -> ``"positive"`` or ``"nonnegative"`` (see
            :class:`Parameter`); :meth:`from_diagram` fills it from the blocks' declared checks.
        positive_definite : iterable of sequences of str
            Original names of parameter matrices (n*n elements, row-major) kept positive definite.

        Raises
        ------
        InvalidModelError
            The fused system has events with a reset map or a terminal flag (an exported FMU
            takes witness events only), discrete states without periodic updates, or its tables
            disagree in size.

        Returns
        -------
        SymbolicModel
            Names mapped with :func:`to_structured_name`; the original names are kept in
            :attr:`source_names` (FMU name -> fused name).
        """
        units = dict(units or {})
        descriptions = dict(descriptions or {})
        fixed = set(fixed)
        tables = {}
        source_names: dict[str, str] = {}
        for role, names_attr, start_attr in (("states", "state_names", "x0"), ("inputs", "input_names", "u0"),
                                             ("outputs", "output_names", None),
                                             ("parameters", "param_names", "p0")):
            names = [str(n) for n in getattr(fz, names_attr)]
            starts = (np.zeros(len(names)) if start_attr is None
                      else np.asarray(getattr(fz, start_attr), dtype=float).reshape(-1))
            if starts.size != len(names):
                raise InvalidModelError(f"Fused model '{name}': {start_attr} has {starts.size} elements but "
                                        f"{names_attr} has {len(names)}.", block=name)
            entries = []
            for n, s in zip(names, starts):
                fmi_name = to_structured_name(n)
                source_names[fmi_name] = n
                kwargs = dict(name=fmi_name, start=float(s), unit=units.get(n, ""),
                              description=descriptions.get(n, n if fmi_name != n else ""))
                if role == "parameters":
                    entries.append(Parameter(**kwargs, variability="fixed" if n in fixed else "tunable",
                                             check=(checks or {}).get(n, "")))
                else:
                    entries.append(Variable(**kwargs))
            tables[role] = entries
        unknown = fixed - set(str(n) for n in fz.param_names)
        if unknown:
            raise InvalidModelError(f"fixed names {sorted(unknown)} are not parameters of the fused model "
                                    f"'{name}'.", block=name)
        _reject_discrete_parts(fz, name)
        discrete = list(getattr(fz, "discrete_names", []))
        updates = list(getattr(fz, "updates", None) or [])
        with_z = bool(updates)  # a discrete state without updates stays at its start value: folded in below
        if with_z:
            z0 = np.asarray(fz.z0, dtype=float).reshape(-1)
            tables["discrete"] = []
            for n, z_start in zip(discrete, z0):
                fmi_name = to_structured_name(n)
                source_names[fmi_name] = n
                tables["discrete"].append(Variable(fmi_name, float(z_start), units.get(n, ""),
                                                   descriptions.get(n, n if fmi_name != n else "")))
        convert = _as_five_argument if with_z else _as_four_argument
        funs = [convert(fz.f, "f", name, discrete), convert(fz.g, "g", name, discrete)]
        taken = {v.name for group in tables.values() for v in group}
        # a guard named as a parameter of its block (Saturation's "lower" event and its parameter "lower")
        # gets "_guard" added: FMU variable names must be unique
        events = [to_structured_name(f"{path}.{getattr(ev, 'name', 'event')}") for path, ev, _ in
                  list(getattr(fz, "guards", None) or [])]
        events = [e if e not in taken else to_structured_name(e + "_guard") for e in events]
        indicators = _indicator_function(fz) if events else None
        if indicators is not None:
            funs.append(convert(indicators, "e", name, discrete))
        if with_z:
            funs.append(_update_function(fz))
        if drop_unused_parameters and tables["parameters"]:
            funs, keep = _without_unused_parameters(funs, np.asarray(fz.p0, dtype=float).reshape(-1))
            dropped = [v.name for i, v in enumerate(tables["parameters"]) if i not in keep]
            tables["parameters"] = [tables["parameters"][i] for i in keep]
            for n in dropped:
                source_names.pop(n, None)
        kept = {v.name for v in tables["parameters"]}
        groups = [tuple(to_structured_name(n) for n in group) for group in positive_definite]
        groups = [g for g in groups if set(g) <= kept]  # a matrix with dropped (constant) elements is not checked
        return cls(name=name, f=funs[0], g=funs[1], description=description, source_names=source_names,
                   event_indicators=funs[2] if indicators is not None else None, events=events,
                   positive_definite=groups, update=funs[-1] if with_z else None,
                   timers=[(float(per), float(off)) for per, off, _, _ in updates], **tables)
