r"""The networks of :mod:`bfnn_blocks.bfnn` over their active slots only, on CasADi.

A CasADi SX expression cannot branch, so the all-slot forms of
:mod:`bfnn_blocks.bfnn` evaluate every one of the ``N`` slots (masked) at
every evaluation, although only the first ``count`` are active (nodes are only
ever appended). What costs is the network itself (one exponential per slot):
it is a CasADi *switch* on ``count``, where case ``k`` is the expression over
the first ``k`` slots (zeros elsewhere), wrapped in a function that is never
inlined, so a symbolic expression holds one call node and generated C (the
fused path, FMU export) runs only the case of the current ``count``. AD
(linearization, Lie derivatives) differentiates through the switch case by
case (``count`` is piecewise constant: it has zero derivative).

The cases are SX functions: straight-line C over the ``k`` slots, without the
argument copies and loop set-up of vector operations (the paper loop runs
about a third faster than with MX cases). The cheap parts stay inline in the
caller's expression over all ``N`` slots, masked: the adaptive law (26) (one
product and sum per weight; a call node would cost more than the inactive
slots) and the nearest-distance test of growth (11), so the only call node at
every step is the switch. Only when a node is needed does the growth step
evaluate the network output and insert the node (a short-circuit branch).

Every case and inline form performs the arithmetic of the numpy fast paths
(:meth:`BFNNEstimator.network <bfnn_blocks.estimator.BFNNEstimator.network>`,
its derivatives and :func:`bfnn.grow`) on the active slots, and a masked
inactive slot contributes exactly zero, so the fused and interpreted paths
agree to rounding. A ``count`` outside ``1..N`` (never produced by the growth
rule; the numpy path raises on it) gives NaN outputs, so a compiled run stops
as non-finite.

Functions are built once per :class:`~bfnn_blocks.bfnn.NetworkLayout` and
kept (they are immutable).
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca

from blocks.compiled import c_bodies

from .bfnn import _FAR, NetworkLayout

__all__ = ["network_function", "rate_function", "insert_function", "grow_function", "network_call", "rate_call",
           "grow_call"]


def _fmin_chain(v: Any, k: int) -> Any:
    """``min(v[0], ..., v[k-1])`` as a chain of fmin (the order of the numpy fast path's reduction)."""
    out = v[0]
    for j in range(1, k):
        out = ca.fmin(out, v[j])
    return out


def _sq_distances(Z: Any, xi: Any, n: int, k: int) -> Any:
    """Squared distances (11) from ``xi`` to the first ``k`` centres, (k, 1): coordinates summed in order."""
    acc = None
    for i in range(n):
        e = Z[i:k * n:n] - xi[i]
        acc = e * e if acc is None else acc + e * e
    return acc


def _net_case(lay: NetworkLayout, k: int, name: str) -> Any:
    """Case ``k`` of :func:`network_function`: the network over the first ``k`` slots (SX).

    Sums run in slot order and products are the same IEEE operations as the numpy fast path's.
    """
    N, n, m = lay.N, lay.n, lay.m
    X, Z = ca.SX.sym("X", N * m), ca.SX.sym("Z", lay.z_size)
    xi, eta = ca.SX.sym("xi", n), ca.SX.sym("eta")
    d2 = _sq_distances(Z, xi, n, k)
    d2min = _fmin_chain(d2, k)
    s = ca.exp((d2min - d2) / (eta * eta))
    th = s / ca.dot(s, ca.DM.ones(k))
    a = N * (n + 1)
    f = ca.vertcat(*[ca.dot(X[l:k * m:m] + Z[a + l:a + k * m:m], th) for l in range(m)])
    return ca.Function(name, [X, Z, xi, eta], [f, ca.vertcat(th, ca.SX.zeros(N - k, 1)), d2min])


def _undefined(name: str, inputs: list, outputs: list) -> Any:
    """The default case (a ``count`` outside ``1..N``, which growth never produces): NaN outputs."""
    return ca.Function(name, inputs, [ca.DM.nan(o.sparsity()) for o in outputs])


def _key(lay: NetworkLayout) -> str:
    return f"N{lay.N}n{lay.n}m{lay.m}"


@functools.lru_cache(maxsize=None)
def network_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, eta) -> (f (m), vartheta (N), d2min)``: output (14), regressor, distance (11).

    One never-inlined call node dispatching on ``count`` to the case of that many slots.
    """
    cases = [_net_case(lay, k, f"net_{_key(lay)}_{k}") for k in range(1, lay.N + 1)]
    c = cases[0]
    general = _undefined(f"net_{_key(lay)}_undefined", c.sx_in(), c.call(c.sx_in()))
    sw = ca.Function.conditional(f"net_{_key(lay)}_switch", [general] + cases, general)
    k_mx = ca.MX.sym("count")
    args_mx = [ca.MX.sym(f"a{i}", c.sparsity_in(i)) for i in range(c.n_in())]
    c_bodies.register(f"net_{_key(lay)}", _network_c(lay))
    return ca.Function(f"net_{_key(lay)}", [k_mx] + args_mx, sw.call([k_mx] + args_mx), {"never_inline": True})


# C of the compiled kernels (blocks.compiled.c_bodies), in place of the CasADi functions' generated code:
# loops over the count read at run time, performing the cases' (or the masked form's) IEEE operations in
# their order; a NaN-propagating fmin as the generated helper; a null input pointer is zeros, a null
# output pointer an output not wanted.
_C_PRELUDE = """  static const casadi_real zero[{zeros}];
  const casadi_real *X = arg[{ix}] ? arg[{ix}] : zero, *Z = arg[{iz}] ? arg[{iz}] : zero;
  casadi_real cnt = {count};
  casadi_int j, l, k;
  (void)iw; (void)w; (void)mem;
  if (!(cnt >= 1. && cnt < {N} + 1.)) {{  /* outside 1..N (growth never gives it): NaN, as the default case */
    for (l = 0; l < {n_res}; ++l) if (res[l]) for (j = 0; j < {res_sizes}[l]; ++j) res[l][j] = NAN;
    return 0;
  }}
  k = (casadi_int)cnt;
