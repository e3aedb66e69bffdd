r"""The derivative of V1 (24) against (25)-(27), and the ultimate bound (28) with the paper's and corrected constants.

Derivation (checked term by term by :func:`check_identities`). Along
``z1dot = z2 - K1 Phi`` and with ``rho_i phi_i = V_i``::

    d/dt V_BLF = rho^T z2 - sum_i k1i V_i

(rate ``k1i``, so the paper's ``2 k1i`` in gamma is a factor 2 too large). With
(21) in (1), ``D_x z2dot = -rho - C_x z2 + Dtilde a1dot + Ctilde a1 + Gtilde - E_x
- Kp z2 - Kr s(z2)`` (23, with ``-E_x``), and ``Dx_dot - 2 C_x`` skew::

    d/dt 1/2 z2^T D_x z2 = -rho^T z2 - z2^T Kp z2 - z2^T Kr s(z2) - z2^T E_x + z2^T (Dtilde a1dot + ...)

and with (26), ``d/dt W_j = -Gamma_j (vartheta_j vec(z2 a_j^T) + delta_j W_j)``, the
weight terms cancel the ``z2^T (tilde ...)`` terms, leaving::

    dV1/dt = -sum k1i V_i - z2^T Kp z2 - sum_j delta_j Wtilde_j . W_j + [-z2^T Kr s(z2) - z2^T E_x]

(27) prints it without the bracket, which is ``<= 0`` only when ``Kr_ii >= |E_x,i|``
(sgn). Then ``-delta Wtilde . W <= -delta/2 |Wtilde|^2 + delta/2 |W*|^2``,
``-z2^T Kp z2 <= -(2 lambda_min(Kp)/lambda_max(D_x)) 1/2 z2^T D_x z2`` give

    dV1/dt <= -gamma V1 + nu,
    gamma = min(k1i, 2 lambda_min(Kp)/max lambda_max(D_x), delta_j Gamma_j),
    nu = sum_j delta_j/2 |W*_j|^2  (+ 0.2785 eps sum_i Kr_ii with tanh(z2/eps))

against the paper's ``gamma = min(2 k1i, 2 lambda_min(Kp)/lambda_max(D_x))``, ``nu = 1/2 sum |W*_j|^2``.
In true-model mode there are no weights and ``E_x = 0``: ``gamma = min(k1i, 2 lambda_min(Kp)/lambda_max(D_x))``, ``nu = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from blocks.symbolic.lyapunov import evaluate_at

from .lyapunov import NETWORKS, TANH_CONSTANT, LyapunovModel
from .result import CheckResult, worst_of

__all__ = ["IDENTITIES", "Constants", "constants", "check_identities", "bound_checks", "evaluate_points",
           "IDENTITY_TOL", "BOUND_TOL"]

IDENTITY_TOL = 1e-9
"""Relative tolerance of the term-by-term comparison."""
BOUND_TOL = 1e-9
"""Relative slack of an inequality (rounding where V and dV/dt are tiny)."""

# name, claim, kind, left-hand side, [(coefficient, term)], networks only
IDENTITIES: list[tuple[str, str, str, str, list[tuple[float, str]], bool]] = [
    ("blf_part", "d/dt V_BLF = rho^T z2 - sum_i k1i mu_i^2/pi tan(pi z1i^2/(2 mu_i^2)) (24), (18)-(20)",
     "property", "Vdot_blf", [(1, "T_k1"), (1, "T_cross")], False),
    ("skew_term", "1/2 z2^T (Dx_dot - 2 C_x) z2 = 0 along the closed loop", "property", "T_skew", [], False),
    ("z2_part", "d/dt 1/2 z2^T D_x z2 = -rho^T z2 - z2^T Kp z2 - z2^T Kr s(z2) - z2^T E_x + z2^T (Dtilde alpha1dot "
     "+ Ctilde alpha1 + Gtilde), i.e. (23) with -E_x", "property", "Vdot_z2",
     [(-1, "T_cross"), (1, "T_Kp"), (1, "T_robust"), (1, "T_E"), (1, "T_Wz")], False),
    ("weight_part", "d/dt sum_j 1/(2 Gamma_j)|Wtilde_j|^2 = sum_j (1/Gamma_j) Wtilde_j . d/dt W_j", "property",
     "Vdot_W", [(1, "T_Wdot")], True),
    ("adaptive_law", "with (26): sum_j (1/Gamma_j) Wtilde_j . d/dt W_j = -z2^T (Dtilde alpha1dot + Ctilde alpha1 + "
     "Gtilde) - sum_j delta_j Wtilde_j . W_j", "property", "T_Wdot", [(-1, "T_Wz"), (1, "T_sigma")], True),
    ("eq25", "(25) with -E_x: dV1/dt = -sum k1i V_i - z2^T Kp z2 - z2^T (E_x + Kr s(z2)) + z2^T (Wtilde terms) + "
     "sum Wtilde . d/dt W / Gamma", "property", "Vdot",
     [(1, "T_k1"), (1, "T_Kp"), (1, "T_robust"), (1, "T_E"), (1, "T_Wz"), (1, "T_Wdot")], False),
    ("eq25_as_printed", "(25) as printed: ... + z2^T (E_x - Kr sgn(z2)) ... (E_x = true model - network (22))",
     "paper", "Vdot", [(1, "T_k1"), (1, "T_Kp"), (1, "T_robust"), (-1, "T_E"), (1, "T_Wz"), (1, "T_Wdot")], False),
    ("eq27_complete", "(27) with the terms it drops: dV1/dt = -sum k1i V_i - z2^T Kp z2 - sum delta Wtilde . W "
     "- z2^T (Kr s(z2) + E_x)", "property", "Vdot",
     [(1, "T_k1"), (1, "T_Kp"), (1, "T_sigma"), (1, "T_robust"), (1, "T_E")], False),
    ("eq27_as_printed", "(27) as printed (an equality): dV1/dt = -sum k1i V_i - z2^T Kp z2 - sum delta Wtilde . W",
     "paper", "Vdot", [(1, "T_k1"), (1, "T_Kp"), (1, "T_sigma")], False),
]


def evaluate_points(model: LyapunovModel, points: dict[str, Any], names: list[str] | None = None
                    ) -> dict[str, np.ndarray]:
    """The model's expressions (all, or ``names``) at sample points (see :mod:`stability_samples`)."""
    values = [points["t"], points["x"], points["z"], points["u"], points["p"]]
    values += [points[f"Wstar_{k}"] for k in NETWORKS if k in model.w_star]
    exprs = model.exprs if names is None else {k: model.exprs[k] for k in names}
    return evaluate_at(model.symbols, values, exprs)


