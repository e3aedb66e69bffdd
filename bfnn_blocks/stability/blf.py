r"""Checks of the tan-type barrier Lyapunov function (18)-(21).

Per component, with ``u = pi z^2 / (2 mu^2)``: ``V = mu^2/pi tan(u)`` (18).

* :func:`check_blf_quadratic_limit` (19): ``V -> z^2/2`` as ``mu -> inf``.
  Symbolically: with ``s = 1/mu^2``, ``pi s V = tan(pi z^2 s / 2)``; CasADi's
  Taylor expansion in ``s`` at 0 gives ``pi s V = pi z^2 s/2 + pi^3 z^6 s^3/24 + O(s^5)``,
  so ``V = z^2/2 + pi^2 z^6/(24 mu^4) + O(mu^-8)``. Numerically, on the function
  under test: ``V - z^2/2`` at increasing ``mu`` follows that ``mu^-4`` tail.
* :func:`check_blf_rho_phi`: ``rho_i phi_i = V_i`` with ``phi`` of (20) and
  ``rho`` of (21) (the library's singularity-free forms and the literal printed
  formulas), and ``rho = dV/dz`` (CasADi derivative), which is what makes
  ``d/dt V_BLF = rho^T z2 - sum k1i V_i`` along ``z1dot = z2 - K1 Phi``.
* :func:`check_blf_barrier`: ``V -> inf`` as ``|z| -> mu``:
  ``V (1 - z^2/mu^2) -> 2 mu^2 / pi^2``, and V increases with ``|z|``.

Each takes the BLF functions as arguments (default: :mod:`bfnn_blocks.blf`) so
a deliberately wrong BLF can be shown to fail.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

import casadi as ca

from blocks.backend import CASADI, NUMPY

from .. import blf
from .result import CheckResult, worst_of

__all__ = ["check_blf_quadratic_limit", "check_blf_rho_phi", "check_blf_barrier", "blf_checks"]


def _v_numeric(value: Callable[..., Any], z: np.ndarray, mu: float) -> np.ndarray:
    return np.array([float(value(NUMPY, float(zi), float(mu))) for zi in np.ravel(z)])


def _series_coefficients(z_values: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of ``s`` and ``s^3`` in the CasADi Taylor series of ``pi s V = tan(pi z^2 s/2)`` at s = 0."""
    z, s = ca.SX.sym("z"), ca.SX.sym("s")
    series = ca.taylor(ca.tan(ca.pi * z * z * s / 2.0), s, 0.0, 4)
    d1 = ca.Function("d1", [z, s], [ca.jacobian(series, s)])
    d3 = ca.Function("d3", [z, s], [ca.jacobian(ca.jacobian(ca.jacobian(series, s), s), s) / 6.0])
    c1 = np.array([float(d1(zi, 0.0)) for zi in z_values])
    c3 = np.array([float(d3(zi, 0.0)) for zi in z_values])
    return c1, c3


def check_blf_quadratic_limit(value: Callable[..., Any] = blf.blf_value, *,
                              z_values: tuple[float, ...] = (0.05, 0.2, 0.5, 1.0),
                              mus: tuple[float, ...] = (2.0, 5.0, 20.0, 100.0, 1000.0)) -> CheckResult:
    """Eq. (19): ``lim_{mu -> inf} V(z; mu) = z^2/2``.

    Symbolic: CasADi's Taylor series of ``pi s V = tan(pi z^2 s / 2)`` in
    ``s = 1/mu^2`` gives the limit ``c1/pi`` (must be ``z^2/2``) and the tail
    ``V - z^2/2 = (c3/pi) mu^-4 + O(mu^-8)``. Numeric, on ``value`` (the function
    under test): ``V - z^2/2`` at increasing ``mu`` must follow that tail.
    """
    c1, c3 = _series_coefficients(z_values)
    zv = np.array(z_values)
    lim_sym = c1 / np.pi
    sym_ok = bool(np.allclose(lim_sym, 0.5 * zv ** 2, rtol=1e-14, atol=0.0))
    tail = c3 / np.pi  # coefficient of mu^-4
    M = np.array(mus, dtype=float)
    errs = np.array([[float(value(NUMPY, zi, m)) - 0.5 * zi * zi for m in M] for zi in z_values])
    pred = tail[:, None] / M[None, :] ** 4
    # tail agreement where the tail is far above rounding (|pred| > 1e-9 |z^2/2|), limit at the largest mu
    quad = 0.5 * zv[:, None] ** 2
    informative = np.abs(pred) > 1e-9 * quad
    rel_tail = np.where(informative, np.abs(errs - pred) / np.maximum(np.abs(pred), 1e-300), 0.0)
    rel_last = np.abs(errs[:, -1]) / quad[:, 0]
    m1, i1 = worst_of((1e-6 - rel_last))
    m2, i2 = worst_of((0.1 - rel_tail).min(axis=1))
    m = min(m1, m2)
    rows = [{"z": zi, "V_minus_quadratic": errs[k].tolist(), "predicted_tail": pred[k].tolist()}
            for k, zi in enumerate(z_values)]
    return CheckResult(
        "blf_quadratic_limit", "lim_{mu->inf} mu^2/pi tan(pi z^2/(2 mu^2)) = z^2/2 (19)", "property",
        bool(sym_ok and m >= 0), m, {"z": z_values[i1 if m1 <= m2 else i2]},
        {"taylor": "V = z^2/2 + pi^2 z^6 / (24 mu^4) + O(mu^-8) (CasADi taylor in s = 1/mu^2)",
         "symbolic_limit": lim_sym.tolist(), "symbolic_limit_matches": sym_ok,
         "tail_coefficients": tail.tolist(), "mus": list(mus), "rows": rows,
         "margin_units": "min(1e-6 - |V - z^2/2| / (z^2/2) at the largest mu, "
                         "0.1 - relative deviation from the O(mu^-4) tail)"})