#ifndef FMIN_NAN
#define FMIN_NAN(x, y) (((x) != (x) || (y) != (y)) ? (x) + (y) : fmin((x), (y)))
#define FMAX_NAN(x, y) (((x) != (x) || (y) != (y)) ? (x) + (y) : fmax((x), (y)))
#endif
"""


def _distances_c(lay: NetworkLayout, out: str) -> str:
    """C: ``d2[j]`` (11) to the ``k`` active centres (coordinates summed in order) and ``d2min``, their fmin chain."""
    n = lay.n
    return f"""  for (j = 0; j < k; ++j) {{
    e = Z[j * {n}] - xi[0];
    acc = e * e;
    for (l = 1; l < {n}; ++l) {{ e = Z[j * {n} + l] - xi[l]; acc = acc + e * e; }}
    {out}
  }}
"""


def _output_c(lay: NetworkLayout) -> str:
    """C: the regressor ``th`` (10) over the ``k`` active slots and the output ``f`` (14), from ``d2``."""
    m, a = lay.m, lay.N * (lay.n + 1)
    return _distances_c(lay, "d2[j] = acc;") + f"""  d2min = d2[0];
  for (j = 1; j < k; ++j) d2min = FMIN_NAN(d2min, d2[j]);
  if (k == 1) {{
    th[0] = 1.;  /* the one-node case: CasADi folds exp(0) / exp(0) to 1 */
  }} else {{
    eta2 = eta * eta;
    for (j = 0; j < k; ++j) th[j] = exp((d2min - d2[j]) / eta2);
    sum = th[0];
    for (j = 1; j < k; ++j) sum = sum + th[j];
    for (j = 0; j < k; ++j) th[j] = th[j] / sum;
  }}
  for (l = 0; l < {m}; ++l) {{
    acc = (X[l] + Z[{a} + l]) * th[0];
    for (j = 1; j < k; ++j) acc = acc + (X[j * {m} + l] + Z[{a} + j * {m} + l]) * th[j];
    f[l] = acc;
  }}
