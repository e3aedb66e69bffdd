r"""The Lyapunov claims (25)-(31) along simulated closed-loop trajectories.

:func:`simulate_for_checks` runs a :func:`~bfnn_blocks.paper_diagram` with
fixed-step RK4 and the states recorded; :func:`trajectory_checks` evaluates
V1 (24), its CasADi derivative and every term along it.

Ideal weights W* (BFNN mode). The paper assumes some constant W* with a
bounded approximation error (22) but never says which. Here W* is *defined*
as the least-squares fit of the true D_x, C_x, G_x (row-major entries) onto
the network's regressor vartheta(t) along the simulated trajectory:
``W*_j = argmin sum_k |f_true(t_k) - W^T vartheta(t_k)|^2`` (minimum-norm
solution: slots never active get 0). ``E_x`` is then the residual of that fit.

Node growth. A node insertion changes the network (discrete state) while
W* stays fixed, so V1 jumps; the proof of (30) integrates (28) as if V1 were
continuous. The jumps are measured exactly: ``V1(t_k, x_k, z_k) - V1(t_k, x_k, z_{k-1})``
at every sample where the discrete state changed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import blocks
from blocks.errors import TerminalEventError
from blocks.symbolic.lyapunov import evaluate_along

from .derivative import Constants, bound_checks, check_identities, constants
from .lyapunov import NETWORKS, LyapunovModel
from .result import CheckResult, worst_of

__all__ = ["simulate_for_checks", "fit_ideal_weights", "trajectory_checks", "TRAJECTORY_EXPRS"]

TRAJECTORY_EXPRS = ("V", "Vdot", "V_blf", "V_z2", "V_W", "Vdot_blf", "Vdot_z2", "Vdot_W", "T_k1", "T_cross",
                    "T_Kp", "T_robust", "T_E", "T_Wz", "T_Wdot", "T_sigma", "T_law", "T_skew", "lam_max_Dx",
                    "lam_min_Kp", "E_x", "Kr_diag", "z1", "z2", "q", "half_z1_sq", "T_scale")


def simulate_for_checks(diagram: Any, t_final: float, *, dt: float = 1e-3, fused: bool | None = None) -> tuple[
        Any, str]:
    """Simulate with RK4 and recorded states; ``(result, status)``.

    ``fused`` default: True in true-model mode (compiled, fast), False in BFNN
    mode (its compiled stepper takes minutes to build). A barrier event ends the
    run early; the part computed is returned with status ``"terminated: ..."``.
    """
    if fused is None:
        fused = "est_D" not in diagram.flat.leaves
    try:
        r = blocks.simulate(diagram, t_final, solver="rk4", dt=dt, record_states=True, fused=fused,
                            record=["blf.z1"])
        return r, r.status
    except TerminalEventError as e:
        if getattr(e, "result", None) is None or getattr(e.result, "x", None) is None:
            raise
        return e.result, f"terminated: {e}"


def fit_ideal_weights(model: LyapunovModel, result: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Least-squares ideal weights W* per network along ``result`` (see the module docstring).

    Returns
    -------
    w_star : dict of str to ndarray
        ``{"D": (N*m,), ...}`` row-major ``(N, m)``.
    info : dict
        Per network: rms and max of the fit residual, rms of the true values, active slots.
    """
    names = {}
    for k in NETWORKS:
        if k in model.w_star:
            names[f"theta_{k}"] = model.exprs[f"theta_{k}"]
            names[f"true_{k}"] = model.exprs[f"true_{k}"]
    if not names:
        return {}, {}
    out = evaluate_along(model.fs, result, names)
    w, info = {}, {}
    for k in model.w_star:
        Th = out[f"theta_{k}"].reshape(len(result.t), -1)
        Y = out[f"true_{k}"].reshape(len(result.t), -1)
        W, *_ = np.linalg.lstsq(Th, Y, rcond=None)
        w[k] = W.ravel()
        res = Y - Th @ W
        info[k] = {"rms_residual": float(np.sqrt(np.mean(res ** 2))), "max_residual": float(np.abs(res).max()),
                   "rms_true": float(np.sqrt(np.mean(Y ** 2))), "active_slots": int(np.sum(np.any(Th > 0, axis=0))),
                   "Wstar_sq": float(np.sum(W ** 2))}
    return w, info


def _where(out: dict[str, np.ndarray], t: np.ndarray, i: int) -> dict[str, Any]:
    w = {"t": float(t[i])}
    for k in ("q", "z1", "z2"):
        w[k] = np.round(np.asarray(out[k][i], dtype=float), 9).tolist()
    return w


