"""``blocks.optimize``: parameters of a diagram that minimise an objective subject to requirements.

The objective and the constraints (:mod:`blocks.requirements`) are CasADi expressions of the
differentiable rollout's samples (:func:`blocks.differentiable`); their values and exact
Jacobian are compiled together (``design`` and CasADi's ``jac_design``, found in the library by
``casadi.external``) and IPOPT solves the problem with a limited-memory Hessian. The optimum is
then re-simulated with an adaptive solver, and every requirement evaluated on that run too: the
independent check of what the fixed-step design grid promised.
"""

from __future__ import annotations

import hashlib
import time as _time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..context import Context
from ..errors import SolverConfigError
from .unknowns import params_dict, positive_entries, unknowns

__all__ = ["Design", "optimize"]


@dataclass
class Design:
    """The result of :func:`optimize`.

    Attributes
    ----------
    params : dict
        The optimised parameters, ready for ``simulate(params=...)``.
    values : dict of str to float
        Per free entry, its optimised value.
    objective : float
        The objective at the optimum (design grid).
    requirements : list of dict
        Per requirement: ``requirement``, ``kind``, ``value`` (objective) or ``margin``
        (``-max g``, >= 0 when met) on the design grid, and ``check_value`` / ``check_margin`` on
        the adaptive re-run.
    result, check : Result
        The optimum simulated on the design grid (fused path) and re-run with the adaptive solver.
    stats : dict
        IPOPT's ``iterations``, ``converged``, ``message``; ``compile_s``, ``solve_s``.
    """

    params: dict[str, Any]
    values: dict[str, float]
    objective: float
    requirements: list[dict[str, Any]]
    result: Any
    check: Any
    stats: dict[str, Any]

    @property
    def met(self) -> bool:
        """Whether every constraint holds on the design grid (margin >= 0 to 1e-6 of its scale)."""
        return all(r["margin"] >= -1e-6 for r in self.requirements if r["kind"] == "constraint")


def _signals_dict(S: Any, signals: dict[str, tuple[slice, tuple]], names: Sequence[str]) -> dict[str, Any]:
    out = {}
    for name in names:
        sl, _ = signals[name]
        out[name] = S[:, sl.start:sl.stop] if hasattr(S, "sparsity") else S[:, sl]
    return out


def _evaluate(requirements: Sequence[Any], y: dict[str, Any], t: np.ndarray) -> tuple[Any, Any]:
    import casadi as ca
    obj = 0
    cons = []
    for r in requirements:
        e = r.evaluate(y, t)
        if r.kind == "objective":
            obj = obj + e
        else:
            cons.append(ca.vec(e))
    return obj, (ca.vertcat(*cons) if cons else ca.DM(0, 1))


