"""Exact linearization of a diagram at an operating point, as a ``control.StateSpace``.

The whole diagram is fused into CasADi expressions (:func:`blocks.symbolic.fusion.fuse`) and
differentiated exactly; discrete and sampled-data diagrams are discretised exactly over one period
(:mod:`blocks.symbolic.sampled`). Inputs and outputs are named: top-level diagram inputs and outputs, and any
signal (a leaf output port) as an *analysis point*: as an input it is an additive perturbation of the
signal, as an output its value, and ``openings=`` cuts loops there (see
:mod:`blocks.symbolic.analysis_points`). :func:`loop_transfer` is the loop transfer at a point.
"""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np

import casadi as ca

from ..context import Context, layout_of
from ..keywords import reject_unknown_keywords
from ..errors import LinearizationError, NotEquilibriumWarning, ParameterError, UnknownNameError
from ._select import Selection, select
from .analysis_points import AnalysisPointView
from .fusion import fuse
from .sampled import default_period, discretize

__all__ = ["linearize", "loop_transfer"]


@reject_unknown_keywords
def linearize(diagram: Any, context: Context | None = None, *, inputs: Sequence[str] | str | None = None,
              outputs: Sequence[str] | str | None = None, openings: Sequence[str] | str | None = None,
              x0: Any = None, u0: Any = None, t: float | None = None, params: dict[str, Any] | None = None,
              period: float | None = None):
    """Exact linearization of a diagram of symbolic blocks at an operating point.

    Parameters
    ----------
    diagram : Diagram
        A built diagram whose blocks are all symbolic (CasADi-capable).
    context : Context or OperatingPoint, optional
        The operating point: states, parameters, top-level input values and time (an
        :class:`~blocks.OperatingPoint` from :func:`blocks.trim` is one). Default: the diagram's
        default context.
    inputs : str or list of str, optional
        Inputs of the linear system, in order: top-level diagram inputs (``"u"``, ``"u[1]"``) or
        signals, that is leaf output ports (``"ctrl.y"``, ``"ctrl.y[0]"``), each an additive
        perturbation ``s + du`` of that signal seen by every block it feeds (an analysis point).
        ``[i]`` picks one component (row-major for matrix-shaped ports). Default: every top-level
        input.
    outputs : str or list of str, optional
        Outputs, in order: top-level diagram outputs or signals (the value the port produces,
        before any perturbation or opening at that point). Default: every top-level output.
    openings : str or list of str, optional
        Signals (or components) at which loops are cut: the blocks the signal feeds see only the
        perturbation (zero unless the signal is also in ``inputs``).
    x0 : array_like or dict, optional
        Continuous states at the operating point: the flat vector, shape ``(nx,)``, or a dict by
        block path (``{"plant": [0.1, 0.0]}``, ``{"plant[1]": 0.0}``); overrides the context.
    u0 : array_like or dict, optional
        Top-level input values: the flat vector or a dict by input name; overrides the context.
        Inputs given as functions of time are evaluated at ``t``; inputs without a value are 0.
    t : float, optional
        Time of the operating point [s]; default: the context's time.
    params : dict, optional
        Parameter overrides ``{"plant.k": 2.0}``.
    period : float, optional
        Sample period [s] of a discrete-time result: the exact discretisation over one period of a
        sampled-data loop (discrete blocks and holds around continuous dynamics), which needs it; a
        multiple of every sample period of the diagram. A purely discrete diagram defaults to its
        own period (the least common multiple of its rates); a continuous one gives
        ``control.c2d(sys, period, "zoh")``. Inputs are held over the period.

    Returns
    -------
    control.StateSpace
        ``A = df/dx, B = df/du, C = dy/dx, D = dy/du``, continuous time (``dt=0``, with
        ``sys.derivative_residual``, the state derivatives ``f`` at the point, shape ``(nx,)``: zero at an
        equilibrium, else a :class:`~blocks.errors.NotEquilibriumWarning` names the largest; a static
        diagram gives python-control's timebase-free ``dt=None``), or discrete time with
        ``dt=period``: the state just before the discrete work of ``t_k`` (continuous states,
        discrete states, held outputs; states nothing reads, such as a hold's sample, are
        dropped) and the outputs measured after it, python-control's ``y[k] = C x[k] + D u[k]``.
        Inputs and outputs are labelled after the names given with ``.`` replaced by ``_``
        (python-control refuses dots): ``"ctrl.y[0]"`` is ``"ctrl_y[0]"``; states are
        ``"<block>_x[i]"``, ``"<block>_z[i]"`` and ``"<block>_<port>_held[i]"``.

    Raises
    ------
    SymbolicUnsupportedError
        naming a numeric-only block.
    UnknownNameError
        for a name that is no input, output or signal (with the closest names).
    LinearizationError
        for a sampled-data loop without ``period`` (a continuous linearization would hold the
        samples and return a wrong ``A``), or a ``period`` that is no multiple of a sample period.

    Examples
    --------
    >>> import control as ct, blocks
    >>> from blocks import library as L
    >>> b = blocks.DiagramBuilder()
    >>> _ = b.add(L.Integrator(name="plant")); _ = b.add(L.Gain(-2.0, name="ctrl"))
    >>> b.connect("plant.y", "ctrl.u"); b.connect("ctrl.y", "plant.u")
    >>> d = b.build()
    >>> blocks.linearize(d).A
    array([[-2.]])
    >>> L_ = blocks.linearize(d, inputs="ctrl.y", outputs="ctrl.y", openings="ctrl.y")
    >>> float(ct.evalfr(L_, 1j).real), L_.input_labels
    (0.0, ['ctrl_y'])
    """
    ctx = operating_context(diagram, context, x0=x0, u0=u0, params=params)
    t = float(ctx.t if t is None else t)
    ins = _selections(diagram, inputs, ("input", "signal"), "inputs")
    if inputs is None:
        ins = [select(diagram, n, ("input",), "inputs") for n in diagram.input_ports]
    outs = _selections(diagram, outputs, ("output", "signal"), "outputs")
    if outputs is None:
        outs = [select(diagram, n, ("output",), "outputs") for n in diagram.flat.outputs]
    cuts = _selections(diagram, openings, ("signal", "output"), "openings") or []
    _check_unique(ins, "inputs")
    _check_unique(outs, "outputs")
    target, columns = _view(diagram, ins, cuts)
    fs = fuse(target, ctx)
    lay = layout_of(target)
    y = ca.vertcat(*[_measure(fs, s)[k] for s in outs for k in s.index]) if outs else ca.SX(0, 1)
    u = input_vector(target, ctx, t)
    ins_labels = [lb for s in ins for lb in s.labels()]
    out_labels = [lb for s in outs for lb in s.labels()]
    col = np.array(columns, dtype=int)
    if period is not None or (lay.nz and _depends_on(ca.vertcat(fs.xdot, y), fs.z)):
        if period is None and lay.nx:
            _refuse_hybrid(diagram, lay)
        if period is None:
            period = default_period(fs)
        elif not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
            raise ParameterError(f"period must be a sample period > 0 [s], got {period!r}", parameter="period")
        A, B, C, D, kept = discretize(fs, t, float(period), ctx.x, ctx.z, u, y)
        names = state_labels(diagram) + discrete_labels(diagram)
        return state_space(A, B[:, col], C, D[:, col], dt=float(period), states=[names[i] for i in kept],
                           inputs=ins_labels, outputs=out_labels, name=diagram.name)
    jac = ca.Function("linearization", fs.args, [ca.jacobian(fs.xdot, fs.x), ca.jacobian(fs.xdot, fs.u),
                                                 ca.jacobian(y, fs.x), ca.jacobian(y, fs.u), fs.xdot])
    nx, nu, ny = lay.nx, fs.u.numel(), y.numel()
    A, B, C, D, xdot = (np.array(m.full(), dtype=float).reshape(shape) for m, shape in
                        zip(jac(t, ctx.x, ctx.z, u, fs.p0), ((nx, nx), (nx, nu), (ny, nx), (ny, nu), (nx,))))
    sys = state_space(A, B[:, col], C, D[:, col], dt=0 if nx else None, states=state_labels(diagram),
                      inputs=ins_labels, outputs=out_labels, name=diagram.name)
    sys.derivative_residual = xdot
    _warn_off_equilibrium(diagram, xdot, ctx.x, t)
    return sys


