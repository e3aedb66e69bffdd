"""``blocks.estimate``: parameters (and initial states) of a diagram from measured signals.

The residuals of every experiment (model samples at the measured times minus the data, divided
by the noise level) come from the compiled rollout (:mod:`.residuals`) with their exact
Jacobian; Levenberg-Marquardt (:mod:`.lsq`) or IPOPT with the exact Hessian minimises them.
Parameters declared :func:`blocks.positive` are optimised as ``log(value)``, so an iterate never
leaves their domain. The covariance is the Gauss-Newton one, ``s^2 (J^T J)^-1`` at the solution
(``s`` the noise level given, or estimated as ``sqrt(SSR / (n - p))``).
"""

from __future__ import annotations

import time as _time
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..context import Context, layout_of
from ..errors import ParameterError, SolverConfigError, UnknownNameError, suggest
from .unknowns import params_dict, positive_entries, unknowns

__all__ = ["Experiment", "Estimate", "estimate"]


@dataclass
class Experiment:
    """One experiment: measured signals, and what was set for it.

    Attributes
    ----------
    data : dict of str to (t, y)
        Measured samples per output port: times [s], shape (n,), and values, shape (n,) or
        (n,) + the port's shape.
    params : dict
        Parameter values of this experiment (an input's amplitude...), as ``simulate(params=...)``.
    inputs : dict
        Constant values of top-level diagram inputs.
    x0 : dict of str to array_like
        Known initial continuous states of blocks (the others: the context's, or unknown with
        ``x0_free``).
    noise : float or dict, optional
        Standard deviation of the measurement noise (per signal with a dict); default: the
        ``noise`` of :func:`estimate`.
    """

    data: dict[str, Any]
    params: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)
    x0: dict[str, Any] = field(default_factory=dict)
    noise: Any = None


@dataclass
class Estimate:
    """The result of :func:`estimate`.

    Attributes
    ----------
    params : dict
        The estimated parameters, ready for ``simulate(params=...)`` (a matrix with some entries
        free comes back whole).
    values, std_errors : dict of str to float
        Per free entry (``"msd.m"``, ``"plant.A[0,1]"``, ``"msd.x[0]@0"`` for experiment 0's
        initial state): the estimate and its standard error.
    names : list of str
        The free entries, in the order of ``covariance``.
    covariance, correlation : ndarray
        Gauss-Newton covariance of the estimates and its correlation matrix.
    fisher_condition : float
        Condition number of the Fisher information ``J^T J / s^2`` (large: some combination of
        the unknowns is not identifiable from the data).
    x0 : list of dict
        Per experiment, the initial states of the ``x0_free`` blocks.
    noise : float
        The noise level used for the standard errors (given, or estimated from the residuals).
    residuals : ndarray
        The weighted residuals at the solution, every experiment's, concatenated.
    results : list of Result
        Each experiment re-simulated (``simulate``) with the estimates; ``result`` is the first.
    stats : dict
        ``method``, ``iterations``, ``evaluations``, ``rejected_nonfinite``, ``converged``,
        ``message``, ``cost``, ``compile_s``, ``solve_s``.
    """

    params: dict[str, Any]
    values: dict[str, float]
    std_errors: dict[str, float]
    names: list[str]
    covariance: np.ndarray
    correlation: np.ndarray
    fisher_condition: float
    x0: list[dict[str, np.ndarray]]
    noise: float
    residuals: np.ndarray
    results: list[Any]
    stats: dict[str, Any]

    @property
    def result(self) -> Any:
        """The first experiment's fitted run."""
        return self.results[0]


def _experiments(data: Any) -> list[Experiment]:
    if isinstance(data, Experiment):
        return [data]
    if isinstance(data, dict):
        return [Experiment(dict(data))]
    out = []
    for e in data:
        out.append(e if isinstance(e, Experiment) else Experiment(dict(e)))
    if not out:
        raise SolverConfigError("estimate() needs at least one experiment's data", parameter="data")
    return out


def _noise_weights(exp: Experiment, default: Any) -> tuple[np.ndarray, bool]:
    noise = exp.noise if exp.noise is not None else default
    w = []
    for name in sorted(exp.data):
        y = np.asarray(exp.data[name][1], dtype=float)
        s = noise.get(name) if isinstance(noise, dict) else noise
        w.append(np.full(y.size, 1.0 if s is None else 1.0 / float(s)))
    return np.concatenate(w), noise is not None