def _jumps(model: LyapunovModel, result: Any, w_const: list[tuple[Any, np.ndarray]], V: np.ndarray) -> dict[str, Any]:
    z = np.asarray(result.z)
    if z.shape[1] == 0:
        return {"count": 0, "positive_sum": 0.0, "max": 0.0, "index": None}
    changed = np.flatnonzero(np.any(z[1:] != z[:-1], axis=1)) + 1
    if changed.size == 0:
        return {"count": 0, "positive_sum": 0.0, "max": 0.0, "index": None}
    import copy
    shadow = copy.copy(result)
    shadow.t = result.t[changed]
    shadow.x = result.x[changed]
    shadow.z = result.z[changed - 1]
    before = evaluate_along(model.fs, shadow, {"V": model.exprs["V"]}, w_const)["V"]
    dV = V[changed] - before
    i = int(np.argmax(dV))
    return {"count": int(changed.size), "positive_sum": float(np.sum(np.maximum(dV, 0))), "max": float(dV[i]),
            "index": int(changed[i]), "times": result.t[changed].tolist()[:50]}


def trajectory_checks(model: LyapunovModel, result: Any, *, status: str = "ok",
                      w_star: dict[str, np.ndarray] | None = None) -> tuple[list[CheckResult], Constants,
                                                                           dict[str, Any]]:
    """Every Lyapunov claim along ``result`` (recorded with ``record_states=True``).

    Returns
    -------
    checks : list of CheckResult
        Identities (25)/(27) along the trajectory; (28) with the paper's and
        corrected constants; the proof's assumption ``K_r > |E_x|`` (BFNN);
        continuity of V1 under node growth (BFNN); the integrated bound (30);
        ``1/2 |z1|^2 <= V1`` and the bound (31).
    constants : Constants
        gamma, nu (paper's and corrected) with ``lambda_max(D_x)`` over the trajectory.
    info : dict
        W* fit, V1 jumps, run status, samples.
    """
    info: dict[str, Any] = {"status": status, "samples": int(len(result.t)), "t_final": float(result.t[-1])}
    if model.mode == "bfnn" and w_star is None:
        w_star, info["Wstar_fit"] = fit_ideal_weights(model, result)
        info["Wstar_definition"] = ("least-squares fit of the true D_x, C_x, G_x onto each network's regressor "
                                    "along this trajectory (minimum norm)")
    w_const = [(model.w_star[k], w_star[k]) for k in model.w_star] if model.mode == "bfnn" else []
    names = list(TRAJECTORY_EXPRS) + [f"Wstar_sq_{k}" for k in model.w_star]
    out = evaluate_along(model.fs, result, {k: model.exprs[k] for k in names}, w_const)
    t = np.asarray(result.t)
    label = f"trajectory 0..{t[-1]:.3g} s ({len(t)} samples)"
    checks = check_identities(model, out, t=t, label=label)
    const = constants(model, out)
    checks += bound_checks(model, out, const, t=t, label=label, per_point_nu=False)
    V = np.asarray(out["V"], dtype=float)

    jumps = _jumps(model, result, w_const, V) if model.mode == "bfnn" else {"count": 0, "positive_sum": 0.0,
                                                                            "max": 0.0, "index": None}
    info["V1_jumps"] = jumps
    if model.mode == "bfnn":
        jm = -max(jumps["max"], 0.0)
        checks.append(CheckResult(
            "V1_continuous", "V1 (24) evolves continuously along the closed loop, so (28) integrates to (30)",
            "assumption", jm >= 0, jm, _where(out, t, jumps["index"]) if jumps["index"] is not None else {},
            {"node_insertions_changing_z": jumps["count"], "sum_of_positive_jumps": jumps["positive_sum"],
             "largest_jump": jumps["max"], "margin_units": "minus the largest upward jump of V1",
             "why": "a new node gets weight W_new = f(xi) while W*_new is fixed: |W_new - W*_new|^2 != |W*_new|^2"}))

    def integrated(name, kind, gamma, nu, claim):
        bound = np.exp(-gamma * (t - t[0])) * V[0] + nu / gamma * (1 - np.exp(-gamma * (t - t[0])))
        # at t0 the bound is V1(0) itself (an equality by construction): the margin is that of the later samples
        first = 1 if len(t) > 1 else 0
        marg = (bound - V)[first:]
        rel = marg / (abs(V[0]) + nu / gamma)  # rounding of V1 is relative to its initial size
        m, i = worst_of(marg)
        i += first
        det = {"gamma": gamma, "nu": nu, "V1_0": float(V[0]), "margin_units": "units of V1: bound - V1, for t > t0",
               "worst_relative_margin": float(np.min(rel)), "relative_to": "V1(0) + nu/gamma", "tolerance": 1e-9,
               "V1_final": float(V[-1]), "bound_final": float(bound[-1])}
        if model.sign == "sgn" and model.mode == "true" and V[-1] > bound[-1]:
            det["note"] = ("with sgn(z2) the fixed-step RK4 solution chatters across z2 = 0 and V1 settles at a "
                           f"floor ({V[-1]:.2g} here, |z2| ~ Kr dt / lambda_min(D_x)) instead of decaying, although "
                           "(28) holds at every sample; the exact (Filippov) solution slides on z2 = 0. With "
                           "--sign tanh the integrated bound holds")
        return CheckResult(name, claim, kind, bool(np.min(rel) >= -1e-9), m, _where(out, t, i), det)

    # the integrated bound is exact only for a smooth closed loop without node insertions
    kind_c = "property" if (model.mode == "true" and model.sign == "tanh") else "corrected"
    checks.append(integrated("bound_30_paper", "paper", const.gamma_paper, const.nu_paper,
                             "(30) with the paper's gamma, nu: V1(t) <= exp(-gamma t) V1(0) + nu/gamma "
                             "(1 - exp(-gamma t))"))
    checks.append(integrated("bound_30_corrected", kind_c, const.gamma, const.nu,
                             "(30) with the corrected gamma, nu"))
    hz = np.asarray(out["half_z1_sq"], dtype=float)
    m, i = worst_of(V - hz)
    checks.append(CheckResult("z1_below_V1", "1/2 z1^T z1 <= V1 (tan u >= u), the first step of (31)", "property",
                              m >= -1e-12, m, _where(out, t, i), {"margin_units": "units of V1: V1 - 1/2 |z1|^2"}))
    ult = V[0] + const.nu / const.gamma
    m, i = worst_of(ult - hz)
    checks.append(CheckResult("bound_31_corrected",
                              "(31): 1/2 z1^T z1 <= V1(0) + nu/gamma (corrected constants), i.e. "
                              "|z1| <= sqrt(2 (V1(0) + nu/gamma)); the paper's '|z1| <= 2 (V1(0) + nu/gamma)' "
                              "has the wrong power", kind_c, m >= 0, m, _where(out, t, i),
                              {"bound": ult, "max_abs_z1": float(np.sqrt(2 * hz.max())),
                               "sqrt_bound": float(np.sqrt(2 * ult)), "margin_units": "units of V1"}))
    # the barrier gives more than (31): V_BLF,i <= V1 <= B keeps |z1_i| <= mu_i sqrt(2/pi arctan(pi B / mu_i^2)) < mu_i
    mu = np.asarray(result.params["blf.mu"], dtype=float).ravel()
    z1_bound = mu * np.sqrt(2 / np.pi * np.arctan(np.pi * ult / mu ** 2))
    z1 = np.abs(np.asarray(out["z1"], dtype=float))
    marg = (z1_bound[None, :] - z1).min(axis=1)
    m, i = worst_of(marg)
    checks.append(CheckResult("bound_31_barrier",
                              "the BLF form of (31): V_BLF,i <= V1(0) + nu/gamma = B gives |z1_i| <= mu_i sqrt(2/pi "
                              "arctan(pi B/mu_i^2)) < mu_i (corrected constants)", kind_c, m >= 0, m,
                              _where(out, t, i), {"B": ult, "z1_bound": z1_bound.tolist(), "mu": mu.tolist(),
                                                  "max_abs_z1": z1.max(axis=0).tolist(), "margin_units": "m"}))
    info["Vdot_over_V"] = {"min": float(np.min(out["Vdot"] / np.maximum(V, 1e-300))),
                           "max": float(np.max(out["Vdot"] / np.maximum(V, 1e-300)))}
    info["V1"] = {"initial": float(V[0]), "final": float(V[-1]), "max": float(V.max())}
    info["max_abs_z1"] = np.abs(np.asarray(out["z1"])).max(axis=0).tolist()
    info["arrays"] = {"t": t, "V": V, "Vdot": np.asarray(out["Vdot"], dtype=float)}
    return checks, const, info