#: a derivative above this (relative to the state's size, at least 1) makes the point no equilibrium
EQUILIBRIUM_TOL = 1e-8


def _warn_off_equilibrium(diagram: Any, xdot: np.ndarray, x: np.ndarray, t: float) -> None:
    """Warn when the state derivatives at the point are not zero: A, B, C, D then describe the tangent of a
    moving trajectory (x(t) = x0 + t f(x0) + ...), not small deviations about a rest point."""
    scale = max(1.0, float(np.max(np.abs(x)))) if x.size else 1.0
    bad = np.flatnonzero(np.abs(xdot) > EQUILIBRIUM_TOL * scale)
    if bad.size == 0:
        return
    labels = state_labels(diagram)
    worst = bad[np.argsort(-np.abs(xdot[bad]))][:4]
    listed = ", ".join(f"d({labels[i]})/dt = {xdot[i]:.3g}" for i in worst) + (", ..." if bad.size > 4 else "")
    warnings.warn(f"linearize '{diagram.name}': the point at t = {t:g} s is not an equilibrium: the derivative "
                  f"residual is {listed} (max |dx/dt| = {float(np.max(np.abs(xdot))):.3g}); the system describes "
                  f"the tangent of a moving trajectory, not deviations about a rest point. Find an equilibrium "
                  f"with blocks.trim (and pass it as the context), or give x0/u0 of one; the residual is on the "
                  f"result as sys.derivative_residual", NotEquilibriumWarning, stacklevel=3)