"""


def _inputs_c(lay: NetworkLayout, i_xi: int, i_eta: int) -> str:
    return f"""  casadi_real xi[{lay.n}], d2[{lay.N}], th[{lay.N}], f[{lay.m}], eta, eta2, d2min, e, acc, sum;
  for (l = 0; l < {lay.n}; ++l) xi[l] = arg[{i_xi}] ? arg[{i_xi}][l] : 0.;
  eta = arg[{i_eta}] ? arg[{i_eta}][0] : 0.;
  (void)eta2; (void)sum; (void)d2; (void)th; (void)f;
"""


def _network_c(lay: NetworkLayout) -> str:
    """The body of :func:`network_function` in C: the case of the run-time ``count``, as loops."""
    N, m = lay.N, lay.m
    head = _C_PRELUDE.format(zeros=max(N * m, lay.z_size), ix=1, iz=2, count="arg[0] ? arg[0][0] : 0.", N=N,
                             n_res=3, res_sizes=f"((const casadi_int[]){{{m}, {N}, 1}})")
    return head + _inputs_c(lay, 3, 4) + _output_c(lay) + f"""  if (res[0]) for (l = 0; l < {m}; ++l) res[0][l] = f[l];
  if (res[1]) {{ for (j = 0; j < k; ++j) res[1][j] = th[j]; for (; j < {N}; ++j) res[1][j] = 0.; }}
  if (res[2]) res[2][0] = d2min;
  return 0;
"""


def _grow_c(lay: NetworkLayout) -> str:
    """The body of :func:`grow_function` in C: the nearest active centre decides, the insertion as loops."""
    N, n, m = lay.N, lay.n, lay.m
    a, i_count, i_sat, zs = N * (n + 1), N * (n + m + 1), N * (n + m + 1) + 1, lay.z_size
    head = _C_PRELUDE.format(zeros=max(N * m, zs), ix=1, iz=2, count="arg[0] ? arg[0][0] : 0.", N=N,
                             n_res=1, res_sizes=f"((const casadi_int[]){{{zs}}})")
    return head + _inputs_c(lay, 3, 4) + f"""  casadi_real theta2 = arg[5] ? arg[5][0] : 0., *zn = res[0];
  if (!zn) return 0;
  for (j = 0; j < {zs}; ++j) zn[j] = Z[j];
""" + _distances_c(lay, "d2min = j ? FMIN_NAN(d2min, acc) : acc;") + f"""  if (!(d2min > theta2)) return 0;  /* no node needed: Z as it was */
  if (k < {N}) {{
""" + _output_c(lay) + f"""    for (l = 0; l < {n}; ++l) zn[k * {n} + l] = xi[l];
    zn[{N * n} + k] = Z[{N * n} + k] + 1.;
    for (l = 0; l < {m}; ++l) zn[{a} + k * {m} + l] = f[l] - X[k * {m} + l];
    zn[{i_count}] = Z[{i_count}] + 1.;
    zn[{i_sat}] = FMAX_NAN(Z[{i_sat}], 0.);
  }} else {{
    zn[{i_sat}] = FMAX_NAN(Z[{i_sat}], 1.);  /* full: only the saturated flag */
  }}
  return 0;
