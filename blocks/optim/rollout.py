"""``blocks.differentiable``: a fixed-step run of a diagram as a CasADi function of its parameters.

The run is the fused path's: the compiled loop of ``simulate(..., fused=True)`` calls one step
function per grid column (:mod:`blocks.compiled.kernel`: the discrete work due at the column,
then one RK4 or Euler step, and the recorded signals at the column after the updates); here the
same step function is chained with ``casadi.Function.mapaccum`` over the same grid
(:func:`blocks.compiled.kernel_runs.grid` gives times, step lengths and update flags). The samples are
therefore the fused path's bit for bit, and CasADi differentiates them exactly (forward or
reverse mode, any order).

The parameters that are not free, the rest of the initial state and the constant inputs are
inputs of the function too, so one compiled function serves every experiment on the same grid
and a warm start (another process) loads it from the disk cache without fusing the diagram.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..context import Context, layout_of
from ..errors import ParameterError, SolverConfigError, SymbolicUnsupportedError, UnknownNameError, suggest

__all__ = ["Rollout", "differentiable", "SwitchingParameterWarning", "free_indices"]


class SwitchingParameterWarning(UserWarning):
    """A parameter that only switches the model (a Step's time): its AD derivative is 0, the true one is not.

    Such a parameter enters the run through comparisons alone; its column of every derivative is
    computed by central finite differences of the rollout instead (step: a few grid steps).
    """


def free_indices(fs: Any, names: Sequence[str]) -> tuple[list[str], list[int]]:
    """Element names and indices into the fused parameter vector of the parameters ``names``.

    ``"plant.A"`` frees every entry of a parameter (row-major), ``"plant.A[1,0]"`` one entry.

    Raises
    ------
    UnknownNameError
        For a name that is neither a parameter nor an entry of one.
    """
    elems, idx = [], []
    where = {n: i for i, n in enumerate(fs.param_names)}
    for name in names:
        if name in fs.param_slices:
            sl = fs.param_slices[name]
            elems += fs.param_names[sl]
            idx += list(range(sl.start, sl.stop))
        elif name.replace(" ", "") in where:
            elems.append(name.replace(" ", ""))
            idx.append(where[name.replace(" ", "")])
        else:
            raise UnknownNameError(f"the diagram has no parameter '{name}'" + suggest(name, fs.param_slices)
                                   + " (give 'block.parameter', or 'block.parameter[i,j]' for one entry)",
                                   parameter=name)
    if len(set(idx)) != len(idx):
        raise ParameterError(f"a parameter entry is named twice in {list(names)}", parameter=str(names[0]))
    return elems, idx


@dataclass
class Rollout:
    """A differentiable fixed-step run (see :func:`differentiable`).

    Attributes
    ----------
    function : casadi.Function
        ``function(theta, x0_free, p, x0, z0, u) -> samples``: ``theta`` the free parameter
        entries (``names`` order), ``x0_free`` the initial states of the ``x0_free`` blocks, then
        the whole parameter vector (its free entries replaced by ``theta``), initial states and
        constant inputs; ``samples`` is (len(times), n_rows), one row per grid column.
    names : list of str
        One name per entry of ``theta`` (``"plant.A[0,1]"``).
    theta0 : ndarray
        The free entries' values in the context the rollout was built from.
    times : ndarray
        The grid: ``t0 + k dt`` and the final instant.
    signals : dict of str to (slice, shape)
        Columns of each recorded signal in ``samples``, and its port shape.
    x0_names : list of str
        One name per entry of ``x0_free`` (``"msd.x[0]"``).
    context : Context
        The context the rollout was built from (the values of everything not free).
    index, x0_index : list of int
        Positions of the free entries in the fused parameter vector and in the state.
    switching : list of str
        Entries whose derivatives are taken by finite differences (:class:`SwitchingParameterWarning`).
    dt : float
        The step [s].
    parts : tuple
        ``(step, constants, hs, flags)``: the fused step, its per-run constants and the grid's step
        lengths and update flags (for :meth:`cost_function`).
    """

    function: Any
    names: list[str]
    theta0: np.ndarray
    times: np.ndarray
    signals: dict[str, tuple[slice, tuple[int, ...]]]
    x0_names: list[str]
    context: Context = field(repr=False)
    index: list[int] = field(repr=False)
    x0_index: list[int] = field(repr=False)
    switching: list[str] = field(default_factory=list)
    dt: float = 0.0
    parts: Any = field(default=None, repr=False)

    def base(self, params: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None,
             context: Context | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The fixed inputs ``(p, x0, z0, u)`` of :attr:`function` for a context with overrides.

        Parameters
        ----------
        params : dict, optional
            Parameter overrides (any parameter of the diagram).
        inputs : dict, optional
            Constant top-level inputs.
        context : Context, optional
            Start from this context instead of the rollout's.
        """
        from ..symbolic.fusion import flat_inputs, flat_params
        ctx = (context or self.context).copy()
        for path, value in (params or {}).items():
            ctx.set_parameter(path, value)
        if params:
            ctx.check_parameters()
        if inputs:
            ctx.inputs.update({k: np.asarray(v, dtype=float) for k, v in inputs.items()})
        d = ctx.diagram
        return flat_params(d, ctx), np.array(ctx.x, float).ravel(), np.array(ctx.z, float).ravel(), flat_inputs(d, ctx)

    def samples(self, theta: Any = None, x0_free: Any = None, base: tuple | None = None) -> np.ndarray:
        """The recorded samples, (len(times), n_rows), at ``theta`` (default :attr:`theta0`).

        Parameters
        ----------
        theta : array_like, optional
            The free entries.
        x0_free : array_like, optional
            The initial states of the ``x0_free`` blocks (default: the context's).
        base : tuple, optional
            ``(p, x0, z0, u)`` from :meth:`base` (default: the rollout's context).
        """
        p, x0, z0, u = base if base is not None else self.base()
        th = self.theta0 if theta is None else np.asarray(theta, dtype=float).ravel()
        xf = x0[self.x0_index] if x0_free is None else np.asarray(x0_free, dtype=float).ravel()
        return np.array(self.function(th, xf, p, x0, z0, u))

    def __call__(self, params: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
        """The recorded signals ``{name: (len(times),) + shape}`` at parameter values ``params``.

        Parameters
        ----------
        params : dict, optional
            Values of names given to :func:`differentiable` (or of their entries); the others keep
            the context's.
        """
        theta = self.theta0.copy()
        for name, value in (params or {}).items():
            pos = self._positions(name)
            theta[pos] = np.asarray(value, dtype=float).ravel()
        S = self.samples(theta)
        return {k: S[:, sl].reshape((len(self.times),) + shape) for k, (sl, shape) in self.signals.items()}

    def jacobian(self, theta: Any = None, x0_free: Any = None, base: tuple | None = None) -> np.ndarray:
        """d samples / d theta, shape (len(times), n_rows, len(theta)): exact (forward mode).

        The columns of :attr:`switching` entries are central differences over two steps.

        Parameters
        ----------
        theta, x0_free, base
            As for :meth:`samples`.
        """
        import casadi as ca
        if not hasattr(self, "_jac"):
            f = self.function
            ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
            self._jac = ca.Function("rollout_jacobian", ins, [ca.jacobian(ca.vec(f(*ins).T), ins[0])])
        p, x0, z0, u = base if base is not None else self.base()
        th = self.theta0 if theta is None else np.asarray(theta, dtype=float).ravel()
        xf = x0[self.x0_index] if x0_free is None else np.asarray(x0_free, dtype=float).ravel()
        J = np.array(self._jac(th, xf, p, x0, z0, u)).reshape(len(self.times), -1, len(th))
        for j in [self.names.index(n) for n in self.switching]:
            h = max(2.0 * self.dt, 1e-6 * abs(th[j]))
            tp, tm = th.copy(), th.copy()
            tp[j] += h
            tm[j] -= h
            J[:, :, j] = (self.samples(tp, xf, (p, x0, z0, u)) - self.samples(tm, xf, (p, x0, z0, u))) / (2 * h)
        return J

    def cost_function(self, cost: Any) -> Any:
        """``(theta, x0_free, p, x0, z0, u) -> (J, dJ/dtheta, dJ/dx0_free)`` for ``J = cost(samples)``.

        The gradient is a discrete adjoint over the fused step (:mod:`blocks.optim.adjoint`): a few
        runs' cost whatever the number of parameters. Compile it with
        :func:`blocks.compiled.compile.compile_function` for speed.

        Parameters
        ----------
        cost : callable
            ``cost(samples) -> scalar``, with ``samples`` a CasADi MX of shape (len(times), n_rows).
        """
        import casadi as ca

        from .adjoint import cost_gradient
        step, constants, hs, flags = self.parts
        f = self.function
        theta, xf, p, x0, z0, u = (ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in()))
        pf = _with_entries(p, self.index, theta)
        xs = _with_entries(x0, self.x0_index, xf)
        J, g, gx, _ = cost_gradient(step, constants, self.times, hs, flags, theta, xs, z0, pf, u, xf,
                                    self.x0_index, cost)
        return ca.Function("rollout_cost", [theta, xf, p, x0, z0, u], [J, g, gx],
                           ["theta", "x0_free", "p", "x0", "z0", "u"], ["J", "dJ_dtheta", "dJ_dx0_free"])

    def _positions(self, name: str) -> list[int]:
        hits = [i for i, n in enumerate(self.names) if n == name or n.startswith(name + "[")]
        if not hits:
            raise UnknownNameError(f"'{name}' is not a free parameter of this rollout" + suggest(name, self.names)
                                   + f" (free: {', '.join(self.names)})", parameter=name)
        return hits


def differentiable(diagram: Any, params: Sequence[str], *, t_final: float, record: Sequence[str] | None = None,
                   dt: float | None = None, solver: str = "rk4", x0_free: Sequence[str] = (),
                   context: Context | None = None) -> Rollout:
    """A fixed-step run of ``diagram`` as a CasADi function of the parameters ``params``.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic (as for ``simulate(..., fused=True)``).
    params : list of str
        The free parameters: ``"block.name"`` (every entry) or ``"block.name[i,j]"`` (one entry).
    t_final : float
        End time [s]; the run starts at the context's time.
    record : list of str, optional
        Output ports to sample (default every output).
    dt : float, optional
        Step [s] (default 1e-3).
    solver : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ``"heun"``, ``"ralston3"``, ``"rk38"``).
    x0_free : list of str
        Blocks whose initial continuous state is an input of the function (``x0_free``).
    context : Context, optional
        The values of everything not free (default: the diagram's default context).

    Returns
    -------
    Rollout
        ``rollout(params)`` gives the signals; ``rollout.function`` is the CasADi function.

    Raises
    ------
    UnknownNameError
        For a parameter or block the diagram does not have.
    SymbolicUnsupportedError
        For a numeric-only block, an event with a reset map or a terminal event (the length of
        the run would depend on the parameters).
    ParameterError
        For a free parameter that sets an initial state (free the block's state with ``x0_free``).

    Warns
    -----
    SwitchingParameterWarning
        For a parameter that only switches the model (its derivatives are finite differences).
    """
    import casadi as ca

    from ..compiled.kernel import Loop, flat_step
    from ..compiled.kernel_runs import grid
    from ..sim.recorder import resolve_signals
    from ..solver_config import SolverConfig
    from ..symbolic.fusion import fuse

    cfg = SolverConfig(solver=solver, dt=dt, fused=True)
    ctx = context.copy() if context is not None else Context.default(diagram)
    fs = fuse(diagram, ctx)
    for path, ev, _ in fs.guards:
        if ev.reset is not None or ev.terminal:
            what = "a reset map" if ev.reset is not None else "a terminal flag"
            raise SymbolicUnsupportedError(
                f"event '{ev.name}' of block '{path}' has {what}: its time would depend on the parameters, and "
                f"event-time sensitivities are not implemented; differentiate a model without it (or estimate "
                f"with finite differences over simulate(params=...))", block=path)
    names, index = free_indices(fs, list(params))
    _refuse_initial_state_parameters(diagram, ctx, list(params))
    lay = layout_of(diagram)
    x0_index: list[int] = []
    x0_names: list[str] = []
    for block in x0_free:
        if block not in lay.x_slots:
            raise UnknownNameError(f"x0_free: no block with a continuous state at '{block}'"
                                   + suggest(block, lay.x_slots), block=block)
        s = lay.x_slots[block]
        x0_index += list(range(s.start, s.stop))
        x0_names += fs.state_names[s.start:s.stop]
    chosen = resolve_signals(diagram, record)
    rows: list[int] = []
    signals: dict[str, tuple[slice, tuple[int, ...]]] = {}
    for name, (leaf, port) in chosen.items():
        sl = fs.signal_slices[f"{leaf}.{port}"]
        signals[name] = (slice(len(rows), len(rows) + sl.stop - sl.start),
                         tuple(diagram.flat.leaves[leaf].output_ports[port].shape))
        rows += list(range(sl.start, sl.stop))
    t0 = float(ctx.t)
    if not float(t_final) > t0:
        raise SolverConfigError(f"t_final ({t_final}) must be after the start time ({t0})", parameter="t_final")
    times, hs, flags = grid(Loop.of(fs), float(t_final), cfg.dt, t0)
    step, constants = diagram.cached(("rollout_step", cfg.solver, tuple(rows)),
                                     lambda: flat_step(fs, cfg.solver, rows))
    n = len(times)
    theta = ca.MX.sym("theta", len(index))
    xf = ca.MX.sym("x0_free", len(x0_index))
    p = ca.MX.sym("p", fs.p.numel())
    x0 = ca.MX.sym("x0", fs.x.numel())
    z0 = ca.MX.sym("z0", fs.z.numel())
    u = ca.MX.sym("u", fs.u.numel())
    pf = _with_entries(p, index, theta)
    xs = _with_entries(x0, x0_index, xf)
    e = constants(u, pf)
    from .adjoint import carried_step
    chain = carried_step(step).mapaccum("rollout_steps", n, [0, 1, 2], [0, 1, 2])
    fl = ca.DM(flags) if flags.size else ca.DM(0, n)
    _, _, _, cols = chain(xs, z0, e, ca.DM(times).T, ca.DM(hs).T, fl)
    fn = ca.Function("rollout", [theta, xf, p, x0, z0, u], [cols.T],
                     ["theta", "x0_free", "p", "x0", "z0", "u"], ["samples"])
    switching = _switching(fs, index, names)
    if switching:
        warnings.warn(f"parameter(s) {', '.join(switching)} only switch the model (a time of a step, a threshold): "
                      f"their exact derivative through the fixed-step run is 0 while the true one is not; their "
                      f"derivatives are central finite differences of the run (a step of a few dt)",
                      SwitchingParameterWarning, stacklevel=2)
    return Rollout(fn, names, ca_vector(fs.p0)[index], times, signals, x0_names, ctx, index, x0_index,
                   switching, cfg.dt, (step, constants, hs, flags))


def ca_vector(v: Any) -> np.ndarray:
    """``v`` as a flat float array."""
    return np.asarray(v, dtype=float).ravel()


def _with_entries(vec: Any, index: list[int], values: Any) -> Any:
    """``vec`` with the entries ``index`` replaced by ``values`` (exact: no arithmetic)."""
    import casadi as ca
    if not index:
        return vec
    pieces = [vec[i] for i in range(vec.numel())]
    for j, i in enumerate(index):
        pieces[i] = values[j]
    return ca.vertcat(*pieces)


def _switching(fs: Any, index: list[int], names: list[str]) -> list[str]:
    """Free entries the step depends on only through comparisons: every derivative is a zero constant."""
    import casadi as ca
    exprs = [fs.xdot, ca.vertcat(*fs.signals.values()) if fs.signals else ca.SX(0, 1)]
    exprs += [zn for _, _, _, zn in fs.updates if zn is not None]
    if fs.hit is not None:
        flags = ca.SX.sym("flags", len(fs.updates))
        exprs.append(fs.hit(fs.t, fs.x, fs.z, fs.u, fs.p, flags))
    allx = ca.vertcat(*[ca.vec(e) for e in exprs])
    out = []
    for name, i in zip(names, index):
        pi = fs.p[i]
        if ca.depends_on(allx, pi) and ca.jacobian(allx, pi).is_zero():
            out.append(name)
    return out


def _refuse_initial_state_parameters(diagram: Any, ctx: Context, params: list[str]) -> None:
    """A free parameter that sets an initial state (a StateSpace's ``x0``) would need the state to follow it."""
    base = np.array(ctx.x, dtype=float).copy()
    for name in params:
        path = name.split("[")[0]
        trial = ctx.copy()
        value = np.asarray(trial.get_parameter(path), dtype=float)
        try:
            trial.set_parameter(path, value * 1.01 + 0.01)
        except Exception:  # a check refuses the trial value: then it cannot be told; assume it does not
            continue
        if not np.array_equal(np.asarray(trial.x, dtype=float), base):
            block = path.rpartition(".")[0]
            raise ParameterError(f"parameter '{path}' sets the initial state of block '{block}': free the state "
                                 f"itself with x0_free=['{block}'] instead", parameter=path, block=block)