def _where(out: dict[str, np.ndarray], i: int, t: np.ndarray | None = None) -> dict[str, Any]:
    w: dict[str, Any] = {"index": i}
    if t is not None:
        w["t"] = float(np.ravel(t)[i])
    for k in ("q", "z1", "z2"):
        if k in out:
            w[k] = np.round(np.asarray(out[k][i], dtype=float), 9).tolist()
    return w


def check_identities(model: LyapunovModel, out: dict[str, np.ndarray], *, t: np.ndarray | None = None,
                     label: str = "random states") -> list[CheckResult]:
    """Compare the CasADi derivative with (25), (27) and their parts at every point of ``out``."""
    res = []
    for name, claim, kind, lhs, terms, nets in IDENTITIES:
        if nets and model.mode != "bfnn":
            continue
        L = np.asarray(out[lhs], dtype=float)
        R = sum((c * np.asarray(out[k], dtype=float) for c, k in terms), np.zeros_like(L))
        scale = np.abs(L) + sum((np.abs(out[k]) for _, k in terms), np.zeros_like(L)) + np.asarray(out["T_scale"])
        # an exact zero (e.g. the skew term) is compared with the size of the derivative it sits in
        scale = np.maximum(scale, np.abs(out["Vdot_z2"]) + 1e-300) if not terms else np.maximum(scale, 1e-300)
        rel = np.abs(L - R) / scale
        m, i = worst_of(IDENTITY_TOL - rel)
        res.append(CheckResult(f"{name}", claim, kind, m >= 0, m, _where(out, i, t),
                               {"points": int(L.size), "evaluated_on": label, "max_relative_error": float(rel.max()),
                                "tolerance": IDENTITY_TOL, "lhs": lhs,
                                "rhs": " ".join(f"{'+' if c > 0 else '-'}{k}" for c, k in terms) or "0",
                                "margin_units": "tolerance - |lhs - rhs| / (|lhs| + sum |terms| + |z2| |forces|)"}))
    return res