"""


def _rate_c(lay: NetworkLayout) -> str:
    """The body of :func:`rate_function` in C: the law on the ``count`` active slots, zeros beyond."""
    N, n, m = lay.N, lay.n, lay.m
    a, i_count = N * (n + 1), N * (n + m + 1)
    head = _C_PRELUDE.format(zeros=max(N * m, lay.z_size), ix=1, iz=2, count=f"Z[{i_count}]", N=N,
                             n_res=1, res_sizes=f"((const casadi_int[]){{{N * m}}})")
    return head + f"""  casadi_real sig[{m}], ng, delta, mask, thj;
  if (!res[0]) return 0;
  for (l = 0; l < {m}; ++l) sig[l] = arg[3] ? arg[3][l] : 0.;
  delta = arg[4] ? arg[4][0] : 0.;
  ng = -(arg[5] ? arg[5][0] : 0.);
  for (j = 0; j < k; ++j) {{
    thj = arg[0] ? arg[0][j] : 0.;
    mask = Z[{N * n} + j];
    for (l = 0; l < {m}; ++l)
      res[0][j * {m} + l] = (ng * (sig[l] * thj + delta * (X[j * {m} + l] + Z[{a} + j * {m} + l]))) * mask;
  }}
  for (j = k * {m}; j < {N * m}; ++j) res[0][j] = 0.;
  return 0;
"""


def _invalid(lay: NetworkLayout, count: Any) -> Any:
    """1 for a ``count`` outside ``1..N`` (which growth never produces), else 0."""
    return ca.logic_or(count < 0.5, count > lay.N + 0.5)


@functools.lru_cache(maxsize=None)
def insert_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, f) -> Z_new``: the insertion of :func:`bfnn.grow` at slot ``count`` (MX).

    ``f`` is the network output at ``xi`` before the insertion. With ``count < N`` slot ``count``
    gets centre ``xi``, its mask entry and the node count one more and weight offset ``f - X``,
    written at indices computed from ``count`` (generated C writes those entries only, and every
    other entry is returned exactly); with ``count = N`` (full) only the saturated flag is set.
    A ``count`` outside ``1..N`` gives NaN everywhere.
    """
    N, n, m = lay.N, lay.n, lay.m
    a = N * (n + 1)
    i_count, i_sat = N * (n + m + 1), N * (n + m + 1) + 1
    count, X, Z = ca.MX.sym("count"), ca.MX.sym("X", N * m), ca.MX.sym("Z", lay.z_size)
    xi, f = ca.MX.sym("xi", n), ca.MX.sym("f", m)
    at_n, at_m = count * n + ca.DM(list(range(n))), count * m + ca.DM(list(range(m)))
    z_ins = ca.MX(Z)
    z_ins.set_nz(xi, False, at_n)
    z_ins.set_nz(Z.get_nz(False, N * n + count) + 1.0, False, N * n + count)
    z_ins.set_nz(f - X.get_nz(False, at_m), False, a + at_m)
    z_ins.set_nz(Z[i_count] + 1.0, False, i_count)
    z_ins.set_nz(ca.fmax(Z[i_sat], 0.0), False, i_sat)
    z_full = ca.MX(Z)
    z_full.set_nz(ca.fmax(Z[i_sat], 1.0), False, i_sat)
    z_new = ca.if_else(count < N - 0.5, z_ins, z_full, True)  # a full network has no slot to write
    z_new = ca.if_else(_invalid(lay, count), ca.DM.nan(lay.z_size, 1), z_new, True)
    return ca.Function(f"insert_{_key(lay)}", [count, X, Z, xi, f], [z_new])


def _nearest_sq_distance(lay: NetworkLayout, Z: Any, xi: Any) -> Any:
    """Squared distance (11) to the nearest active centre over all ``N`` slots, inactive ones masked out.

    An active slot's distance is computed as in the switch's cases (an inactive slot adds
    ``_FAR``, an active one exactly 0), and fmin selects, so the value is the cases' exactly.
    """
    N, n = lay.N, lay.n
    d2 = _sq_distances(Z, xi, n, N) + (1.0 - lay.mask(Z)) * _FAR
    return _fmin_chain(d2, N)


