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
fused and interpreted paths agree to rounding. Cases are MX functions of
vector operations over the ``k`` slots (strided slices of the centres, dot
products over the slots), which CasADi generates as loops: the C of a case is
a few dozen lines whatever ``k``. The growth step evaluates the network output
only when a node is needed (a short-circuit branch). A ``count`` outside
``1..N`` (never produced by the growth rule; the numpy path raises on it)
gives NaN outputs, so a compiled run stops as non-finite.

Functions are built once per :class:`~bfnn_blocks.bfnn.NetworkLayout` and
kept (they are immutable).
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca

from .bfnn import NetworkLayout

__all__ = ["network_function", "rate_function", "insert_function", "network_call", "rate_call", "grow_call",
           "grow_function"]


def _fmin_chain(v: Any, k: int) -> Any:
    """``min(v[0], ..., v[k-1])`` as a chain of fmin (the order of the numpy fast path's reduction)."""
    out = v[0]
    for j in range(1, k):
        out = ca.fmin(out, v[j])
    return out


def _sq_distances(Z: Any, xi: Any, n: int, k: int) -> Any:
    """Squared distances (11) from ``xi`` to the first ``k`` centres, (k, 1): one strided loop per coordinate."""
    acc = None
    for i in range(n):
        e = Z[i:k * n:n] - xi[i]
        acc = e * e if acc is None else acc + e * e
    return acc


def _net_case(lay: NetworkLayout, k: int, name: str) -> Any:
    """Case ``k`` of :func:`network_function`: vector operations over the first ``k`` slots (MX).

    One coordinate of every centre (a strided slice), one output component of every weight: CasADi
    generates each operation as one loop, so the C of a case is a few dozen lines whatever ``k``
    (unrolled SX cases made the paper loop's C megabytes long). Sums run in slot order from zero
    and products are the same IEEE operations as the numpy fast path's.
    """
    N, n, m = lay.N, lay.n, lay.m
    X, Z = ca.MX.sym("X", N * m), ca.MX.sym("Z", lay.z_size)
    xi, eta = ca.MX.sym("xi", n), ca.MX.sym("eta")
    d2 = _sq_distances(Z, xi, n, k)
    d2min = _fmin_chain(d2, k)
    s = ca.exp((d2min - d2) / (eta * eta))
    th = s / ca.dot(s, ca.DM.ones(k))
    a = N * (n + 1)
    f = ca.vertcat(*[ca.dot(X[l:k * m:m] + Z[a + l:a + k * m:m], th) for l in range(m)])
    return ca.Function(name, [X, Z, xi, eta], [f, ca.vertcat(th, ca.MX.zeros(N - k, 1)), d2min])


def _undefined(name: str, inputs: list, outputs: list) -> Any:
    """The default case (a ``count`` outside ``1..N``, which growth never produces): NaN outputs."""
    return ca.Function(name, inputs, [ca.DM.nan(o.sparsity()) for o in outputs])


def _switch(name: str, cases: list, general: Any) -> Any:
    """``F(count, *inputs)``: one never-inlined call node dispatching on ``count`` (case 0: ``general``)."""
    sw = ca.Function.conditional(f"{name}_switch", [general] + cases, general)
    k_mx = ca.MX.sym("count")
    args_mx = [ca.MX.sym(f"a{i}", general.sparsity_in(i)) for i in range(general.n_in())]
    return ca.Function(name, [k_mx] + args_mx, sw.call([k_mx] + args_mx), {"never_inline": True})


def _key(lay: NetworkLayout) -> str:
    return f"N{lay.N}n{lay.n}m{lay.m}"