@dataclass
class Constants:
    """gamma and nu of (28): the paper's and the corrected ones, with what they were computed from."""

    gamma_paper: float
    nu_paper: float
    gamma: float
    nu: float
    lam_max_Dx: float
    lam_min_Kp: float
    k1: tuple[float, float]
    delta_Gamma: dict[str, float]
    wstar_sq: dict[str, float]
    tanh_term: float

    def to_dict(self) -> dict[str, Any]:
        return {"paper": {"gamma": self.gamma_paper, "nu": self.nu_paper,
                          "formula": "gamma = min(2 k1i, 2 lambda_min(Kp)/lambda_max(D_x)), nu = 1/2 sum |W*_j|^2"},
                "corrected": {"gamma": self.gamma, "nu": self.nu,
                              "formula": "gamma = min(k1i, 2 lambda_min(Kp)/lambda_max(D_x), delta_j Gamma_j), "
                                         "nu = sum_j delta_j/2 |W*_j|^2 (+ 0.2785 eps sum Kr_ii for tanh)"},
                "lambda_max_Dx": self.lam_max_Dx, "lambda_min_Kp": self.lam_min_Kp, "k1": list(self.k1),
                "delta_Gamma": self.delta_Gamma, "Wstar_sq": self.wstar_sq, "tanh_term": self.tanh_term}


def constants(model: LyapunovModel, out: dict[str, np.ndarray], lam_max_Dx: float | None = None,
              index: int | None = None) -> Constants:
    """gamma and nu from the gains in ``out`` (sample ``index``, default 0) and ``lambda_max(D_x)``.

    ``lam_max_Dx`` default: the largest ``lambda_max(D_x)`` over the points of ``out``.
    """
    fs = model.fs
    i = 0 if index is None else index
    c = evaluate_at([fs.p], [fs.p0], {k: v for k, v in model.constants.items()})
    k1 = tuple(float(v) for v in np.ravel(c["k1"]))
    lam_Kp = float(np.ravel(out["lam_min_Kp"])[i])
    lam = float(np.max(out["lam_max_Dx"])) if lam_max_Dx is None else float(lam_max_Dx)
    kp_rate = 2 * lam_Kp / lam
    dG, wsq = {}, {}
    nu = nu_p = 0.0
    for k in NETWORKS:
        if k in model.w_star:
            dG[k] = float(np.ravel(c[f"delta_{k}"])[0] * np.ravel(c[f"Gamma_{k}"])[0])
            wsq[k] = float(np.ravel(out[f"Wstar_sq_{k}"])[i])
            nu += 0.5 * float(np.ravel(c[f"delta_{k}"])[0]) * wsq[k]
            nu_p += 0.5 * wsq[k]
    tanh = 0.0
    if model.mode == "bfnn" and model.sign == "tanh":
        tanh = TANH_CONSTANT * float(np.ravel(c["eps"])[0]) * float(np.sum(np.ravel(out["Kr_diag"][i])))
    gamma = min(min(k1), kp_rate, *(dG.values() or [np.inf]))
    return Constants(min(2 * min(k1), kp_rate), nu_p, gamma, nu + tanh, lam, lam_Kp, k1, dG, wsq, tanh)


def _nu_per_point(model: LyapunovModel, out: dict[str, np.ndarray], paper: bool) -> np.ndarray:
    """nu at every point (the ideal weights may differ between points)."""
    fs = model.fs
    c = evaluate_at([fs.p], [fs.p0], {k: v for k, v in model.constants.items()})
    n = np.asarray(out["V"]).size
    nu = np.zeros(n)
    for k in NETWORKS:
        if k in model.w_star:
            d = 1.0 if paper else float(np.ravel(c[f"delta_{k}"])[0])
            nu += 0.5 * d * np.asarray(out[f"Wstar_sq_{k}"], dtype=float)
    return nu


