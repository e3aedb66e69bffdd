"""IPOPT on the estimation cost with CasADi's exact Hessian.

The residual functions are the symbolic rollouts (not compiled): the NLP is expanded to SX, one
scalar graph of every step, which CasADi differentiates twice and evaluates in its virtual
machine. For long runs Levenberg-Marquardt on the compiled Jacobian is the faster method.
"""

from __future__ import annotations

import numpy as np

__all__ = ["solve_ipopt"]


def solve_ipopt(setups: list, v0: np.ndarray, lower: np.ndarray, upper: np.ndarray, n_th: int, nxf: int,
                positive: np.ndarray, loss: str, huber_delta: float, max_iter: int) -> tuple[np.ndarray, dict]:
    """Minimise the summed loss of every experiment's residuals over ``v`` (log scale where ``positive``).

    ``setups`` holds, per experiment, the symbolic residual function and its fixed inputs
    ``(p, x0, z0, u, y, w)``. ``loss="huber"`` is the smooth pseudo-Huber loss (Newton's method
    needs a second derivative). Returns the solution and IPOPT's statistics.
    """
    import casadi as ca
    v = ca.MX.sym("v", len(v0))
    th = ca.vertcat(*[ca.exp(v[i]) if positive[i] else v[i] for i in range(n_th)]) if n_th else ca.MX(0, 1)
    cost = 0
    for k, (fn, fixed) in enumerate(setups):
        r = fn(th, v[n_th + k * nxf:n_th + (k + 1) * nxf], *[ca.DM(np.asarray(a, dtype=float)) for a in fixed])[0]
        if loss == "huber":
            cost += ca.sum1(huber_delta ** 2 * (ca.sqrt(1 + (r / huber_delta) ** 2) - 1))
        else:
            cost += 0.5 * ca.sumsqr(r)
    opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
            "ipopt.tol": 1e-12, "expand": True}
    solver = ca.nlpsol("estimate", "ipopt", {"x": v, "f": cost}, opts)
    lo = np.where(np.isfinite(lower), lower, -1e20)
    hi = np.where(np.isfinite(upper), upper, 1e20)
    sol = solver(x0=v0, lbx=lo, ubx=hi)
    st = solver.stats()
    return np.array(sol["x"]).ravel(), {"method": "ipopt", "iterations": int(st.get("iter_count", 0)),
                                       "evaluations": int(st.get("n_call_nlp_f", 0)), "rejected_nonfinite": 0,
                                       "converged": bool(st.get("success", False)),
                                       "message": str(st.get("return_status", "")), "cost": float(sol["f"])}
