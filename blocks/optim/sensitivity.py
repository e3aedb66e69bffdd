"""``blocks.sensitivity``: how the recorded signals depend on parameters, locally (exact) or over ranges.

* ``method="local"``: ``dy/dp`` along the run at the context's values, from the differentiable
  rollout (:func:`blocks.differentiable`, forward mode), and the relative sensitivities
  ``(p / y) dy/dp``.
* ``method="global"``: a Latin hypercube over parameter ranges, run through
  :func:`blocks.batch_simulate` (one compiled kernel), and per scalar metric of a run the
  Pearson correlation with each parameter and the standardized regression coefficients (SRC:
  the coefficients of the linear regression of the standardized metric on the standardized
  parameters; their squares sum to the regression's R^2 when the parameters are uncorrelated).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..context import Context
from ..errors import SolverConfigError

__all__ = ["LocalSensitivity", "GlobalSensitivity", "sensitivity"]


@dataclass
class LocalSensitivity:
    """Local sensitivities along a run.

    Attributes
    ----------
    times : ndarray
        Sample times [s], (n,).
    names : list of str
        The parameter entries, in the last axis's order.
    values : dict of str to ndarray
        The signals, ``(n,) + shape``.
    dy_dp : dict of str to ndarray
        ``d signal / d parameter``, ``(n,) + shape + (len(names),)``.
    relative : dict of str to ndarray
        ``(p / y) dy/dp`` (nan where ``y`` is 0).
    """

    times: np.ndarray
    names: list[str]
    values: dict[str, np.ndarray]
    dy_dp: dict[str, np.ndarray]
    relative: dict[str, np.ndarray]


@dataclass
class GlobalSensitivity:
    """A sampled global analysis.

    Attributes
    ----------
    names : list of str
        The parameters sampled.
    samples : ndarray
        The parameter sets, (runs, len(names)).
    metrics : dict of str to ndarray
        Each metric per run (nan for a failed run).
    correlation, src : dict of str to ndarray
        Per metric, the Pearson correlation and the standardized regression coefficient of each
        parameter, (len(names),).
    r2 : dict of str to float
        Per metric, the coefficient of determination of the linear regression.
    """

    names: list[str]
    samples: np.ndarray
    metrics: dict[str, np.ndarray]
    correlation: dict[str, np.ndarray]
    src: dict[str, np.ndarray]
    r2: dict[str, float]


def sensitivity(diagram: Any, params: Any, *, t_final: float, method: str = "local",
                record: Sequence[str] | None = None, dt: float | None = None, solver: str = "rk4",
                context: Context | None = None, samples: int = 256,
                metrics: dict[str, Callable[[Any], float]] | None = None, seed: int = 0) -> Any:
    """Sensitivities of the recorded signals (local) or of metrics of a run (global) to parameters.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic.
    params : list of str or dict
        Local: parameter names (``"block.name"`` or one entry ``"block.name[i,j]"``). Global:
        ``{name: (lower, upper)}`` ranges of scalar parameters.
    t_final : float
        End of the run [s].
    method : {"local", "global"}
    record : list of str, optional
        Signals (default every output).
    dt : float, optional
        Step [s] (default 1e-3).
    solver : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ``"heun"``, ``"ralston3"``, ``"rk38"``).
    context : Context, optional
        Values of everything else (local: also of the parameters).
    samples : int
        Global: runs of the Latin hypercube.
    metrics : dict of str to callable, optional
        Global: ``metric(result) -> float``; default the final value of every scalar recorded signal.
    seed : int
        Global: seed of the Latin hypercube.

    Returns
    -------
    LocalSensitivity or GlobalSensitivity
    """
    if method == "local":
        from .rollout import differentiable
        ro = differentiable(diagram, list(params), t_final=t_final, record=record, dt=dt, solver=solver,
                            context=context)
        S = ro.samples()
        J = ro.jacobian()
        n = len(ro.times)
        values, dy, rel = {}, {}, {}
        for name, (sl, shape) in ro.signals.items():
            values[name] = S[:, sl].reshape((n,) + shape)
            dy[name] = J[:, sl, :].reshape((n,) + shape + (len(ro.names),))
            with np.errstate(divide="ignore", invalid="ignore"):
                rel[name] = dy[name] * ro.theta0 / values[name][..., None]
        return LocalSensitivity(ro.times, ro.names, values, dy, rel)
    if method != "global":
        raise SolverConfigError(f"method must be 'local' or 'global', got {method!r}", parameter="method")
    if not isinstance(params, dict):
        raise SolverConfigError("a global analysis needs ranges: params={'block.name': (lower, upper), ...}",
                                parameter="params")
    from scipy.stats import qmc

    from ..compiled.kernel_runs import batch_simulate
    names = list(params)
    lo = np.array([float(params[k][0]) for k in names])
    hi = np.array([float(params[k][1]) for k in names])
    X = qmc.scale(qmc.LatinHypercube(d=len(names), seed=seed).random(samples), lo, hi)
    runs = batch_simulate(diagram, [dict(zip(names, row)) for row in X], t_final, solver=solver, dt=dt,
                          record=record)
    if metrics is None:
        first = next((r for r in runs if not isinstance(r, Exception)), None)
        if first is None:
            raise SolverConfigError("every run of the global analysis failed", parameter="params")
        metrics = {f"{s}[final]": (lambda res, s=s: float(np.ravel(res[s][-1])[0]))
                   for s in first.signals if np.size(first[s][-1]) == 1}
    M = {k: np.array([np.nan if isinstance(r, Exception) else f(r) for r in runs]) for k, f in metrics.items()}
    corr, src, r2 = {}, {}, {}
    Z = (X - X.mean(0)) / X.std(0, ddof=1)
    for k, m in M.items():
        ok = np.isfinite(m)
        y = m[ok]
        if y.std() == 0:
            corr[k] = src[k] = np.zeros(len(names))
            r2[k] = 0.0
            continue
        zy = (y - y.mean()) / y.std(ddof=1)
        corr[k] = np.array([np.corrcoef(X[ok, j], y)[0, 1] for j in range(len(names))])
        b, *_ = np.linalg.lstsq(Z[ok], zy, rcond=None)
        src[k] = b
        r2[k] = float(1 - np.sum((zy - Z[ok] @ b) ** 2) / np.sum(zy ** 2))
    return GlobalSensitivity(names, X, M, corr, src, r2)
