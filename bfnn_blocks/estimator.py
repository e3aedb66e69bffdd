r"""Growing BFNN estimators of D_x, C_x, G_x with the adaptive law (26).

One block per estimated quantity (22). The network weights are the block's
continuous state, adapted by (26) with sigma-modification; the membership
nodes (centres, mask, count) are its discrete state, grown by a periodic
update (see :mod:`bfnn_blocks.bfnn` for the growth rule replacing the garbled
eq. (12)).

Adaptive law, index form. With ``W_j`` the ``(rows, cols)`` weight of node
``j`` and ``hat f = sum_j vartheta_j W_j``, the term of (25) is
``z2^T tilde f a = sum_j vartheta_j sum_{kl} tilde W_j[k, l] z2_k a_l``
(``a = alpha1dot`` for D_x, ``alpha1`` for C_x, none for G_x). The law::

    d/dt W_j = -Gamma (vartheta_j z2 a^T + delta W_j)           (26)

therefore gives, for constant ideal weights ``W*`` and ``tilde W = W - W*``,
``d/dt (1/(2 Gamma)) |tilde W|^2 + z2^T tilde f a = -delta tilde W . W``
exactly. With ``Gamma = 1`` (the paper prints none) it is the paper's (26).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from blocks import Block, LocalContext, finite, nonnegative, positive
from blocks.errors import ParameterError

from . import bfnn, bfnn_active
from .backend_arrays import to_matrix, to_vector
from .errors import NodeCapacityError


# ufuncs called directly: the ndarray.sum/min wrappers cost more than the sums of a few nodes
_add, _minimum, _exp = np.add, np.minimum, np.exp

__all__ = ["BFNNEstimator", "InertiaEstimator", "CoriolisEstimator", "GravityEstimator"]

_POLICIES = ("error", "saturate")


class BFNNEstimator(Block):
    r"""A growing normalised Gaussian network (10)-(14) whose weights follow the adaptive law (26).

    Parameters
    ----------
    inputs : sequence of (str, int)
        Network input ports and their sizes, concatenated into the input
        ``xi`` in this order, e.g. ``[("q", 2)]`` or ``[("q", 2), ("qdot", 2)]``.
    output_shape : tuple of int
        Shape of the estimate: ``(2, 2)`` for a matrix, ``(2,)`` for a vector.
    multiplier : str or None
        Name of the input vector ``a`` (length ``output_shape[-1]``) that the
        estimated matrix multiplies in the control law, e.g. ``"alpha1dot"``;
        None for a vector estimate.
    N_max : int
        Capacity (number of node slots). The state size never changes.
    period : float
        Period of the growth update [s] (default 1e-3).
    capacity_policy : {"error", "saturate"}
        What happens when a node is needed and all slots are used:
        ``"error"`` raises :class:`~bfnn_blocks.errors.NodeCapacityError`
        (numpy path; on the symbolic path the flag is set and the terminal
        event ``capacity`` fires); ``"saturate"`` stops growing and sets the
        ``saturated`` output to 1.
    Theta : float
        Growth threshold on the distance (11) (parameter).
    eta : float or None
        Width of the Gaussian memberships (10) (parameter; the paper gives no
        value; default ``Theta``, so neighbouring nodes overlap at ``exp(-1)``).
    delta : float
        Sigma-modification gain of (26) [1/s] (parameter, >= 0).
    Gamma : float
        Adaptation gain of (26) (parameter, > 0; default 1).
    c0 : sequence of float or None
        Centre of the initial node (parameter; default 0). Put it at the
        initial network input.
    w0 : sequence of float or None
        Initial weight of the initial node, flattened row-major (parameter; default 0).
    name : str, optional

    Ports
    -----
    inputs: the network inputs; ``z2`` (rows,) [m/s]; the multiplier, if any.
    outputs: ``estimate`` (output_shape), ``vartheta`` (N_max,) (both with
    feedthrough from the network inputs only), ``nodes`` () number of active
    nodes, ``saturated`` () 1 once growth was refused, ``weights`` (N_max*m,)
    effective weights (state only).
    """

    def __init__(self, *, inputs: Sequence[tuple[str, int]], output_shape: Sequence[int],
                 multiplier: str | None, Theta: float, delta: float, Gamma: float = 1.0,
                 eta: float | None = None, N_max: int = 16, period: float = 1e-3,
                 capacity_policy: str = "error", c0: Sequence[float] | None = None,
                 w0: Sequence[float] | None = None, name: str | None = None) -> None:
        super().__init__(name)
        if capacity_policy not in _POLICIES:
            raise ParameterError(f"block '{self.name}': capacity_policy must be one of {_POLICIES}, "
                                 f"got {capacity_policy!r}", block=self.name, parameter="capacity_policy")
        if not isinstance(N_max, (int, np.integer)) or N_max < 1:
            raise ParameterError(f"block '{self.name}': N_max must be an integer >= 1, got {N_max!r}",
                                 block=self.name, parameter="N_max")
        self.output_shape = tuple(int(s) for s in output_shape)
        m = int(np.prod(self.output_shape))
        self.in_ports = [(str(p), int(k)) for p, k in inputs]
        n = sum(k for _, k in self.in_ports)
        self.layout = bfnn.NetworkLayout(int(N_max), n, m)
        self.multiplier = multiplier
        self.capacity_policy = capacity_policy
        rows = self.output_shape[0]
        if multiplier is not None and len(self.output_shape) != 2:
            raise ParameterError(f"block '{self.name}': a multiplier needs a matrix output_shape",
                                 block=self.name, parameter="multiplier")

        self.declare_parameter("Theta", Theta, check=positive, doc="growth distance threshold (11)")
        self.declare_parameter("eta", Theta if eta is None else eta, check=positive, doc="membership width (10)")
        self.declare_parameter("delta", delta, check=nonnegative, doc="sigma-modification gain of (26) [1/s]")
        self.declare_parameter("Gamma", Gamma, check=positive, doc="adaptation gain of (26)")
        self.declare_parameter("c0", np.zeros(n) if c0 is None else c0, shape=(n,), check=finite,
                               doc="centre of the initial node")
        self.declare_parameter("w0", np.zeros(m) if w0 is None else w0, shape=(m,), check=finite,
                               doc="weight of the initial node (row-major)")
        lay = self.layout
        self.declare_state(lay.N * m, initial=self._initial_weights)
        self.declare_discrete_state(lay.z_size, initial=self._initial_nodes)
        for port, size in self.in_ports:
            self.declare_input(port, size)
        self.declare_input("z2", rows)
        if multiplier is not None:
            self.declare_input(multiplier, self.output_shape[1])
        net_in = tuple(p for p, _ in self.in_ports)
        self.declare_cache("network", self.network, depends_on=net_in)
        self.declare_output("estimate", self.output_shape, self.calc_estimate, feedthrough=net_in)
        self.declare_output("vartheta", lay.N, self.calc_vartheta, feedthrough=net_in)
        self.declare_output("nodes", (), self.calc_nodes, feedthrough=())
        self.declare_output("saturated", (), self.calc_saturated, feedthrough=())
        self.declare_output("weights", lay.N * m, self.calc_weights, feedthrough=())
        self.declare_periodic_update(period, self.grow_nodes)
        if capacity_policy == "error":
            self.declare_event(
                "capacity", self.capacity_guard, direction=-1, error_type=NodeCapacityError,
                error=f"BFNN '{self.name}' needed a new node but all N_max = {lay.N} slots are used; "
                      f"raise N_max or Theta, or use capacity_policy='saturate'")

    def _initial_weights(self, p: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([p["w0"], np.zeros((self.layout.N - 1) * self.layout.m)])

    def _initial_nodes(self, p: dict[str, np.ndarray]) -> np.ndarray:
        return self.layout.initial_z(p["c0"])

    def capacity_guard(self, ctx: LocalContext) -> Any:
        """Guard of the ``capacity`` event: 0.5 while growth was never refused, -0.5 after."""
        return 0.5 - self.layout.saturated(ctx.z)

    # ------------------------------------------------------------------ helpers
    def network_input(self, ctx: LocalContext) -> Any:
        """The input ``xi`` of the network: the network input ports concatenated."""
        if len(self.in_ports) == 1:
            return ctx.u[self.in_ports[0][0]]
        return ctx.xp.concat([ctx.u[p] for p, _ in self.in_ports])

    def _shape_output(self, xp: Any, f: Any) -> Any:
        if len(self.output_shape) == 2:
            return to_matrix(xp, f, *self.output_shape)
        return f

    def network(self, ctx: LocalContext) -> tuple[Any, Any, Any, Any]:
        """Cache ``network``: ``(k, vartheta, W, f)``, shared by the outputs and the adaptive law.

        On numpy only the ``k`` active slots (nodes are only ever appended, so
        they are the first ``count``): ``vartheta`` (k,), effective weights
        ``W`` (k, m), output ``f = W^T vartheta`` (m,); the same arithmetic as
        :func:`bfnn.active_regressor`. On CasADi ``(None, vartheta (N, 1),
        None, f)`` from one call node of :mod:`bfnn_blocks.bfnn_active` (a
        switch on ``count``: generated code evaluates the active slots only),
        built once per evaluation.
        """
        xp, lay = ctx.xp, self.layout
        if xp.symbolic:
            f, th = bfnn_active.network_call(lay, ctx.x, ctx.z, self.network_input(ctx), ctx.p["eta"])
            return None, th, None, f
        z, n, m = ctx.z, lay.n, lay.m
        k = int(z[lay.N * (n + m + 1)])
        diff = z[0:k * n].reshape(k, n) - self.network_input(ctx)
        d2 = _add.reduce(diff * diff, axis=1)
        eta = ctx.p["eta"]
        s = _exp((_minimum.reduce(d2) - d2) / (eta * eta))
        th = s / _add.reduce(s)
        a = lay.N * (n + 1)
        w = (ctx.x[0:k * m] + z[a:a + k * m]).reshape(k, m)
        return k, th, w, th @ w

    def _network(self, ctx: LocalContext) -> tuple[Any, Any, Any, Any]:
        # a direct call outside an engine evaluation has no cache: compute, never store
        return ctx.cache.get("network") or self.network(ctx)

    # ------------------------------------------------------------------ outputs
    def calc_estimate(self, ctx: LocalContext) -> Any:
        f = self._network(ctx)[3]
        if not ctx.xp.symbolic:
            return f.reshape(self.output_shape)
        return self._shape_output(ctx.xp, f)

    def calc_vartheta(self, ctx: LocalContext) -> Any:
        k, th = self._network(ctx)[0:2]
        if ctx.xp.symbolic:
            return th
        out = np.zeros(self.layout.N)
        out[:k] = th
        return out

    def calc_nodes(self, ctx: LocalContext) -> Any:
        return self.layout.count(ctx.z)

    def calc_saturated(self, ctx: LocalContext) -> Any:
        return self.layout.saturated(ctx.z)

    def calc_weights(self, ctx: LocalContext) -> Any:
        return to_vector(ctx.xp, self.layout.weights(ctx.xp, ctx.x, ctx.z))

    # ------------------------------------------------------------------ dynamics
    def live_state_length(self, xp: Any, z: Any) -> Any:
        """Leading entries of the state (the integrated weights) whose rate may be nonzero: ``count * m``.

        The weights of slots not grown yet have zero rate (zero regressor, zero weights): the
        compiled step combines its stages over the active slots only and copies the rest.

        Parameters
        ----------
        xp : namespace
            The backend (:data:`blocks.backend.CASADI` when the compiled step is built).
        z : array_like
            The block's discrete state, ``(z_size,)``.

        Returns
        -------
        scalar
            The number of live entries, ``count * m``.
        """
        return self.layout.count(z) * self.layout.m

    def adaptation_signal(self, ctx: LocalContext) -> Any:
        """``vec(z2 a^T)`` (row-major) for a matrix estimate, ``z2`` for a vector one."""
        if self.multiplier is None:
            return ctx.u["z2"]
        if not ctx.xp.symbolic:
            z2, a = ctx.u["z2"], ctx.u[self.multiplier]
            if self.output_shape == (2, 2):  # on floats: cheaper than an outer product of two 2-vectors
                z0, z1 = z2.tolist()
                a0, a1 = a.tolist()
                return np.array((z0 * a0, z0 * a1, z1 * a0, z1 * a1))
            return (z2[:, None] * a).ravel()
        return to_vector(ctx.xp, ctx.xp.outer(ctx.u["z2"], ctx.u[self.multiplier]))

    def derivatives(self, ctx: LocalContext) -> Any:
        """Adaptive law (26): ``d/dt W_j = -Gamma (vartheta_j vec(z2 a^T) + delta W_j)`` on active slots."""
        xp, lay, p = ctx.xp, self.layout, ctx.p
        k, th, w, _ = self._network(ctx)
        if not xp.symbolic:  # same law on the k active slots only (inactive slots have zero rate)
            rate = th[:, None] * self.adaptation_signal(ctx)
            rate += p["delta"] * w
            rate *= -p["Gamma"]
            out = np.zeros(lay.N * lay.m)
            out[0:k * lay.m] = rate.ravel()
            return out
        return bfnn_active.rate_call(lay, th, ctx.x, ctx.z, self.adaptation_signal(ctx), p["delta"], p["Gamma"])

    def grow_nodes(self, ctx: LocalContext) -> Any:
        """Periodic growth update (11), (12) as documented in :mod:`bfnn_blocks.bfnn`."""
        xp, lay = ctx.xp, self.layout
        xi = self.network_input(ctx)
        if not xp.symbolic:
            d2 = bfnn.active_nearest_sq_distance(lay, ctx.z, xi)
            if not d2 > ctx.p["Theta"] ** 2:
                return ctx.z
            if lay.count(ctx.z) >= lay.N and self.capacity_policy == "error":
                raise NodeCapacityError(
                    f"BFNN '{self.name}' needs a new node at t = {float(ctx.t):.6g} s (input {np.round(xi, 4)}, "
                    f"nearest centre {np.sqrt(d2):.4g} > Theta = {float(ctx.p['Theta']):.4g}) but all "
                    f"N_max = {lay.N} slots are used; raise N_max or Theta, or use capacity_policy='saturate'",
                    block=self.name, parameter="N_max")
            z_new, _, _ = bfnn.grow(xp, lay, ctx.x, ctx.z, xi, ctx.p["eta"], ctx.p["Theta"])
            return z_new
        return bfnn_active.grow_call(lay, ctx.x, ctx.z, xi, ctx.p["eta"], ctx.p["Theta"])


class InertiaEstimator(BFNNEstimator):
    """Estimator of D_x(q) (22) with input ``q``; adapted with ``alpha1dot`` (26).

    Defaults from Section IV: ``Theta = 0.3``, ``delta = 1.5``.

    Parameters
    ----------
    Theta : float
        Growth threshold (11) on the distance from the input ``q`` (2,) [rad] to the nearest centre
        (parameter, > 0; default 0.3). Also the default membership width ``eta``.
    delta : float
        Sigma-modification gain of (26) [1/s] (parameter, >= 0; default 1.5).
    **kwargs
        The other keywords of :class:`BFNNEstimator` (``Gamma``, ``eta``, ``N_max``, ``period``,
        ``capacity_policy``, ``c0``, ``w0``, ``name``); ``inputs``, ``output_shape`` and
        ``multiplier`` are fixed by this class.

    Ports
    -----
    inputs: ``q`` (2,) [rad], ``z2`` (2,) [m/s], ``alpha1dot`` (2,) [m/s^2].
    outputs: ``estimate`` (2, 2) [kg] and those of :class:`BFNNEstimator`.
    """

    def __init__(self, *, Theta: float = 0.3, delta: float = 1.5, **kwargs: Any) -> None:
        super().__init__(inputs=[("q", 2)], output_shape=(2, 2), multiplier="alpha1dot", Theta=Theta,
                         delta=delta, **kwargs)


class CoriolisEstimator(BFNNEstimator):
    """Estimator of C_x(q, qdot) (22) with inputs ``q``, ``qdot``; adapted with ``alpha1`` (26).

    Defaults from Section IV: ``Theta = 0.5``, ``delta = 1.5``.

    Parameters
    ----------
    Theta : float
        Growth threshold (11) on the distance from the input ``xi = (q, qdot)`` (4,) [rad, rad/s] to the nearest centre
        (parameter, > 0; default 0.5). Also the default membership width ``eta``.
    delta : float
        Sigma-modification gain of (26) [1/s] (parameter, >= 0; default 1.5).
    **kwargs
        The other keywords of :class:`BFNNEstimator` (``Gamma``, ``eta``, ``N_max``, ``period``,
        ``capacity_policy``, ``c0``, ``w0``, ``name``); ``inputs``, ``output_shape`` and
        ``multiplier`` are fixed by this class.

    Ports
    -----
    inputs: ``q`` (2,) [rad], ``qdot`` (2,) [rad/s], ``z2`` (2,) [m/s], ``alpha1`` (2,) [m/s].
    outputs: ``estimate`` (2, 2) [kg/s] and those of :class:`BFNNEstimator`.
    """

    def __init__(self, *, Theta: float = 0.5, delta: float = 1.5, **kwargs: Any) -> None:
        super().__init__(inputs=[("q", 2), ("qdot", 2)], output_shape=(2, 2), multiplier="alpha1",
                         Theta=Theta, delta=delta, **kwargs)


class GravityEstimator(BFNNEstimator):
    """Estimator of G_x(q) (22) with input ``q`` (26).

    Defaults from Section IV: ``Theta = 0.2``, ``delta = 2.0``.

    Parameters
    ----------
    Theta : float
        Growth threshold (11) on the distance from the input ``q`` (2,) [rad] to the nearest centre
        (parameter, > 0; default 0.2). Also the default membership width ``eta``.
    delta : float
        Sigma-modification gain of (26) [1/s] (parameter, >= 0; default 2.0).
    **kwargs
        The other keywords of :class:`BFNNEstimator` (``Gamma``, ``eta``, ``N_max``, ``period``,
        ``capacity_policy``, ``c0``, ``w0``, ``name``); ``inputs``, ``output_shape`` and
        ``multiplier`` are fixed by this class.

    Ports
    -----
    inputs: ``q`` (2,) [rad], ``z2`` (2,) [m/s].
    outputs: ``estimate`` (2,) [N] and those of :class:`BFNNEstimator`.
    """

    def __init__(self, *, Theta: float = 0.2, delta: float = 2.0, **kwargs: Any) -> None:
        super().__init__(inputs=[("q", 2)], output_shape=(2,), multiplier=None, Theta=Theta, delta=delta,
                         **kwargs)