@functools.lru_cache(maxsize=None)
def network_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, eta) -> (f (m), vartheta (N), d2min)``: output (14), regressor, distance (11)."""
    cases = [_net_case(lay, k, f"net_{_key(lay)}_{k}") for k in range(1, lay.N + 1)]
    c = cases[0]
    ins = [c.mx_in(i) for i in range(c.n_in())]
    general = _undefined(f"net_{_key(lay)}_undefined", ins, c.call(ins))
    return _switch(f"net_{_key(lay)}", cases, general)


@functools.lru_cache(maxsize=None)
def rate_function(lay: NetworkLayout) -> Any:
    """``(count, vartheta, X, Z, sig, delta, Gamma) -> dX/dt (N*m)``: the adaptive law (26).

    Case ``k``: ``-Gamma (vartheta_j sig + delta W_j)`` on the ``k`` active slots (the numpy fast
    path's arithmetic, as ``m x k`` matrix operations), zero elsewhere.
    """
    N, n, m = lay.N, lay.n, lay.m
    a = N * (n + 1)
    cases = []
    for k in range(1, N + 1):
        X, Z = ca.MX.sym("X", N * m), ca.MX.sym("Z", lay.z_size)
        th, sig = ca.MX.sym("th", N), ca.MX.sym("sig", m)
        delta, gamma = ca.MX.sym("delta"), ca.MX.sym("Gamma")
        W = ca.reshape(X[0:k * m] + Z[a:a + k * m], m, k)
        R = -gamma * (ca.mtimes(sig, th[0:k].T) + delta * W)  # sig th^T: one product per entry
        cases.append(ca.Function(f"rate_{_key(lay)}_{k}", [th, X, Z, sig, delta, gamma],
                                 [ca.vertcat(ca.reshape(R, k * m, 1), ca.MX.zeros((N - k) * m, 1))]))
    c = cases[0]
    ins = [c.mx_in(i) for i in range(c.n_in())]
    return _switch(f"rate_{_key(lay)}", cases, _undefined(f"rate_{_key(lay)}_undefined", ins, c.call(ins)))


@functools.lru_cache(maxsize=None)
def insert_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, f, need) -> Z_new``: the insertion of :func:`bfnn.grow` at slot ``count``.

    ``f`` is the network output at ``xi`` before the insertion and ``need``
    (0 or 1) whether the nearest centre is farther than Theta. Case ``k < N``
    writes slot ``k`` only; case ``N`` (full) sets the saturated flag instead.
    """
    N, n, m = lay.N, lay.n, lay.m
    a = N * (n + 1)
    i_count, i_sat = N * (n + m + 1), N * (n + m + 1) + 1
    cases = []
    for k in range(1, N + 1):
        X, Z = ca.MX.sym("X", N * m), ca.MX.sym("Z", lay.z_size)
        xi, f, need = ca.MX.sym("xi", n), ca.MX.sym("f", m), ca.MX.sym("need")
        if k < N:
            parts = [Z[0:k * n], ca.if_else(need, xi, Z[k * n:(k + 1) * n]), Z[(k + 1) * n:N * n + k],
                     Z[N * n + k] + need, Z[N * n + k + 1:a + k * m],
                     ca.if_else(need, f - X[k * m:(k + 1) * m], Z[a + k * m:a + (k + 1) * m]),
                     Z[a + (k + 1) * m:i_count], Z[i_count] + need, ca.fmax(Z[i_sat], 0.0)]
        else:
            parts = [Z[0:i_sat], ca.fmax(Z[i_sat], need)]
        cases.append(ca.Function(f"insert_{_key(lay)}_{k}", [X, Z, xi, f, need], [ca.vertcat(*parts)]))
    c = cases[0]
    ins = [c.mx_in(i) for i in range(c.n_in())]
    return _switch(f"insert_{_key(lay)}", cases, _undefined(f"insert_{_key(lay)}_undefined", ins, c.call(ins)))


@functools.lru_cache(maxsize=None)
def grow_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, eta, Theta^2) -> Z_new``: one growth step of :func:`bfnn.grow`.

    Case ``k`` computes the nearest distance (11) over the ``k`` active slots; only when a node is
    needed (a short-circuit branch: at almost every step it is not) does it evaluate the network
    output at ``xi`` and insert the node (:func:`insert_function`'s case ``k``). Without a node
    the discrete state is returned unchanged, as the insertion with ``need = 0`` would.
    """
    N, n = lay.N, lay.n
    net, ins = network_function(lay), insert_function(lay)
    cases = []
    for k in range(1, N + 1):
        X, Z = ca.MX.sym("X", N * lay.m), ca.MX.sym("Z", lay.z_size)
        xi, eta, theta2 = ca.MX.sym("xi", n), ca.MX.sym("eta"), ca.MX.sym("theta2")
        need = _fmin_chain(_sq_distances(Z, xi, n, k), k) > theta2
        f = net(k, X, Z, xi, eta)[0]
        z_new = ca.if_else(need, ins(k, X, Z, xi, f, 1.0), Z, True)
        cases.append(ca.Function(f"grow_{_key(lay)}_{k}", [X, Z, xi, eta, theta2], [z_new]))
    c = cases[0]
    args = [c.mx_in(i) for i in range(c.n_in())]
    return _switch(f"grow_{_key(lay)}", cases, _undefined(f"grow_{_key(lay)}_undefined", args, c.call(args)))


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
    return grow_function(lay)(lay.count(Z), X, Z, xi, eta, theta * theta)
