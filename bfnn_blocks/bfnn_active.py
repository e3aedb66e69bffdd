r"""The networks of :mod:`bfnn_blocks.bfnn` over their active slots only, on CasADi.

A CasADi SX expression cannot branch, so the all-slot forms of
:mod:`bfnn_blocks.bfnn` evaluate every one of the ``N`` slots (masked) at
every evaluation, although only the first ``count`` are active (nodes are only
ever appended). Here each operation is a CasADi *switch* on ``count``: case
``k`` is the expression over the first ``k`` slots (zeros elsewhere), and the
switch is wrapped in a function that is never inlined, so a symbolic
expression holds one call node. In generated C (the fused path, FMU export)
only the case of the current ``count`` runs; AD (linearization, Lie
derivatives) differentiates through the switch case by case (``count`` is
piecewise constant: it has zero derivative).

Case ``k`` performs the arithmetic of the numpy fast paths
(:meth:`BFNNEstimator.network <bfnn_blocks.estimator.BFNNEstimator.network>`,
its derivatives and :func:`bfnn.grow`) on the ``k`` active slots, so the
fused and interpreted paths agree to rounding. A ``count`` outside
``1..N`` (never produced by the growth rule) falls back to the masked all-slot
form of :mod:`bfnn_blocks.bfnn`.

Functions are built once per :class:`~bfnn_blocks.bfnn.NetworkLayout` and
kept (they are immutable).
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca

from blocks.backend import CASADI

from . import bfnn
from ._xp import to_matrix
from .bfnn import NetworkLayout

__all__ = ["network_function", "rate_function", "insert_function", "network_call", "rate_call", "grow_call"]


def _active(lay: NetworkLayout, X: Any, Z: Any, xi: Any, eta: Any, k: int) -> tuple[list, list, list]:
    """``(vartheta, W rows, f)`` over the first ``k`` slots, as lists of SX scalars."""
    n, m, N = lay.n, lay.m, lay.N
    d2 = []
    for j in range(k):
        acc = None
        for i in range(n):
            e = Z[j * n + i] - xi[i]
            acc = e * e if acc is None else acc + e * e
        d2.append(acc)
    d2min = d2[0]
    for v in d2[1:]:
        d2min = ca.fmin(d2min, v)
    e2 = eta * eta
    s = [ca.exp((d2min - v) / e2) for v in d2]
    tot = s[0]
    for v in s[1:]:
        tot = tot + v
    th = [v / tot for v in s]
    a = N * (n + 1)
    w = [[X[j * m + l] + Z[a + j * m + l] for l in range(m)] for j in range(k)]
    f = []
    for l in range(m):
        acc = th[0] * w[0][l]
        for j in range(1, k):
            acc = acc + th[j] * w[j][l]
        f.append(acc)
    return th, w, f, d2min


def _switch(name: str, inputs: list, cases: list, general: Any) -> Any:
    """``F(count, *inputs)``: one never-inlined call node dispatching on ``count``."""
    names = [f"{name}_{k}" for k in range(len(cases))]
    fns = [ca.Function(nm, inputs, outs) for nm, outs in zip(names, cases)]
    sw = ca.Function.conditional(f"{name}_switch", fns, general)
    k_mx = ca.MX.sym("count")
    args_mx = [ca.MX.sym(f"a{i}", v.sparsity()) for i, v in enumerate(inputs)]
    return ca.Function(name, [k_mx] + args_mx, sw.call([k_mx] + args_mx), {"never_inline": True})


def _key(lay: NetworkLayout) -> str:
    return f"N{lay.N}n{lay.n}m{lay.m}"


@functools.lru_cache(maxsize=None)
def network_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, eta) -> (f (m), vartheta (N), d2min)``: output (14), regressor, distance (11)."""
    X, Z = ca.SX.sym("X", lay.N * lay.m), ca.SX.sym("Z", lay.z_size)
    xi, eta = ca.SX.sym("xi", lay.n), ca.SX.sym("eta")
    inputs = [X, Z, xi, eta]
    cases = []
    for k in range(lay.N + 1):
        if k == 0:
            f, th = bfnn.network_output(CASADI, lay, X, Z, xi, eta)
            cases.append([f, th, bfnn.nearest_sq_distance(CASADI, lay, Z, xi)])
            continue
        th, _, f, d2min = _active(lay, X, Z, xi, eta, k)
        cases.append([ca.vertcat(*f), ca.vertcat(*(th + [ca.SX(0.0)] * (lay.N - k))), d2min])
    general = ca.Function(f"net_{_key(lay)}_all", inputs, cases[0])
    return _switch(f"net_{_key(lay)}", inputs, cases, general)


