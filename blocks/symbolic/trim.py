"""Operating points (trim): states and inputs at which the derivatives vanish and chosen outputs hold.

:func:`trim` is python-control's ``find_operating_point`` and Simulink's ``trim`` for a diagram: by
default the states are free and the top-level inputs fixed; ``fixed=`` holds states, ``free=`` frees
inputs, ``y0=`` fixes outputs, all by name and component. A diagram of symbolic blocks is solved with
CasADi (exact Jacobians: Newton when there are as many equations as unknowns, else IPOPT for the
point closest to the guess); a diagram with a numeric-only block with scipy (finite differences).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, fields
from typing import Any, Sequence

import numpy as np

from ..context import Context, layout_of
from ..errors import OperatingPointError, ParameterError, SymbolicUnsupportedError, UnknownNameError
from ..keywords import reject_unknown_keywords
from ._select import Selection, select
from .fusion import fuse
from .linearization import discrete_labels, input_offsets, input_vector, operating_context
from .sampled import hit_expression

_log = logging.getLogger("blocks")

__all__ = ["OperatingPoint", "trim"]


@dataclass(repr=False)
class OperatingPoint(Context):
    """A :class:`~blocks.Context` at an operating point, with what :func:`trim` found.

    It is a context: ``blocks.simulate(d, T, context=op)`` starts there (with the top-level inputs
    held at ``op.inputs``) and ``blocks.linearize(d, op)`` linearizes there. :func:`trim` builds it.

    Parameters
    ----------
    diagram, t, x, z, params, inputs, updates_done_at
        The fields of :class:`~blocks.Context` (``inputs`` holds the top-level input values at the point).
    states, outputs, derivatives, residual, method
        As the attributes below.

    Attributes
    ----------
    states : dict of str to ndarray
        Continuous state of every block that has one, by block path.
    outputs : dict of str to ndarray
        Every top-level output, and every output named in ``y0``, by name.
    derivatives : ndarray, shape (nx,)
        ``dx/dt`` at the point (zero where constrained).
    residual : float
        Largest absolute constraint residual (derivatives and fixed outputs).
    method : str
        ``"newton"``, ``"ipopt"`` (CasADi) or ``"scipy"``.
    """

    states: dict[str, np.ndarray] = field(default_factory=dict)
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    derivatives: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual: float = 0.0
    method: str = ""

    def __repr__(self) -> str:
        return (f"OperatingPoint(t={self.t}, states={ {k: v.tolist() for k, v in self.states.items()} }, "
                f"inputs={ {k: np.asarray(v).tolist() for k, v in self.inputs.items()} }, "
                f"residual={self.residual:.3g}, method={self.method!r})")


@reject_unknown_keywords
def trim(diagram: Any, context: Context | None = None, *, x0: Any = None, u0: Any = None,
         y0: dict[str, Any] | None = None, fixed: Sequence[str] = (), free: Sequence[str] = (),
         unconstrained: Sequence[str] = (), t: float | None = None, params: dict[str, Any] | None = None,
         method: str = "auto", tol: float = 1e-9, max_iter: int = 200, verbose: bool = False) -> OperatingPoint:
    """Find an operating point: ``dx/dt = 0`` (and the fixed outputs met) for free states and inputs.

    Parameters
    ----------
    diagram : Diagram
        A built diagram.
    context : Context, optional
        Start values (states, parameters, top-level input values, time); default context if omitted.
    x0 : array_like or dict, optional
        State values: guesses for free states, values of fixed ones. The flat vector ``(nx,)`` or a
        dict by block path (``{"pend": [3.0, 0.0]}``, ``{"pend[0]": 3.0}``).
    u0 : array_like or dict, optional
        Top-level input values: values of fixed inputs, guesses for free ones (flat vector or dict
        by input name, ``{"tau[1]": 0.0}``). Inputs without a value start at 0.
    y0 : dict, optional
        Outputs to hold: top-level output names or signals (leaf output ports), with components,
        to target values (``{"tank.y": 1.5}``).
    fixed : list of str, optional
        States (block paths, with components) held at their ``x0`` value; states are free by default.
    free : list of str, optional
        Top-level inputs (with components) solved for; inputs are fixed by default.
    unconstrained : list of str, optional
        States whose derivative need not vanish (a position under a constant speed).
    t : float, optional
        Time [s]; default: the context's time.
    params : dict, optional
        Parameter overrides ``{"tank.k": 0.5}``.
    method : {"auto", "casadi", "scipy"}
        ``"auto"``: CasADi when every block is symbolic, scipy otherwise.
    tol : float
        Largest accepted absolute residual.
    max_iter : int
        Iteration limit of the solver.
    verbose : bool
        Show the solvers' own output (IPOPT's iterations, CasADi's warnings about NaN or Inf met while
        searching). Default: none of it; what was tried goes to the ``blocks`` logger (DEBUG).

    Notes
    -----
    Discrete states and held outputs that the dynamics or the fixed outputs read are unknowns too
    (CasADi path), with the equations ``z = z+`` of an instant at which every update is due: the
    steady state of a sampled-data loop, ready for ``linearize(d, op, period=T)``. The scipy path
    holds them at the context's values.

    Returns
    -------
    OperatingPoint
        A context at the point, with ``states``, ``inputs``, ``outputs``, ``derivatives``,
        ``residual`` and ``method``.

    Raises
    ------
    OperatingPointError
        when no point meets the constraints to ``tol``; ``err.residual`` (with ``err.names``) holds
        the smallest residual found and ``err.point`` that point. Also, before any search, when a
        derivative (or fixed output) that must vanish depends on no free state or input and is not
        zero (``Constant(1) -> Integrator``): the message names it.
    UnknownNameError
        for a name that is no state, input or output (with the closest names).

    Examples
    --------
    >>> import blocks
    >>> from blocks import library as L
    >>> b = blocks.DiagramBuilder()
    >>> _ = b.add(L.Integrator(name="i")); _ = b.add(L.Sum("+-", name="e"))
    >>> _ = b.export_input("e.u0", name="u"); b.connect("i.y", "e.u1"); b.connect("e.y", "i.u")
    >>> op = blocks.trim(b.build(), u0={"u": 2.0})        # i' = u - i = 0
    >>> op.states["i"], op.residual < 1e-12
    (array(2.), True)
    """
    if method not in ("auto", "casadi", "scipy"):
        raise ParameterError(f"trim: method must be 'auto', 'casadi' or 'scipy', got {method!r}", parameter="method")
    ctx = operating_context(diagram, context, x0=x0, u0=u0, params=params)
    ctx.t = float(ctx.t if t is None else t)
    for name, shape in layout_of(diagram).input_shapes.items():  # missing inputs start at 0, functions at t
        v = ctx.inputs.get(name)
        v = v(ctx.t) if callable(v) else v
        ctx.inputs[name] = np.zeros(shape) if v is None else np.asarray(v, dtype=float).reshape(shape)
    fs = None
    if method == "casadi" or (method == "auto" and getattr(diagram, "symbolic", True)):
        try:
            fs = fuse(diagram, ctx)
        except SymbolicUnsupportedError:
            if method == "casadi":
                raise
    problem = _Problem(diagram, ctx, y0 or {}, fixed, free, unconstrained, fs)
    if fs is not None:
        residual = problem.casadi_residual()
        square = _check_structure(problem, residual, tol)
        v, how = _solve_casadi(residual, problem.v0, tol, max_iter, verbose, square)
    else:
        v, how = _solve_scipy(problem, tol, max_iter)
    op = problem.point(v, how)
    if not op.residual <= tol:
        r = problem.residual_values(v)
        worst = int(np.argmax(np.abs(r)))
        raise OperatingPointError(
            f"trim: no operating point meets the constraints (largest residual {op.residual:.3g} in "
            f"{problem.names[worst]}, tolerance {tol:g}); free more states or inputs, fix fewer outputs, or "
            f"start from another guess. The best point found is err.point", residual=r, names=problem.names,
            point=op)
    return op


class _Problem:
    """Unknowns (free states and inputs) and residuals (derivatives, fixed outputs) of one trim."""

    def __init__(self, diagram: Any, ctx: Context, y0: dict[str, Any], fixed: Sequence[str], free: Sequence[str],
                 unconstrained: Sequence[str], fs: Any = None) -> None:
        self.diagram, self.ctx, self.fs = diagram, ctx, fs
        lay = layout_of(diagram)
        self.nx = lay.nx
        self.offsets = input_offsets(diagram)
        self.u_start = input_vector(diagram, ctx, ctx.t)
        fixed_x = {i for s in _names(diagram, fixed, ("state", "input"), "fixed") if s.kind == "state"
                   for i in _flat(lay, s)}
        free_u = {self.offsets[s.base] + i for s in _names(diagram, free, ("input", "state"), "free")
                  if s.kind == "input" for i in s.index}
        self.free_x = [i for i in range(lay.nx) if i not in fixed_x]
        self.free_u = sorted(free_u)
        uncon = {i for s in _names(diagram, unconstrained, ("state",), "unconstrained") for i in _flat(lay, s)}
        self.rows = [i for i in range(lay.nx) if i not in uncon]
        self.targets: list[tuple[Selection, np.ndarray]] = []
        for name, value in y0.items():
            s = select(diagram, name, ("output", "signal"), "y0")
            val = np.asarray(value, dtype=float).ravel()
            if val.size == 1 and len(s.index) > 1:
                val = np.full(len(s.index), float(val[0]))
            if val.size != len(s.index):
                raise ParameterError(f"y0: {name!r} takes {len(s.index)} value(s), got {val.size}", parameter="y0")
            self.targets.append((s, val))
        state_names = {i: n for path, slot in lay.x_slots.items()
                       for i, n in zip(range(slot.start, slot.stop), _component_names(path, slot.stop - slot.start,
                                                                                      slot.shape))}
        # discrete states (and held outputs) that the dynamics or the fixed outputs read are unknowns too,
        # with the fixed-point equations z = z+ of an instant at which every update is due
        self.free_z: list[int] = []
        if fs is not None and lay.nz:
            import casadi as ca
            read = ca.vertcat(fs.xdot, *[_measure(fs, s) for s, _ in self.targets])
            if read.numel() and ca.jacobian(read, fs.z).nnz():
                self.free_z = list(range(lay.nz))
        self.names = [f"der({state_names[i]})" for i in self.rows]
        z_names = discrete_labels(diagram)
        self.names += [f"next({z_names[i]})" for i in self.free_z]
        self.names += [n for s, _ in self.targets for n in _component_names(s.base, len(s.index), s.shape, s.index)]
        self.v0 = np.concatenate([ctx.x[self.free_x], ctx.z[self.free_z], self.u_start[self.free_u]])
        self._numeric = None
        self._residual = None

    # -- unknowns to full vectors ------------------------------------------------------------
    def split(self, v: Any, xp: Any) -> tuple[Any, Any, Any]:
        nfx, nfz = len(self.free_x), len(self.free_z)
        x = [xp(float(a)) for a in self.ctx.x]
        z = [xp(float(a)) for a in self.ctx.z]
        u = [xp(float(a)) for a in self.u_start]
        for k, i in enumerate(self.free_x):
            x[i] = v[k]
        for k, i in enumerate(self.free_z):
            z[i] = v[nfx + k]
        for k, i in enumerate(self.free_u):
            u[i] = v[nfx + nfz + k]
        return x, z, u

    # -- CasADi ------------------------------------------------------------------------------
    def casadi_residual(self) -> Any:
        import casadi as ca
        fs = self.fs
        v = ca.SX.sym("v", self.v0.size)
        xl, zl, ul = self.split([v[k] for k in range(self.v0.size)], ca.SX)
        x, z, u = (ca.vertcat(*e) if e else ca.SX(0, 1) for e in (xl, zl, ul))
        outs = [_measure(fs, s)[k] for s, _ in self.targets for k in s.index]
        y = ca.vertcat(*outs) if outs else ca.SX(0, 1)
        znext = hit_expression(fs, list(range(len(fs.updates)))) if self.free_z else ca.SX(0, 1)
        sub = ca.Function("trim_eval", fs.args, [fs.xdot, znext, y])
        xdot, zn, yv = sub(self.ctx.t, x, z, u, fs.p0)
        target = np.concatenate([val for _, val in self.targets]) if self.targets else np.zeros(0)
        r = ca.vertcat(xdot[self.rows] if self.rows else ca.SX(0, 1),
                       (zn - z)[self.free_z] if self.free_z else ca.SX(0, 1), yv - target)
        self._residual = ca.Function("trim_residual", [v], [r])
        return self._residual

    # -- numeric (scipy) ---------------------------------------------------------------------
    def numeric(self) -> Any:
        """``(v) -> (xdot, outputs by name)`` through the interpreted evaluator."""
        if self._numeric is None:
            from ..sim.evaluator import Evaluator
            current = {"u": self.u_start.copy()}
            shapes = layout_of(self.diagram).input_shapes

            def source(name: str, start: int, n: int, shape: tuple[int, ...]) -> Any:
                return lambda t: current["u"][start:start + n].reshape(shape)

            inputs = {name: source(name, self.offsets[name], int(np.prod(sh)) if sh else 1, sh)
                      for name, sh in shapes.items()}
            ev = Evaluator(self.diagram, self.ctx, inputs=inputs)
            flat = self.diagram.flat
            refs = {name: ref for name, ref in flat.outputs.items()}
            for s, _ in self.targets:
                refs[s.base] = s.ref if s.kind == "signal" else flat.outputs[s.base]
            D = np.zeros(self.nx)

            def evaluate(v: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
                x, z, u = self.split(v, float)
                current["u"] = np.asarray(u, dtype=float)
                ev.E[:] = x
                if len(z):
                    ev.Z[:] = z
                    ev.load_held()  # consumers read held outputs from copies made at hits
                ev.eval_all(self.ctx.t, D)
                return D.copy(), {n: np.asarray(ev.V[ev.port_index[r]], dtype=float).ravel() for n, r in refs.items()}

            self._numeric = (ev, evaluate)
        return self._numeric

    def residual_values(self, v: np.ndarray) -> np.ndarray:
        """Residuals at ``v``: derivatives and outputs through the interpreted evaluator (an independent check
        of the CasADi solve), the discrete fixed point through the CasADi instant map."""
        _, evaluate = self.numeric()
        xdot, outs = evaluate(v)
        nxr = len(self.rows)
        zrows = np.array(self._residual(v).full()).ravel()[nxr:nxr + len(self.free_z)] if self.free_z else []
        parts = [xdot[self.rows], np.asarray(zrows, dtype=float)]
        parts += [outs[s.base][list(s.index)] - val for s, val in self.targets]
        return np.concatenate(parts) if parts else np.zeros(0)

    # -- result ------------------------------------------------------------------------------
    def point(self, v: np.ndarray, how: str) -> OperatingPoint:
        ev, evaluate = self.numeric()
        ev.start(self.ctx)
        try:
            xdot, outs = evaluate(v)
            r = self.residual_values(v)
        finally:
            ev.stop()
        x, z, u = self.split(v, float)
        ctx = self.ctx.copy()
        ctx.x[:] = x
        ctx.z[:] = z
        lay = layout_of(self.diagram)
        for name, start in self.offsets.items():
            sh = lay.input_shapes[name]
            n = int(np.prod(sh)) if sh else 1
            ctx.inputs[name] = np.asarray(u[start:start + n], dtype=float).reshape(sh)
        values = {f.name: getattr(ctx, f.name) for f in fields(Context)}
        states = {path: ctx.x[s.start:s.stop].reshape(s.shape).copy() for path, s in lay.x_slots.items()}
        outputs = {n: val.reshape(_shape_of(self.diagram, n)) if n in self.diagram.flat.outputs else val
                   for n, val in outs.items()}
        return OperatingPoint(**values, states=states, outputs=outputs, derivatives=xdot,
                              residual=float(np.max(np.abs(r))) if r.size else 0.0, method=how)


def _shape_of(diagram: Any, name: str) -> tuple[int, ...]:
    ref = diagram.flat.outputs[name]
    return tuple(diagram.flat.leaves[ref[0]].output_ports[ref[1]].shape)


def _measure(fs: Any, s: Selection) -> Any:
    if s.kind == "output":
        return fs.outputs[s.base]
    assert s.ref is not None
    return fs.signals[f"{s.ref[0]}.{s.ref[1]}"]


def _names(diagram: Any, names: Any, kinds: tuple[str, ...], keyword: str) -> list[Selection]:
    if isinstance(names, str):
        names = [names]
    out = []
    for n in names:
        s = select(diagram, n, kinds, keyword)
        if len(kinds) > 1:
            other = [k for k in kinds if k != s.kind]
            try:
                select(diagram, n, tuple(other), keyword)
            except UnknownNameError:
                pass
            else:
                raise UnknownNameError(f"{keyword}: {n!r} names both a state and a diagram input; rename one",
                                       port=n)
        out.append(s)
    return out


def _flat(lay: Any, s: Selection) -> list[int]:
    start = lay.x_slots[s.base].start
    return [start + i for i in s.index]


def _component_names(base: str, n: int, shape: tuple[int, ...], index: Sequence[int] | None = None) -> list[str]:
    if shape == ():
        return [base]
    return [f"{base}[{i}]" for i in (index if index is not None else range(n))]


def _check_structure(problem: _Problem, residual: Any, tol: float) -> bool:
    """Refuse residuals no unknown can move (and that are not zero); True if Newton's Jacobian can be regular.

    A row of the Jacobian that is structurally zero is an equation no free variable enters: its value
    is what it is. CasADi's Newton solver fails on such a system with a raw RuntimeError ("structurally
    rank-deficient").
    """
    import casadi as ca
    nv, nr = problem.v0.size, residual.size1_out(0)
    if nr == 0:
        return False
    v = ca.SX.sym("v", nv)
    jac = ca.jacobian(residual(v), v)
    moved = set(jac.sparsity().get_triplet()[0]) if nv else set()
    r0 = np.array(residual(problem.v0).full(), dtype=float).ravel()
    stuck = [i for i in range(nr) if i not in moved and not abs(r0[i]) <= tol]
    if stuck:
        listed = ", ".join(f"{problem.names[i]} = {r0[i]:.6g}" for i in stuck[:6]) + (", ..." if len(stuck) > 6 else "")
        raise OperatingPointError(
            f"trim: no operating point exists: {listed} depend{'s' if len(stuck) == 1 else ''} on no free state or "
            f"input, so nothing can make {'it' if len(stuck) == 1 else 'them'} zero; free an input that drives "
            f"{'it' if len(stuck) == 1 else 'them'} (free=[...]), change the parameters, or name such states in "
            f"unconstrained=[...] (a position under a constant speed)", residual=r0, names=problem.names,
            point=problem.point(problem.v0, "none"))
    return nv == nr and ca.sprank(jac.sparsity()) == nv


def _solve_casadi(residual: Any, v0: np.ndarray, tol: float, max_iter: int, verbose: bool = False,
                  square: bool = True) -> tuple[np.ndarray, str]:
    import casadi as ca
    nv = v0.size
    nr = residual.size1_out(0)
    if nv == 0:
        return v0, "none"
    v = ca.SX.sym("v", nv)
    r = residual(v)

    def norm(w: np.ndarray) -> float:
        val = np.array(residual(w).full()).ravel()
        return float(np.max(np.abs(val))) if val.size else 0.0

    # CasADi warns on every NaN/Inf met while searching (dozens for an infeasible problem): shown only if asked
    shown = {"show_eval_warnings": bool(verbose)}
    if nr == nv and square:  # a structurally singular Jacobian makes CasADi's Newton refuse to start
        rf = ca.rootfinder("trim_newton", "newton", ca.Function("g", [v], [r]),
                           {"error_on_fail": False, "abstol": tol * 1e-3, "max_iter": max_iter, **shown})
        w = np.array(rf(v0).full()).ravel()
        if np.all(np.isfinite(w)) and norm(w) <= tol:
            return w, "newton"
        _log.debug("trim: Newton's method did not converge (residual %.3g); trying IPOPT",
                   norm(w) if np.all(np.isfinite(w)) else float("nan"))
    quiet = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose), "ipopt.sb": "yes",
             "ipopt.max_iter": max_iter, "ipopt.tol": tol * 1e-2, "ipopt.constr_viol_tol": tol * 1e-2,
             "error_on_fail": False, **shown}
    if not nr:
        return v0, "none"
    if nr < nv:  # more unknowns than equations: the point closest to the guess that meets them (Simulink's trim)
        solver = ca.nlpsol("trim_ipopt", "ipopt", {"x": v, "f": 0.5 * ca.sumsqr(v - v0), "g": r}, quiet)
        sol = solver(x0=v0, lbg=0, ubg=0)
        w = np.array(sol["x"].full()).ravel()
        if np.all(np.isfinite(w)) and norm(w) <= tol:
            return w, "ipopt"
        _log.debug("trim: IPOPT found no point meeting the constraints (%s); least squares next",
                   solver.stats().get("return_status"))
    # more equations than unknowns, or no solution found: least squares (zero residual if a point exists;
    # otherwise the smallest residual, for the error report)
    solver = ca.nlpsol("trim_lsq", "ipopt", {"x": v, "f": 0.5 * ca.sumsqr(r)}, quiet)
    w = np.array(solver(x0=v0)["x"].full()).ravel()
    return (w if np.all(np.isfinite(w)) else v0), "ipopt"


def _solve_scipy(problem: _Problem, tol: float, max_iter: int) -> tuple[np.ndarray, str]:
    from scipy.optimize import least_squares

    v0 = problem.v0
    if v0.size == 0:
        return v0, "none"
    ev, _ = problem.numeric()
    ev.start(problem.ctx)
    try:
        sol = least_squares(problem.residual_values, v0, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=max_iter * max(1, v0.size) * 10)
    finally:
        ev.stop()
    return sol.x, "scipy"
