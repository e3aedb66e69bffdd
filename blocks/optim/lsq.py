"""Levenberg-Marquardt on an exact residual Jacobian, with bounds, a robust loss and back-off on NaN.

``residuals(v) -> (r, J)`` is evaluated at trial points; a trial whose residuals are not finite
(a rollout that blew up: an iterate with a mass near 0) is rejected like a trial that does not
lower the cost, with a larger damping, so the solve backs off instead of failing. The Huber loss
is minimised by iteratively reweighted least squares (weights ``min(1, delta / |r|)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["LsqResult", "levenberg_marquardt", "huber_weights"]


@dataclass
class LsqResult:
    """The outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    v : ndarray
        The solution (optimisation variables).
    r, J : ndarray
        Residuals (weighted) and their Jacobian at ``v``.
    cost : float
        ``0.5 * sum(w r^2)``.
    iterations, evaluations, rejected_nonfinite : int
        Iterations, residual evaluations, trial points whose residuals were not finite.
    converged : bool
    message : str
    weights : ndarray
        The loss weights of the last iteration (1 for least squares).
    """

    v: np.ndarray
    r: np.ndarray
    J: np.ndarray
    cost: float
    iterations: int
    evaluations: int
    rejected_nonfinite: int
    converged: bool
    message: str
    weights: np.ndarray


def huber_weights(r: np.ndarray, delta: float) -> np.ndarray:
    """IRLS weights of the Huber loss: 1 within ``delta``, ``delta / |r|`` beyond."""
    a = np.abs(r)
    return np.where(a <= delta, 1.0, delta / np.maximum(a, 1e-300))


def levenberg_marquardt(residuals: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], v0: np.ndarray, *,
                        lower: np.ndarray | None = None, upper: np.ndarray | None = None, max_iter: int = 100,
                        xtol: float = 1e-10, ftol: float = 1e-12, gtol: float = 1e-12,
                        loss: str = "l2", huber_delta: float = 1.345) -> LsqResult:
    """Minimise ``0.5 |r(v)|^2`` (or the Huber loss of ``r``) by Levenberg-Marquardt.

    Parameters
    ----------
    residuals : callable
        ``residuals(v) -> (r, J)``: residuals (m,) and their Jacobian (m, n).
    v0 : ndarray
        Start, (n,).
    lower, upper : ndarray, optional
        Bounds on ``v`` (trial points are projected on them).
    max_iter : int
        Iterations at most.
    xtol, ftol, gtol : float
        Stop when a step is below ``xtol (|v| + xtol)``, the relative cost decrease below ``ftol``,
        or the largest gradient entry below ``gtol`` times the cost scale.
    loss : {"l2", "huber"}
    huber_delta : float
        Threshold of the Huber loss (in units of the residuals).
    """
    n = len(v0)
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, float)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, float)
    v = np.clip(np.asarray(v0, float), lo, hi)
    r, J = residuals(v)
    evals, bad = 1, 0
    if not np.all(np.isfinite(r)):
        raise FloatingPointError("the residuals are not finite at the initial guess")
    w = huber_weights(r, huber_delta) if loss == "huber" else np.ones_like(r)
    lam, msg, converged, it = 1e-3, "maximum iterations reached", False, 0

    def cost_of(rr: np.ndarray, ww: np.ndarray) -> float:
        if loss == "huber":
            a = np.abs(rr)
            return float(np.sum(np.where(a <= huber_delta, 0.5 * rr * rr, huber_delta * (a - 0.5 * huber_delta))))
        return float(0.5 * rr @ rr)

    cost = cost_of(r, w)
    for it in range(1, max_iter + 1):
        sw = np.sqrt(w)
        Jw = J * sw[:, None]
        g = Jw.T @ (sw * r)
        if np.max(np.abs(g)) <= gtol * max(1.0, cost):
            msg, converged = "gradient below gtol", True
            break
        A = Jw.T @ Jw
        d = np.maximum(np.diag(A), 1e-12 * max(1.0, np.max(np.diag(A))))
        while True:
            try:
                dv = np.linalg.solve(A + lam * np.diag(d), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            v_new = np.clip(v + dv, lo, hi)
            r_new, J_new = residuals(v_new)
            evals += 1
            with np.errstate(over="ignore", invalid="ignore"):
                cost_new = cost_of(r_new, w)
            if not (np.all(np.isfinite(r_new)) and np.all(np.isfinite(J_new)) and np.isfinite(cost_new)):
                bad += 1  # a run that blew up: back off towards the last point
                lam *= 10.0
            elif cost_new <= cost:
                break
            else:
                lam *= 4.0
            if lam > 1e16:
                return LsqResult(v, r, J, cost, it, evals, bad, False, "no step lowers the cost", w)
        step = np.abs(v_new - v)
        decrease = (cost - cost_new) / max(cost, 1e-300)
        v, r, J = v_new, r_new, J_new
        if loss == "huber":
            w = huber_weights(r, huber_delta)
        cost = cost_of(r, w)
        lam = max(lam / 3.0, 1e-12)
        if np.all(step <= xtol * (np.abs(v) + xtol)):
            msg, converged = "step below xtol", True
            break
        if decrease <= ftol and cost_new > 0:
            msg, converged = "cost decrease below ftol", True
            break
    return LsqResult(v, r, J, cost, it, evals, bad, converged, msg, w)