def optimize(diagram: Any, params: Any, objective: Any, constraints: Sequence[Any] = (), *, t_final: float,
             dt: float | None = None, solver: str = "rk4", context: Context | None = None, log_scale: bool | None = None,
             max_iter: int = 200, tol: float = 1e-8, check_solver: str = "rk45",
             check_tol: tuple[float, float] = (1e-9, 1e-11)) -> Design:
    """Parameters of ``diagram`` that minimise ``objective`` subject to ``constraints``.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic.
    params : dict or list of str
        The design variables, as ``params`` of :func:`blocks.estimate` (guesses and/or bounds).
    objective : Requirement or list of Requirement
        What to minimise (their sum): :class:`~blocks.requirements.ISE`, ``IAE``, ``ITAE``,
        ``Effort``, ``Track``.
    constraints : list of Requirement
        What must hold: :class:`~blocks.requirements.StepResponse`, ``Bound``.
    t_final : float
        End of the design run [s].
    dt : float, optional
        Step of the design run [s] (default 1e-3).
    solver : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ``"heun"``, ``"ralston3"``, ``"rk38"``).
    context : Context, optional
        Values of everything else.
    log_scale : bool, optional
        Optimise positive parameters as their logarithm (default True).
    max_iter : int
        IPOPT iterations at most.
    tol : float
        IPOPT's tolerance.
    check_solver : str
        The adaptive solver of the re-run (``"rk45"``).
    check_tol : (float, float)
        Its ``rtol, atol``.

    Returns
    -------
    Design

    Raises
    ------
    UnknownNameError, SolverConfigError
        For unknown names or bad options.
    """
    import casadi as ca

    from .cache import compiled_function
    from .rollout import differentiable
    from ..simulator import simulate
    from ..solver_config import SolverConfig
    objectives = list(objective) if isinstance(objective, (list, tuple)) else [objective]
    reqs = objectives + list(constraints)
    for r in objectives:
        if r.kind != "objective":
            raise SolverConfigError(f"{r.describe()} is a constraint: pass it in constraints=[...]",
                                    parameter="objective")
    for r in constraints:
        if r.kind != "constraint":
            raise SolverConfigError(f"{r.describe()} is an objective: pass it as objective=", parameter="constraints")
    started = _time.perf_counter()
    ctx = context.copy() if context is not None else Context.default(diagram)
    names, guess, lo, hi = unknowns(diagram, ctx, params)
    positive = positive_entries(diagram, names) if log_scale is not False else np.zeros(len(guess), bool)
    record = sorted({s for r in reqs for s in r.signals})
    step = SolverConfig(solver=solver, dt=dt, fused=True).dt
    from .estimate import _base
    base = _base(diagram, ctx)
    h = hashlib.sha256(repr([r.describe() for r in reqs]).encode())
    for a in base:
        h.update(np.ascontiguousarray(a).tobytes())
    key = ("optimize", solver, step, float(ctx.t), float(t_final), tuple(names), tuple(record),
           tuple(positive.tolist()), h.hexdigest()[:16])

    def build():
        ro = differentiable(diagram, names, t_final=t_final, record=record, dt=step, solver=solver, context=ctx)
        v = ca.MX.sym("v", len(guess))
        th = ca.vertcat(*[ca.exp(v[i]) if positive[i] else v[i] for i in range(len(guess))])
        p, x0, z0, u = (ca.DM(a) for a in base)
        S = ro.function(th, ca.DM(0, 1), p, x0, z0, u)
        obj, g = _evaluate(reqs, _signals_dict(S, ro.signals, record), ro.times)
        f = ca.Function("design", [v], [obj, g])
        return (f, f.jacobian()), {"times": ro.times, "signals": ro.signals, "n_g": int(g.numel())}

    fn, meta, info = compiled_function(diagram, key, build, f"the design problem of diagram '{diagram.name}'")
    v = ca.MX.sym("v", len(guess))
    J, g = fn(v)
    n_g = meta["n_g"]
    opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": tol,
            "ipopt.hessian_approximation": "limited-memory", "ipopt.constr_viol_tol": 1e-8}
    nlp = ca.nlpsol("design", "ipopt", {"x": v, "f": J, "g": g}, opts)
    v0 = np.where(positive, np.log(np.where(positive, guess, 1.0)), guess)
    lbx = np.where(positive, np.log(np.where(positive & (lo > 0), lo, 1.0)), lo)
    lbx[positive & (lo <= 0)] = -np.inf
    ubx = np.where(positive, np.log(np.where(positive & np.isfinite(hi), hi, 1.0)), hi)
    ubx[positive & ~np.isfinite(hi)] = np.inf
    t_solve = _time.perf_counter()
    sol = nlp(x0=v0, lbx=np.where(np.isfinite(lbx), lbx, -1e20), ubx=np.where(np.isfinite(ubx), ubx, 1e20),
              lbg=-1e20 * np.ones(n_g), ubg=np.zeros(n_g))
    solve_s = _time.perf_counter() - t_solve
    st = nlp.stats()
    vv = np.array(sol["x"]).ravel()
    theta = np.where(positive, np.exp(vv), vv)
    out = params_dict(ctx, names, theta)
    result = simulate(diagram, t_final, dt=step, solver=solver, fused=True, record=record, context=ctx, params=out)
    check = simulate(diagram, t_final, solver=check_solver, rtol=check_tol[0], atol=check_tol[1],
                     record=record, record_dt=step, context=ctx, params=out)
    rows = []
    for r in reqs:
        entry = {"requirement": r.describe(), "kind": r.kind}
        for prefix, res in (("", result), ("check_", check)):
            y = {s: ca.DM(np.asarray(res[s], dtype=float).reshape(len(res.t), -1)) for s in r.signals}
            e = np.array(r.evaluate(y, np.asarray(res.t))).ravel()
            if r.kind == "objective":
                entry[prefix + "value"] = float(e[0])
            else:
                entry[prefix + "margin"] = float(-np.max(e)) if e.size else float("inf")
        rows.append(entry)
    stats = {"iterations": int(st.get("iter_count", 0)), "converged": bool(st.get("success", False)),
             "message": str(st.get("return_status", "")), "compile_s": info.get("compile_s", 0.0),
             "solve_s": solve_s, "wall_time_s": _time.perf_counter() - started}
    entry_names = _entry_names(diagram, names)
    return Design(out, dict(zip(entry_names, theta.tolist())), float(sol["f"]), rows, result, check, stats)


def _entry_names(diagram: Any, names: list[str]) -> list[str]:
    """One name per free entry (``"plant.A[0,1]"``), in the optimiser's order."""
    out = []
    leaves = diagram.flat.leaves
    for name in names:
        if "[" in name:
            out.append(name.replace(" ", ""))
            continue
        block, _, pname = name.rpartition(".")
        shape = leaves[block].parameters[pname].shape
        out += [name] if not shape else [f"{name}[{','.join(map(str, i))}]" for i in np.ndindex(*shape)]
    return out