@reject_unknown_keywords
def loop_transfer(diagram: Any, point: str, context: Context | None = None, *, sign: int = -1,
                  openings: Sequence[str] | str | None = None, x0: Any = None, u0: Any = None,
                  t: float | None = None, params: dict[str, Any] | None = None, period: float | None = None):
    """The loop transfer function at an analysis point (the loop cut open at signal ``point``).

    Cut at ``point`` (a leaf output port, or one component), a perturbation ``du`` injected
    downstream travels around the loop and comes back as the port's value ``G du``.
    python-control's convention for negative feedback is returned by default: ``L = -G``, so
    for the loop ``u = -C(s) P(s) u`` cut at the controller output ``L = C P`` and
    ``control.feedback(L)`` is the closed loop seen from there, ``control.feedback(1, L)`` the
    sensitivity at the point. ``sign=+1`` gives ``G`` itself (Simulink's ``getLoopTransfer``
    default, the positive-feedback loop transfer).

    Parameters
    ----------
    diagram : Diagram
        A diagram of symbolic blocks.
    point : str
        The signal at which the loop is cut (``"ctrl.y"``, ``"ctrl.y[1]"``); a vector signal
        gives a square MIMO loop transfer.
    context : Context or OperatingPoint, optional
        Operating point (see :func:`linearize`).
    sign : {-1, +1}
        Feedback sign of the convention: -1 (negative feedback, python-control) or +1.
    openings : str or list of str, optional
        Further signals cut open at the same time (other loops of a multi-loop diagram).
    x0, u0, t, params, period : optional
        As for :func:`linearize`.

    Returns
    -------
    control.StateSpace
        The loop transfer (discrete-time for a discrete or sampled-data loop); input and output are
        both labelled after ``point``.
    """
    if sign not in (-1, 1):
        raise ParameterError(f"loop_transfer: sign must be -1 (negative feedback) or +1, got {sign!r}",
                             parameter="sign")
    more = [openings] if isinstance(openings, str) else list(openings or [])
    G = linearize(diagram, context, inputs=[point], outputs=[point], openings=[point] + more,
                  x0=x0, u0=u0, t=t, params=params, period=period)
    if sign == 1:
        return G
    return state_space(G.A, G.B, -G.C, -G.D, dt=G.dt, states=G.state_labels, inputs=G.input_labels,
                       outputs=G.output_labels, name=G.name)


