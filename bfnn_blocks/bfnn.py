r"""The broad fuzzy neural network (10)-(14) with a fixed capacity and an active mask.

Network with ``N`` slots, input dimension ``n``, output dimension ``m``:

* membership of node ``j`` (10), (13): ``s_j = exp(-|xi - c_j|^2 / eta^2)``
  (the product (13) of per-input Gaussians (10) with a common width eta);
* regressor ``vartheta_j = a_j s_j / sum_k a_k s_k`` with the active mask ``a``;
* output (14) ``f(xi) = sum_j vartheta_j W_j = W^T vartheta`` (``W`` is ``(N, m)``).

All distances are shifted by the nearest active one before the exponential,
``s_j = exp(-(d_j^2 - d_min^2)/eta^2)``: vartheta is unchanged (the factor
cancels in the ratio) but the nearest node has ``s = 1``, so the denominator is
>= 1 and nothing underflows even far from every centre.

Node growth (11), (12), (14). Eq. (12) is garbled in the paper (it makes the
new centre the scalar ``beta |x - c_bar|``). The rule used here: when the
distance (11) from the input to the nearest active centre exceeds ``Theta``
(the text after (11); the case split of (14) reads backwards), a node is added
with centre ``c_new = xi`` (the current input: it is the point the network is
worst placed to represent, and it keeps every centre inside the visited
region, which ``beta |x - c_bar|`` would not) and weight
``W_new = f(xi)`` (the current output there). Then ``f`` is continuous in time
at the insertion: with ``S = sum s_j`` and ``N = sum s_j W_j`` before,
``f_new(xi) = (N + s_new W_new)/(S + s_new) = f(xi)`` because ``N/S = f(xi)``.

Layout of the discrete state (row-major flattening), length ``N (n + m + 1) + 2``::

    [centres (N*n) | mask (N) | weight offsets (N*m) | count | saturated]

The continuous state holds the adapted weights ``X`` (N*m); the effective
weights are ``W = X + offsets``. The offsets exist only because a discrete
update may change only the discrete state: setting ``offset_new = f(xi) - X_new``
gives the new node its weight without touching the continuous state, and
``d/dt W = d/dt X``, so the adaptive law (26) acts on ``W`` unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .backend_arrays import to_matrix, to_vector, vmin

__all__ = ["NetworkLayout", "regressor", "network_output", "grow", "nearest_sq_distance",
           "active_nearest_sq_distance", "active_regressor"]

_FAR = 1e30  # squared distance given to inactive slots when searching the nearest active centre


@dataclass(frozen=True)
class NetworkLayout:
    """Sizes of a network: ``N`` slots, input dimension ``n``, output dimension ``m``."""

    N: int
    n: int
    m: int

    @property
    def z_size(self) -> int:
        return self.N * (self.n + self.m + 1) + 2

    def centres(self, xp: Any, z: Any) -> Any:
        return to_matrix(xp, z[0:self.N * self.n], self.N, self.n)

    def mask(self, z: Any) -> Any:
        return z[self.N * self.n:self.N * (self.n + 1)]

    def offsets(self, xp: Any, z: Any) -> Any:
        a = self.N * (self.n + 1)
        return to_matrix(xp, z[a:a + self.N * self.m], self.N, self.m)

    def count(self, z: Any) -> Any:
        return z[self.N * (self.n + self.m + 1)]

    def saturated(self, z: Any) -> Any:
        return z[self.N * (self.n + self.m + 1) + 1]

    def weights(self, xp: Any, x: Any, z: Any) -> Any:
        """Effective weights ``W = X + offsets``, (N, m)."""
        return to_matrix(xp, x, self.N, self.m) + self.offsets(xp, z)

    def initial_z(self, c0: np.ndarray) -> np.ndarray:
        """One active node at ``c0`` (the paper starts with k = 1)."""
        z = np.zeros(self.z_size)
        z[0:self.n] = c0
        z[self.N * self.n] = 1.0
        z[self.N * (self.n + self.m + 1)] = 1.0
        return z

    def pack(self, xp: Any, centres: Any, mask: Any, offsets: Any, count: Any, saturated: Any) -> Any:
        return xp.concat([to_vector(xp, centres), mask, to_vector(xp, offsets), xp.stack([count, saturated])])


def _sq_distances(xp: Any, centres: Any, xi: Any) -> Any:
    # (c - xi) by an outer product: CasADi has no broadcasting; same arithmetic as the numpy fast path
    diff = centres - xp.outer(xp.ones((centres.shape[0],)), xi)
    return xp.sum(diff * diff, axis=1)


def nearest_sq_distance(xp: Any, lay: NetworkLayout, z: Any, xi: Any) -> Any:
    """Squared distance (11) from ``xi`` to the nearest active centre."""
    d2 = _sq_distances(xp, lay.centres(xp, z), xi)
    return vmin(xp, d2 + (1.0 - lay.mask(z)) * _FAR)


def active_nearest_sq_distance(lay: NetworkLayout, z: np.ndarray, xi: np.ndarray) -> float:
    """Numpy fast path of :func:`nearest_sq_distance` over the ``count`` active slots only."""
    k = int(z[lay.N * (lay.n + lay.m + 1)])
    diff = z[0:k * lay.n].reshape(k, lay.n) - xi
    return float(np.minimum.reduce(np.add.reduce(diff * diff, axis=1)))


def active_regressor(lay: NetworkLayout, z: np.ndarray, xi: np.ndarray, eta: float) -> tuple[int, np.ndarray]:
    """Numpy fast path: ``(k, vartheta[:k])`` over the ``k`` active slots only.

    Nodes are only ever appended, so the active slots are the first ``count``;
    this gives the same numbers as :func:`regressor` at a fraction of the cost.
    """
    k = int(z[lay.N * (lay.n + lay.m + 1)])
    diff = z[0:k * lay.n].reshape(k, lay.n) - xi
    d2 = (diff * diff).sum(axis=1)
    s = np.exp((d2.min() - d2) / (eta * eta))
    return k, s / s.sum()


def regressor(xp: Any, lay: NetworkLayout, z: Any, xi: Any, eta: Any) -> Any:
    """Normalised memberships vartheta (N,) of (14); zero on inactive slots, summing to 1."""
    if not xp.symbolic:
        k, th = active_regressor(lay, z, xi, eta)
        out = np.zeros(lay.N)
        out[:k] = th
        return out
    mask = lay.mask(z)
    d2 = _sq_distances(xp, lay.centres(xp, z), xi)
    d2min = vmin(xp, d2 + (1.0 - mask) * _FAR)
    s = mask * xp.exp(-xp.maximum(d2 - d2min, 0.0) / (eta * eta))
    return s / xp.sum(s)


def network_output(xp: Any, lay: NetworkLayout, x: Any, z: Any, xi: Any, eta: Any) -> tuple[Any, Any]:
    """``(f, vartheta)``: output (14) ``f = W^T vartheta`` (m,) and the regressor (N,)."""
    if not xp.symbolic:
        k, tk = active_regressor(lay, z, xi, eta)
        a = lay.N * (lay.n + 1)
        w = x[0:k * lay.m].reshape(k, lay.m) + z[a:a + k * lay.m].reshape(k, lay.m)
        th = np.zeros(lay.N)
        th[:k] = tk
        return tk @ w, th
    th = regressor(xp, lay, z, xi, eta)
    return lay.weights(xp, x, z).T @ th, th


def grow(xp: Any, lay: NetworkLayout, x: Any, z: Any, xi: Any, eta: Any, Theta: Any) -> tuple[Any, Any, Any]:
    """One growth step: the new discrete state, whether a node is needed, whether it was added.

    A node is needed when the nearest active centre is farther than ``Theta``
    (strictly); it is added at the next free slot unless all ``N`` are used,
    in which case the saturated flag is set instead.
    """
    mask = lay.mask(z)
    count = lay.count(z)
    centres = lay.centres(xp, z)
    offsets = lay.offsets(xp, z)
    d2 = _sq_distances(xp, centres, xi)
    need = vmin(xp, d2 + (1.0 - mask) * _FAR) > Theta * Theta
    room = count < lay.N - 0.5
    add = xp.where(need, xp.where(room, 1.0, 0.0), 0.0)
    f_here, _ = network_output(xp, lay, x, z, xi, eta)
    slot = xp.where(_index_vector(xp, lay.N) == count, 1.0, 0.0) * add
    rows_n = xp.outer(slot, xp.ones((lay.n,)))
    rows_m = xp.outer(slot, xp.ones((lay.m,)))
    x_mat = to_matrix(xp, x, lay.N, lay.m)
    new_centres = centres + rows_n * (xp.outer(xp.ones((lay.N,)), xi) - centres)
    target = xp.outer(xp.ones((lay.N,)), f_here) - x_mat
    new_offsets = offsets + rows_m * (target - offsets)
    saturated = xp.maximum(lay.saturated(z), xp.where(need, 1.0 - add, 0.0))
    z_new = lay.pack(xp, new_centres, mask + slot, new_offsets, count + add, saturated)
    return z_new, need, add


def _index_vector(xp: Any, n: int) -> Any:
    if xp.symbolic:
        import casadi as ca
        return ca.DM(list(range(n)))
    return np.arange(n, dtype=float)