def bound_checks(model: LyapunovModel, out: dict[str, np.ndarray], const: Constants, *, t: np.ndarray | None = None,
                 label: str = "random states", per_point_nu: bool = True, gamma_override: float | None = None
                 ) -> list[CheckResult]:
    """``dV1/dt <= -gamma V1 + nu`` (28) at every point of ``out``: paper's constants, corrected ones.

    Returns three or four results: the paper's (28); the corrected bound where
    the assumption ``Kr_ii >= |E_x,i|`` holds (``property``); the corrected bound
    with the robust term kept explicitly, ``+ max(0, -z2^T (Kr s + E_x) - tanh term)``,
    which must hold everywhere (``property``); and, in BFNN mode, the assumption itself.
    ``gamma_override`` replaces the corrected gamma (to show that a too-large gamma fails).
    """
    V = np.asarray(out["V"], dtype=float)
    Vd = np.asarray(out["Vdot"], dtype=float)
    nu_p = _nu_per_point(model, out, True) if per_point_nu else np.full(V.size, const.nu_paper)
    nu_c = (_nu_per_point(model, out, False) + const.tanh_term) if per_point_nu else np.full(V.size, const.nu)
    g = const.gamma if gamma_override is None else gamma_override
    res = []
    common = {"points": int(V.size), "evaluated_on": label, "constants": const.to_dict(),
              "margin_units": "units of V1 per second: -gamma V1 + nu - dV1/dt"}

    def result(name, claim, kind, margin, scale, mask=None, extra=None):
        rel = margin / np.maximum(scale, 1e-300)
        if mask is not None:
            rel = np.where(mask, rel, np.inf)
            margin = np.where(mask, margin, np.inf)
        m_rel, i = worst_of(rel)
        holds = m_rel >= -BOUND_TOL
        det = {**common, "worst_relative_margin": m_rel, **(extra or {})}
        if mask is not None:
            det["points_excluded"] = int(np.sum(~mask))
        if len(V):
            det.update(V=float(V[i]), Vdot=float(Vd[i]))
        return CheckResult(name, claim, kind, holds, float(margin[i]) if np.isfinite(margin[i]) else 0.0,
                           _where(out, i, t), det)

    gp = const.gamma_paper
    res.append(result("bound_28_paper", "(28) as printed: dV1/dt <= -gamma V1 + nu with gamma = min(2 k1i, "
                      "2 lambda_min(Kp)/lambda_max(D_x)), nu = 1/2 sum |W*|^2", "paper",
                      -gp * V + nu_p - Vd, np.abs(Vd) + gp * np.abs(V) + nu_p,
                      extra={"gamma": gp}))
    robust = np.asarray(out["T_robust"], dtype=float) + np.asarray(out["T_E"], dtype=float)
    E = np.abs(np.asarray(out["E_x"], dtype=float)).reshape(V.size, -1)
    Kr = np.asarray(out["Kr_diag"], dtype=float).reshape(V.size, -1)
    ok = np.all(Kr >= E, axis=1)
    name_c = "bound_28_corrected" if gamma_override is None else "bound_28_gamma_override"
    claim_c = ("corrected (28): dV1/dt <= -gamma V1 + nu with gamma = min(k1i, 2 lambda_min(Kp)/lambda_max(D_x), "
               "delta_j Gamma_j), nu = sum delta_j/2 |W*_j|^2 (true-model mode: no weight terms, nu = 0), "
               "at the states where Kr_ii >= |E_x,i|")
    if gamma_override is not None:
        claim_c = f"dV1/dt <= -gamma V1 + nu with a given gamma = {g:.4g}"
    res.append(result(name_c, claim_c, "property", -g * V + nu_c - Vd, np.abs(Vd) + g * np.abs(V) + nu_c,
                      mask=ok if model.mode == "bfnn" else None, extra={"gamma": g}))
    excess = np.maximum(0.0, robust - const.tanh_term)
    res.append(result("bound_28_explicit" + ("" if gamma_override is None else "_gamma_override"),
                      "corrected (28) with the robust term kept: dV1/dt <= -gamma V1 + nu + max(0, -z2^T (Kr s(z2) "
                      "+ E_x) - tanh term) (no assumption on E_x)", "property", -g * V + nu_c + excess - Vd,
                      np.abs(Vd) + g * np.abs(V) + nu_c + excess, extra={"gamma": g}))
    if model.mode == "bfnn":
        mE, iE = worst_of((Kr - E).min(axis=1))
        res.append(CheckResult("assumption_Kr_bounds_Ex", "the proof's assumption K_r > ||E_x|| (23): Kr_ii >= "
                               "|E_x,i| with E_x = eps_D alpha1dot + eps_C alpha1 + eps_G", "assumption", mE >= 0, mE,
                               _where(out, iE, t), {"points": int(V.size), "evaluated_on": label,
                                                    "fraction_violated": float(np.mean(~ok)),
                                                    "max_abs_Ex": float(E.max()), "margin_units": "N: Kr_ii - |E_x,i|"}))
    return res