# ----------------------------------------------------------------------------- operating point
def operating_context(diagram: Any, context: Context | None, *, x0: Any = None, u0: Any = None,
                      params: dict[str, Any] | None = None) -> Context:
    """A copy of ``context`` (or the default one) with state, input and parameter overrides."""
    if context is not None and getattr(context, "diagram", None) is not diagram:
        raise ParameterError("the context was created for another diagram (use diagram.create_context())",
                             parameter="context")
    ctx = context.copy() if context is not None else diagram.create_context()
    for path, value in (params or {}).items():
        ctx.set_parameter(path, value, reset_states=context is None)
    lay = layout_of(diagram)
    if isinstance(x0, dict):
        for name, value in x0.items():
            s = select(diagram, name, ("state",), "x0")
            _assign(ctx.x, lay.x_slots[s.base].start, s, value, "x0")
    elif x0 is not None:
        x = np.asarray(x0, dtype=float).ravel()
        if x.size != lay.nx:
            raise ParameterError(f"x0 must have {lay.nx} elements (the continuous states of "
                                 f"{list(lay.x_slots) or 'no block'}), got {x.size}", parameter="x0")
        ctx.x[:] = x
    if isinstance(u0, dict):
        for name, value in u0.items():
            s = select(diagram, name, ("input",), "u0")
            cur = ctx.inputs.get(s.base)
            full = np.zeros(s.size) if cur is None or callable(cur) else np.array(cur, dtype=float).ravel()
            _assign(full, 0, s, value, "u0")
            ctx.inputs[s.base] = full.reshape(s.shape)
    elif u0 is not None:
        u = np.asarray(u0, dtype=float).ravel()
        shapes = lay.input_shapes
        n = sum(int(np.prod(sh)) if sh else 1 for sh in shapes.values())
        if u.size != n:
            raise ParameterError(f"u0 must have {n} elements (inputs {list(shapes) or 'none'}), got {u.size}",
                                 parameter="u0")
        k = 0
        for name, sh in shapes.items():
            m = int(np.prod(sh)) if sh else 1
            ctx.inputs[name] = u[k:k + m].reshape(sh)
            k += m
    return ctx


def _assign(vec: np.ndarray, start: int, s: Selection, value: Any, keyword: str) -> None:
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 1 and len(s.index) > 1:
        v = np.full(len(s.index), float(v[0]))
    if v.size != len(s.index):
        raise ParameterError(f"{keyword}: {s.text!r} takes {len(s.index)} value(s), got {v.size}", parameter=keyword)
    vec[[start + i for i in s.index]] = v


def input_vector(target: Any, ctx: Context, t: float) -> np.ndarray:
    """Flat values of the top-level inputs of ``target`` (functions of time evaluated at ``t``, missing ones 0)."""
    vals = []
    for name, shape in layout_of(target).input_shapes.items():
        n = int(np.prod(shape)) if shape else 1
        v = ctx.inputs.get(name)
        if callable(v):
            v = v(t)
        vals.append(np.zeros(n) if v is None else np.asarray(v, dtype=float).ravel())
    return np.concatenate(vals) if vals else np.zeros(0)


def input_offsets(target: Any) -> dict[str, int]:
    """Where each top-level input of ``target`` starts in the fused input vector."""
    out, k = {}, 0
    for name, shape in layout_of(target).input_shapes.items():
        out[name] = k
        k += int(np.prod(shape)) if shape else 1
    return out


# ----------------------------------------------------------------------------- helpers
def _selections(diagram: Any, names: Any, kinds: tuple[str, ...], keyword: str) -> list[Selection] | None:
    if names is None:
        return None
    if isinstance(names, str):
        names = [names]
    return [select(diagram, n, kinds, keyword) for n in names]


def _check_unique(sels: list[Selection], keyword: str) -> None:
    seen: set[str] = set()
    for s in sels:
        for lb in s.labels():
            if lb in seen:
                raise UnknownNameError(f"{keyword}: {lb!r} is named twice", port=s.text)
            seen.add(lb)


def _ref(s: Selection) -> tuple[str, str]:
    assert s.ref is not None
    return s.ref