def _literal_phi(z: np.ndarray, mu: float) -> np.ndarray:
    return mu * mu / (2 * np.pi * z) * np.sin(np.pi * z * z / (mu * mu))


def _literal_rho(z: np.ndarray, mu: float) -> np.ndarray:
    return z / np.cos(np.pi * z * z / (2 * mu * mu)) ** 2


def check_blf_rho_phi(value: Callable[..., Any] = blf.blf_value, phi: Callable[..., Any] = blf.blf_phi,
                      rho: Callable[..., Any] = blf.blf_rho, *, mus: tuple[float, ...] = (0.05, 0.5, 3.0),
                      n_points: int = 201) -> CheckResult:
    """``rho_i phi_i = mu_i^2/pi tan(pi z1i^2/(2 mu_i^2))`` and ``rho = dV/dz`` on ``|z| < 0.99 mu``."""
    zs, ms = ca.SX.sym("z"), ca.SX.sym("mu")
    dV = ca.Function("dV", [zs, ms], [ca.jacobian(value(CASADI, zs, ms), zs)])
    worst = (np.inf, None)
    maxes = {"product": 0.0, "literal_product": 0.0, "rho_vs_dVdz": 0.0}
    for mu in mus:
        z = np.linspace(-0.99 * mu, 0.99 * mu, n_points)
        V = _v_numeric(value, z, mu)
        P = np.array([float(rho(NUMPY, zi, mu)) * float(phi(NUMPY, zi, mu)) for zi in z])
        nz = z != 0
        L = np.zeros_like(z)
        L[nz] = _literal_rho(z[nz], mu) * _literal_phi(z[nz], mu)
        R = np.array([float(rho(NUMPY, zi, mu)) for zi in z])
        G = np.array([float(dV(zi, mu)) for zi in z])
        scale = np.maximum(np.abs(V), 1e-300)
        rel = {"product": np.abs(P - V) / np.maximum(scale, np.abs(P)) * (np.abs(V) + np.abs(P) > 0),
               "literal_product": np.where(nz, np.abs(L - V) / scale, 0.0),
               "rho_vs_dVdz": np.abs(R - G) / np.maximum(np.abs(G), 1e-300) * (np.abs(G) + np.abs(R) > 0)}
        for k, r in rel.items():
            maxes[k] = max(maxes[k], float(np.nanmax(r)))
            m, i = worst_of(1e-10 - r)
            if m < worst[0]:
                worst = (m, {"mu": mu, "z": float(z[i]), "identity": k})
    return CheckResult(
        "blf_rho_phi", "rho_i phi_i = mu_i^2/pi tan(pi z1i^2/(2 mu_i^2)) = V_i (18), (20), (21), and rho = dV/dz",
        "property", worst[0] >= 0, worst[0], worst[1],
        {"max_relative_error": maxes, "tolerance": 1e-10, "mus": list(mus),
         "consequence": "d/dt V_BLF = rho^T z1dot = rho^T z2 - sum_i k1i V_i (rate k1i, not 2 k1i)",
         "margin_units": "1e-10 - relative error"})


def check_blf_barrier(value: Callable[..., Any] = blf.blf_value, *, mus: tuple[float, ...] = (0.5, 2.0),
                      gaps: tuple[float, ...] = (1e-2, 1e-4, 1e-6, 1e-8)) -> CheckResult:
    """``V -> inf`` as ``|z| -> mu``: ``V (1 - z^2/mu^2) -> 2 mu^2/pi^2``, and V increasing in ``|z|``."""
    worst, where, rows = np.inf, {}, []
    for mu in mus:
        z = np.linspace(0.0, mu * (1 - 1e-6), 2001)
        V = _v_numeric(value, z, mu)
        mono = float(np.min(np.diff(V)))
        zz = mu * (1.0 - np.array(gaps))
        Vb = _v_numeric(value, zz, mu)
        asym = Vb * (1 - (zz / mu) ** 2) / (2 * mu * mu / np.pi ** 2)
        rel = abs(asym[-1] - 1.0)
        if not mono > 0:  # not increasing: the negative increment is the margin
            m = mono
        elif not Vb[-1] > 1e6 * mu * mu:  # bounded near the barrier
            m = -1.0
        else:
            m = 1e-6 - rel
        rows.append({"mu": mu, "gaps": list(gaps), "V": Vb.tolist(), "V_times_gap_over_limit": asym.tolist(),
                     "min_increment": mono})
        if m < worst:
            worst, where = m, {"mu": mu, "z": float(zz[-1])}
    return CheckResult("blf_barrier", "V = mu^2/pi tan(pi z^2/(2 mu^2)) -> inf as |z| -> mu (18), increasing in |z|",
                       "property", worst >= 0, worst, where,
                       {"rows": rows, "asymptote": "V ~ 2 mu^2 / (pi^2 (1 - z^2/mu^2))",
                        "margin_units": "1e-6 - relative error of the asymptote (negative if not increasing)"})


def blf_checks() -> list[CheckResult]:
    """All BLF checks on :mod:`bfnn_blocks.blf`."""
    return [check_blf_quadratic_limit(), check_blf_rho_phi(), check_blf_barrier()]