def estimate(diagram: Any, data: Any, params: Any, *, dt: float | None = None, solver: str = "rk4",
             x0_free: Sequence[str] = (), noise: Any = None, loss: str = "l2", method: str = "lm",
             log_scale: bool | None = None, max_iter: int = 100, huber_delta: float = 1.345,
             context: Context | None = None, simulate_fit: bool = True) -> Estimate:
    """Estimate parameters (and initial states) of ``diagram`` from measured signals.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic.
    data : dict, Experiment or list of them
        ``{"msd.y": (t, y)}`` for one experiment, or a list of :class:`Experiment` (each with its
        own parameter values, inputs and initial states). Each run starts at the context's time
        and ends at its last sample.
    params : dict or list of str
        The unknowns: ``{"msd.m": 2.0}`` (a guess), ``{"msd.m": (0.1, 10)}`` (bounds; the guess their
        geometric mean), ``{"msd.m": (2.0, 0.1, 10)}`` (both), or names (the context's values).
        ``"plant.A[0,1]"`` frees one entry of a matrix.
    dt : float, optional
        Step [s]; default: the smallest sample spacing divided into steps of at most 10 ms.
    solver : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ``"heun"``, ``"ralston3"``, ``"rk38"``).
    x0_free : list of str
        Blocks whose initial continuous state is unknown (one unknown per experiment).
    noise : float or dict, optional
        Measurement noise standard deviation (per signal with a dict); default: estimated.
    loss : {"l2", "huber"}
        Least squares, or the Huber loss (residuals beyond ``huber_delta`` noise levels count linearly).
    method : {"lm", "ipopt"}
        Levenberg-Marquardt on the exact Jacobian, or IPOPT with the exact Hessian.
    log_scale : bool, optional
        Optimise positive parameters (declared :func:`blocks.positive`) as their logarithm
        (default True).
    max_iter : int
        Iterations at most.
    huber_delta : float
        The Huber loss's threshold, in noise levels.
    context : Context, optional
        Values of everything else (default: the diagram's default context).
    simulate_fit : bool
        Re-simulate each experiment with the estimates (``Estimate.results``).

    Returns
    -------
    Estimate

    Raises
    ------
    UnknownNameError
        For an unknown parameter, block or signal name.
    SolverConfigError
        For bad options or samples outside the run.
    """
    from .cache import compiled_function
    from .residuals import data_key, default_dt, residual_function
    from .rollout import SwitchingParameterWarning, differentiable
    from ..sim.recorder import resolve_signals
    from ..solver_config import SolverConfig
    if loss not in ("l2", "huber"):
        raise SolverConfigError(f"loss must be 'l2' or 'huber', got {loss!r}", parameter="loss")
    if method not in ("lm", "ipopt"):
        raise SolverConfigError(f"method must be 'lm' (Levenberg-Marquardt) or 'ipopt', got {method!r}",
                                parameter="method")
    started = _time.perf_counter()
    base_ctx = context.copy() if context is not None else Context.default(diagram)
    exps = _experiments(data)
    names, guess, lo, hi = unknowns(diagram, base_ctx, params)
    lay = layout_of(diagram)
    for b in x0_free:
        if b not in lay.x_slots:
            raise UnknownNameError(f"x0_free: no block with a continuous state at '{b}'" + suggest(b, lay.x_slots),
                                   block=b)
    t0 = float(base_ctx.t)
    for e in exps:
        resolve_signals(diagram, list(e.data))  # unknown signal names: the recorder's typed error
    step = float(dt) if dt is not None else default_dt([np.asarray(e.data[k][0]) for e in exps for k in e.data], t0)
    step = SolverConfig(solver=solver, dt=step, fused=True).dt
    positive = positive_entries(diagram, names) if log_scale is not False else np.zeros(len(guess), bool)
    if np.any(positive & (guess <= 0)):
        bad = names[0]
        raise ParameterError(f"the guess of a positive parameter ({bad}) must be > 0", parameter=bad)
    # per experiment: its context, the compiled residuals, the measured values and weights
    setups, costs = [], []
    compile_s = 0.0
    switching: list[str] = []
    for k, e in enumerate(exps):
        ctx = base_ctx.copy()
        for path, value in e.params.items():
            ctx.set_parameter(path, value)
        if e.params:
            ctx.check_parameters()
        for block, value in e.x0.items():
            if block not in lay.x_slots:
                raise UnknownNameError(f"experiment {k}: x0 of '{block}', which has no continuous state"
                                       + suggest(block, lay.x_slots), block=block)
            s = lay.x_slots[block]
            ctx.x[s.start:s.stop] = np.asarray(value, dtype=float).ravel()
        if e.inputs:
            ctx.inputs.update({kk: np.asarray(v, dtype=float) for kk, v in e.inputs.items()})
        t_end = max(float(np.max(np.asarray(e.data[s][0]))) for s in e.data)
        key = ("estimate", solver, step, t0, t_end, tuple(names), tuple(x0_free), tuple(sorted(e.data)),
               data_key(e.data))

        def build(ctx=ctx, t_end=t_end, e=e):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                ro = differentiable(diagram, names, t_final=t_end, record=sorted(e.data), dt=step, solver=solver,
                                    x0_free=list(x0_free), context=ctx)
            fn, n = residual_function(ro, e.data)
            meta = {"index": ro.index, "x0_index": ro.x0_index, "x0_names": ro.x0_names, "n": n,
                    "switching": ro.switching, "entry_names": ro.names}
            return fn, meta

        if method == "ipopt":  # the symbolic residuals: CasADi differentiates them twice
            fn, meta = diagram.cached(("optim_symbolic",) + key, build)
        else:
            fn, meta, info = compiled_function(diagram, key, build, f"the residuals of diagram '{diagram.name}'")
            compile_s += info.get("compile_s", 0.0)
        switching = meta["switching"]
        y = np.concatenate([_measured(e.data[s][1], e.data[s][0]) for s in sorted(e.data)])
        w, known = _noise_weights(e, noise)
        bases = _base(diagram, ctx)
        setups.append((fn, meta, bases, y, w, known, ctx, t_end))
        costs.append((fn, bases + (y, w)))
    if switching:
        warnings.warn(f"parameter(s) {', '.join(switching)} only switch the model (a step's time...): their "
                      f"derivatives are central finite differences of the run", SwitchingParameterWarning,
                      stacklevel=2)
    entry_names = setups[0][1]["entry_names"]
    n_th = len(guess)
    nxf = len(setups[0][1]["x0_index"])
    x0_guess = np.concatenate([s[2][1][s[1]["x0_index"]] for s in setups]) if nxf else np.zeros(0)
    sw_cols = [entry_names.index(n) for n in switching]

    def to_theta(v: np.ndarray) -> np.ndarray:
        th = v[:n_th].copy()
        th[positive] = np.exp(th[positive])
        return th

    def evaluate(v: np.ndarray, with_jac: bool = True) -> tuple[np.ndarray, np.ndarray]:
        th = to_theta(v)
        rs, Js = [], []
        for k, (fn, meta, (p, x0, z0, u), y, w, _, _, _) in enumerate(setups):
            xf = v[n_th + k * nxf:n_th + (k + 1) * nxf]
            r, Jt, Jx = fn(th, xf, p, x0, z0, u, y, w)
            r = np.array(r).ravel()
            Jt = np.array(Jt)
            for j in sw_cols:  # the switching parameters: central differences over a few steps
                h = max(2.0 * step, 1e-6 * abs(th[j]))
                tp, tm = th.copy(), th.copy()
                tp[j] += h
                tm[j] -= h
                Jt[:, j] = (np.array(fn(tp, xf, p, x0, z0, u, y, w)[0]).ravel()
                            - np.array(fn(tm, xf, p, x0, z0, u, y, w)[0]).ravel()) / (2 * h)
            J = np.zeros((len(r), len(v)))
            J[:, :n_th] = Jt * np.where(positive, th, 1.0)  # d theta / d log theta = theta
            if nxf:
                J[:, n_th + k * nxf:n_th + (k + 1) * nxf] = np.array(Jx)
            rs.append(r)
            Js.append(J)
        return np.concatenate(rs), np.vstack(Js)

    v0 = np.concatenate([np.where(positive, np.log(np.where(positive, guess, 1.0)), guess), x0_guess])
    lower = np.concatenate([np.where(positive, np.log(np.where(positive & (lo > 0), lo, 1e-300)), lo),
                            np.full(len(x0_guess), -np.inf)])
    upper = np.concatenate([np.where(positive, np.log(np.where(positive, np.maximum(hi, 1e-300), 1.0)), hi),
                            np.full(len(x0_guess), np.inf)])
    upper[:n_th][positive & np.isinf(hi)] = np.inf
    lower[:n_th][positive & (lo <= 0)] = -np.inf
    t_solve = _time.perf_counter()
    if method == "lm":
        from .lsq import levenberg_marquardt
        sol = levenberg_marquardt(evaluate, v0, lower=lower, upper=upper, max_iter=max_iter, loss=loss,
                                  huber_delta=huber_delta)
        v, r, J, weights = sol.v, sol.r, sol.J, sol.weights
        stats = {"method": "lm", "iterations": sol.iterations, "evaluations": sol.evaluations,
                 "rejected_nonfinite": sol.rejected_nonfinite, "converged": sol.converged, "message": sol.message,
                 "cost": sol.cost}
    else:
        from .ipopt import solve_ipopt
        v, stats = solve_ipopt(costs, v0, lower, upper, n_th, nxf, positive, loss, huber_delta, max_iter)
        r, J = evaluate(v)
        weights = np.ones_like(r)
    solve_s = _time.perf_counter() - t_solve
    theta = to_theta(v)
    # covariance in the natural parameters (not log scale)
    Jn = J.copy()
    Jn[:, :n_th] = J[:, :n_th] / np.where(positive, theta, 1.0)
    Jn = Jn * np.sqrt(weights)[:, None]
    m, q = len(r), len(v)
    all_known = all(s[5] for s in setups)
    s2 = 1.0 if all_known else float(np.sum(weights * r * r) / max(m - q, 1))
    F = Jn.T @ Jn
    cov = s2 * np.linalg.pinv(F)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    ev = np.linalg.eigvalsh(F / s2)
    cond = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    x0_names = setups[0][1]["x0_names"]
    all_names = list(entry_names) + [f"{n}@{k}" for k in range(len(setups)) for n in x0_names]
    full = np.concatenate([theta, v[n_th:]])
    out_params = params_dict(base_ctx, names, theta)
    x0s = []
    for k in range(len(setups)):
        xf = v[n_th + k * nxf:n_th + (k + 1) * nxf]
        d, i = {}, 0
        for b in x0_free:
            s = lay.x_slots[b]
            d[b] = xf[i:i + s.stop - s.start].reshape(s.shape)
            i += s.stop - s.start
        x0s.append(d)
    results = []
    if simulate_fit:
        from ..simulator import simulate
        for k, (fn, meta, bases, y, w, known, ctx, t_end) in enumerate(setups):
            c = ctx.copy()
            for b, val in x0s[k].items():
                s = lay.x_slots[b]
                c.x[s.start:s.stop] = np.asarray(val).ravel()
            results.append(simulate(diagram, t_end, solver=solver, dt=step, context=c, params=out_params,
                                    fused=True, record=sorted(exps[k].data)))
    stats.update(compile_s=compile_s, solve_s=solve_s, wall_time_s=_time.perf_counter() - started, dt=step)
    return Estimate(out_params, dict(zip(all_names, full.tolist())), dict(zip(all_names, sd.tolist())), all_names,
                    cov, corr, cond, x0s, float(np.sqrt(s2)) if not all_known else 1.0, r, results, stats)


def _measured(y: Any, t: Any) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    n = np.size(t)
    if y.shape[0] != n:
        raise SolverConfigError(f"a measured signal has {y.shape[0]} values for {n} sample times", parameter="data")
    return y.reshape(n, -1).ravel()


def _base(diagram: Any, ctx: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from ..symbolic.fusion import flat_inputs, flat_params
    return (flat_params(diagram, ctx), np.array(ctx.x, float).ravel(), np.array(ctx.z, float).ravel(),
            flat_inputs(diagram, ctx))