def _view(diagram: Any, ins: list[Selection], cuts: list[Selection]) -> tuple[Any, list[int]]:
    """The diagram with the analysis points ``ins`` and ``cuts`` need, and the input columns of ``ins``."""
    inject: dict[tuple[str, str], list[int]] = {}
    opened: dict[tuple[str, str], set[int]] = {}
    for s in ins:
        if s.kind == "signal":
            inject.setdefault(_ref(s), []).extend(i for i in s.index if i not in inject.get(_ref(s), []))
    for s in cuts:
        opened.setdefault(_ref(s), set()).update(s.index)
    refs = list(dict.fromkeys(list(inject) + list(opened)))
    target = diagram
    if refs:
        points = tuple((r, tuple(inject.get(r, ())), frozenset(opened.get(r, ()))) for r in refs)
        # kept on the diagram: a frequency sweep or a trim followed by linearize fuses the view once
        target = diagram.cached(("analysis_points", points), lambda: AnalysisPointView(diagram, list(points)))
    offsets = input_offsets(target)
    columns: list[int] = []
    for s in ins:
        if s.kind == "input":
            columns += [offsets[s.base] + i for i in s.index]
        else:
            pos = inject[_ref(s)]
            columns += [offsets[target.inputs[_ref(s)]] + pos.index(i) for i in s.index]
    return target, columns


def _measure(fs: Any, s: Selection) -> Any:
    if s.kind == "output":
        return fs.outputs[s.base]
    ref = _ref(s)
    return fs.signals[f"{ref[0]}.{ref[1]}"]


def _depends_on(expr: Any, sym: Any) -> bool:
    return sym.numel() > 0 and expr.numel() > 0 and ca.jacobian(expr, sym).nnz() > 0


def _refuse_hybrid(diagram: Any, lay: Any) -> None:
    paths = list(dict.fromkeys(list(lay.z_slots) + [p for p, _ in lay.held_slots]))
    shown = ", ".join(paths[:6]) + (", ..." if len(paths) > 6 else "")
    periods = sorted({float(up.period) for p in paths for up in diagram.flat.leaves[p].periodic_updates}
                     | {float(st.period) for st in diagram.flat.rates})
    raise LinearizationError(
        f"the diagram is a sampled-data loop: discrete blocks ({shown}) enter the continuous dynamics or the "
        f"outputs, so a continuous linearization would hold their samples and give a wrong A. Pass period=T "
        f"(a multiple of the sample periods {periods}) for the exact discretisation over one period, a "
        f"discrete-time system with dt=T", block=paths[0] if paths else None)


def discrete_labels(diagram: Any) -> list[str]:
    """python-control labels of the discrete state vector ``z``: block states, then held outputs."""
    lay = layout_of(diagram)
    out: list[str] = []
    slots = [(path.replace(".", "_") + "_z", s) for path, s in lay.z_slots.items()]
    slots += [(f"{path}_{port}_held".replace(".", "_"), s) for (path, port), s in lay.held_slots.items()]
    for stem, s in sorted(slots, key=lambda item: item[1].start):
        n = s.stop - s.start
        out += [stem] if s.shape == () else [f"{stem}[{k}]" for k in range(n)]
    return out


def state_labels(diagram: Any) -> list[str]:
    """python-control labels of every continuous state (``"<block>_x[i]"``)."""
    out: list[str] = []
    for path, slot in layout_of(diagram).x_slots.items():
        stem = path.replace(".", "_") + "_x"
        n = int(np.prod(slot.shape)) if slot.shape else 1
        out += [stem] if slot.shape == () else [f"{stem}[{k}]" for k in range(n)]
    return out


def state_space(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, dt: Any, states: list[str],
                inputs: list[str], outputs: list[str], name: str):
    """``control.ss`` with any dimension zero.

    python-control 0.10 turns a ``(1, 0)`` matrix into ``(0, 0)`` and then rejects it (one state and
    no input, or one output and no input): such systems are built with a placeholder input that is
    removed afterwards.
    """
    import control

    nx, nu, ny = A.shape[0], B.shape[1], C.shape[0]
    kw: dict[str, Any] = dict(states=states or None, outputs=outputs or None, name=name)
    if dt is not None:
        kw["dt"] = dt
    if nu == 0 and (nx or ny):
        sys = control.ss(A, np.zeros((nx, 1)), C, np.zeros((ny, 1)), inputs=["placeholder"], **kw)
        sys.B, sys.D = np.zeros((nx, 0)), np.zeros((ny, 0))
        sys.ninputs, sys.input_index = 0, {}
        return sys
    return control.ss(A, B, C, D, inputs=inputs or None, **kw)