@functools.lru_cache(maxsize=None)
def rate_function(lay: NetworkLayout) -> Any:
    """``(count, vartheta, X, Z, sig, delta, Gamma) -> dX/dt (N*m)``: the adaptive law (26)."""
    N, n, m = lay.N, lay.n, lay.m
    X, Z = ca.SX.sym("X", N * m), ca.SX.sym("Z", lay.z_size)
    th, sig = ca.SX.sym("th", N), ca.SX.sym("sig", m)
    delta, gamma = ca.SX.sym("delta"), ca.SX.sym("Gamma")
    inputs = [th, X, Z, sig, delta, gamma]
    a = N * (n + 1)
    cases = []
    for k in range(N + 1):
        if k == 0:  # the masked all-slot law
            mask = lay.mask(Z)
            w = X + Z[a:a + N * m]
            rows = [mask[j] * (-gamma * (th[j] * sig[l] + delta * w[j * m + l])) for j in range(N) for l in range(m)]
        else:  # the numpy fast path's arithmetic: -Gamma (vartheta_j sig + delta W_j) on active slots
            rows = [-gamma * (th[j] * sig[l] + delta * (X[j * m + l] + Z[a + j * m + l]))
                    for j in range(k) for l in range(m)] + [ca.SX(0.0)] * ((N - k) * m)
        cases.append([ca.vertcat(*rows)])
    general = ca.Function(f"rate_{_key(lay)}_all", inputs, cases[0])
    return _switch(f"rate_{_key(lay)}", inputs, cases, general)


@functools.lru_cache(maxsize=None)
def insert_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, f, need) -> Z_new``: the insertion of :func:`bfnn.grow` at slot ``count``.

    ``f`` is the network output at ``xi`` before the insertion and ``need``
    (0 or 1) whether the nearest centre is farther than Theta. Case ``k < N``
    writes slot ``k`` only; case ``N`` (full) sets the saturated flag instead.
    """
    N, n, m = lay.N, lay.n, lay.m
    X, Z = ca.SX.sym("X", N * m), ca.SX.sym("Z", lay.z_size)
    xi, f, need = ca.SX.sym("xi", n), ca.SX.sym("f", m), ca.SX.sym("need")
    inputs = [X, Z, xi, f, need]
    a = N * (n + 1)
    i_count, i_sat = N * (n + m + 1), N * (n + m + 1) + 1
    cases = []
    for k in range(N + 1):
        if k == 0:  # the masked all-slot insertion of bfnn.grow
            cases.append([_insert_all(lay, X, Z, xi, f, need)])
            continue
        z = [Z[i] for i in range(lay.z_size)]
        if k < N:
            for i in range(n):
                z[k * n + i] = ca.if_else(need, xi[i], Z[k * n + i])
            z[N * n + k] = Z[N * n + k] + need
            for l in range(m):
                z[a + k * m + l] = ca.if_else(need, f[l] - X[k * m + l], Z[a + k * m + l])
            z[i_count] = Z[i_count] + need
            z[i_sat] = ca.fmax(Z[i_sat], 0.0)
        else:
            z[i_sat] = ca.fmax(Z[i_sat], need)
        cases.append([ca.vertcat(*z)])
    general = ca.Function(f"insert_{_key(lay)}_all", inputs, cases[0])
    return _switch(f"insert_{_key(lay)}", inputs, cases, general)


def _insert_all(lay: NetworkLayout, X: Any, Z: Any, xi: Any, f: Any, need: Any) -> Any:
    """The insertion step of :func:`bfnn.grow` over all slots (masks by ``index == count``)."""
    xp = CASADI
    N, n, m = lay.N, lay.n, lay.m
    count, centres, offsets = lay.count(Z), lay.centres(xp, Z), lay.offsets(xp, Z)
    add = need * ca.if_else(count < N - 0.5, 1.0, 0.0)
    slot = ca.if_else(ca.DM(list(range(N))) == count, 1.0, 0.0) * add
    rows_n = xp.outer(slot, xp.ones((n,)))
    rows_m = xp.outer(slot, xp.ones((m,)))
    new_centres = centres + rows_n * (xp.outer(xp.ones((N,)), xi) - centres)
    target = xp.outer(xp.ones((N,)), f) - to_matrix(xp, X, N, m)
    new_offsets = offsets + rows_m * (target - offsets)
    saturated = ca.fmax(lay.saturated(Z), need * (1.0 - add))
    return lay.pack(xp, new_centres, lay.mask(Z) + slot, new_offsets, count + add, saturated)


def network_call(lay: NetworkLayout, X: Any, Z: Any, xi: Any, eta: Any) -> tuple[Any, Any]:
    """``(f (m, 1), vartheta (N, 1))`` of the network at ``xi`` (SX)."""
    k = lay.count(Z)
    f, th, _ = network_function(lay)(k, X, Z, xi, eta)
    return f, th


def rate_call(lay: NetworkLayout, th: Any, X: Any, Z: Any, sig: Any, delta: Any, gamma: Any) -> Any:
    """``dX/dt`` (N*m, 1) of the adaptive law (26) (SX)."""
    k = lay.count(Z)
    return rate_function(lay)(k, th, X, Z, sig, delta, gamma)


def grow_call(lay: NetworkLayout, X: Any, Z: Any, xi: Any, eta: Any, theta: Any) -> Any:
    """The discrete state after one growth step of :func:`bfnn.grow` (z_size, 1) (SX)."""
    k = lay.count(Z)
    f, _, d2min = network_function(lay)(k, X, Z, xi, eta)
    need = ca.if_else(d2min > theta * theta, 1.0, 0.0)
    return insert_function(lay)(k, X, Z, xi, f, need)