@functools.lru_cache(maxsize=None)
def grow_function(lay: NetworkLayout) -> Any:
    """``(count, X, Z, xi, eta, Theta^2) -> Z_new``: one growth step of :func:`bfnn.grow` (MX).

    The nearest distance (11) over the masked slots decides; only when a node is needed (a
    short-circuit branch: at almost every step it is not) are the network output at ``xi``
    (:func:`network_function`) and the insertion (:func:`insert_function`) evaluated. Without
    a node the discrete state is returned unchanged, as the insertion would leave it.
    """
    N, n, m = lay.N, lay.n, lay.m
    count, Z = ca.SX.sym("count"), ca.SX.sym("Z", lay.z_size)
    xi, theta2 = ca.SX.sym("xi", n), ca.SX.sym("theta2")
    need = ca.logic_or(_nearest_sq_distance(lay, Z, xi) > theta2, _invalid(lay, count))
    need_fn = ca.Function(f"grow_need_{_key(lay)}", [count, Z, xi, theta2], [need])
    K, X, ZM = ca.MX.sym("count"), ca.MX.sym("X", N * m), ca.MX.sym("Z", lay.z_size)
    XI, ETA, TH2 = ca.MX.sym("xi", n), ca.MX.sym("eta"), ca.MX.sym("theta2")
    f = network_function(lay)(K, X, ZM, XI, ETA)[0]
    z_new = ca.if_else(need_fn(K, ZM, XI, TH2), insert_function(lay)(K, X, ZM, XI, f), ZM, True)
    c_bodies.register(f"grow_{_key(lay)}", _grow_c(lay))
    return ca.Function(f"grow_{_key(lay)}", [K, X, ZM, XI, ETA, TH2], [z_new], {"never_inline": True})


def network_call(lay: NetworkLayout, X: Any, Z: Any, xi: Any, eta: Any) -> tuple[Any, Any]:
    """``(f (m, 1), vartheta (N, 1))`` of the network at ``xi`` (SX)."""
    k = lay.count(Z)
    f, th, _ = network_function(lay)(k, X, Z, xi, eta)
    return f, th


@functools.lru_cache(maxsize=None)
def rate_function(lay: NetworkLayout) -> Any:
    """``(vartheta (N), X, Z, sig (m), delta, Gamma) -> dX/dt (N*m)``: the adaptive law (26) over all slots.

    ``-Gamma (vartheta_j sig + delta W_j)`` per weight (the numpy fast path's operations), times
    the slot's mask: 1 (exact) on an active slot, 0 on an inactive one, and NaN with a NaN
    regressor (a ``count`` outside ``1..N``). An SX function that is never inlined: symbolic
    work differentiates its masked form, and the compiled kernels run C over the ``count``
    active slots instead (writing zeros beyond them, as the mask gives for the zero regressor
    and weights of a slot never grown).
    """
    N, n, m = lay.N, lay.n, lay.m
    a = N * (n + 1)
    th, X, Z = ca.SX.sym("th", N), ca.SX.sym("X", N * m), ca.SX.sym("Z", lay.z_size)
    sig, delta, gamma = ca.SX.sym("sig", m), ca.SX.sym("delta"), ca.SX.sym("gamma")
    mask = lay.mask(Z)
    rows = []
    for j in range(N):
        for l in range(m):
            w = X[j * m + l] + Z[a + j * m + l]
            rows.append(-gamma * (sig[l] * th[j] + delta * w) * mask[j])
    name = f"rate_{_key(lay)}"
    c_bodies.register(name, _rate_c(lay))
    return ca.Function(name, [th, X, Z, sig, delta, gamma], [ca.vertcat(*rows)], {"never_inline": True})


def rate_call(lay: NetworkLayout, th: Any, X: Any, Z: Any, sig: Any, delta: Any, gamma: Any) -> Any:
    """``dX/dt`` (N*m, 1) of the adaptive law (26): one call node of :func:`rate_function` (SX)."""
    return rate_function(lay)(th, X, Z, sig, delta, gamma)


def grow_call(lay: NetworkLayout, X: Any, Z: Any, xi: Any, eta: Any, theta: Any) -> Any:
    """The discrete state after one growth step of :func:`bfnn.grow` (z_size, 1) (SX)."""
    return grow_function(lay)(lay.count(Z), X, Z, xi, eta, theta * theta)
