r"""Random closed-loop states of a :func:`paper_diagram` at which the pointwise claims are evaluated.

A point is ``(t, x, z, W*)``: time, the full continuous state (arm, impedance
reference, network weights), the discrete state (network centres, masks,
offsets, counts) and the ideal weights. States are drawn around given joint
angles (normally the joint angles visited by a simulated trajectory), with
``|z1_i| < mu_i`` (inside the barrier); the weights of inactive slots are zero,
as in every reachable state. Three families matter for the bound (28):

* ``"generic"``: everything random;
* ``"z2_zero"``: ``qdot = J^-1 alpha1``, so ``z2 = 0``: ``V1`` reduces to the BLF (+ weights) and
  ``dV1/dt = -sum k1i V_i (+ sigma)``, which shows the BLF rate is ``k1i`` (not ``2 k1i``);
* ``"weights_only"``: ``x = x_r`` and ``z2 = 0``: only the weight errors are left, with the
  weights ``W = f W*``, ``f`` uniform in [-1, 4] and ``f = 0`` (the untrained network, where the
  Young inequality of (28) is tight) at the first tenth of the points; it shows that the weight
  part decays at ``delta_j Gamma_j`` at best (a rate absent from the paper's gamma).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from blocks.backend import NUMPY
from blocks.context import layout_of
from blocks.symbolic.lyapunov import evaluate_at

from .. import arm_model
from ..arm_model import TABLE_I

__all__ = ["sample_states", "FAMILIES"]

FAMILIES = ("generic", "z2_zero", "weights_only")


def _link(params: dict[str, Any]) -> dict[str, float]:
    return {k: float(np.ravel(params[f"arm.{k}"])[0]) for k in TABLE_I}


def sample_states(model: Any, q_around: np.ndarray, n: int, *, family: str = "generic", seed: int = 0,
                  w_star: dict[str, np.ndarray] | None = None, weight_scale: float = 3.0,
                  nodes: int = 6) -> dict[str, np.ndarray]:
    """Draw ``n`` closed-loop states.

    Parameters
    ----------
    model : LyapunovModel
        From :func:`bfnn_blocks.stability.lyapunov.build_lyapunov`.
    q_around : ndarray, shape (k, 2)
        Joint angles [rad] to perturb (by up to 0.05 rad); e.g. a trajectory's.
    n : int
    family : {"generic", "z2_zero", "weights_only"}
    seed : int
    w_star : dict of str to ndarray, optional
        Ideal weights per network (flattened ``(N, m)``), the same at every point. Default: at each
        point, every active node's ideal weight is the true D_x, C_x, G_x at that point plus 0.1 %
        noise, so ``W*^T vartheta`` reproduces the model there up to a small E_x (a W* far from the
        model would only violate the proof's assumption ``K_r > |E_x|``).
    weight_scale : float
        Scale of the random weights.
    nodes : int
        Active nodes per network.

    Returns
    -------
    dict
        ``t`` (n, 1), ``x`` (n, nx), ``z`` (n, nz), ``u`` (nu,), ``p`` (np,) and ``Wstar_D`` ... (n, N*m).
    """
    if family not in FAMILIES:
        from blocks.errors import ParameterError
        raise ParameterError(f"family must be one of {FAMILIES}, got {family!r}", parameter="family")
    if family == "weights_only" and model.mode != "bfnn":
        from blocks.errors import ParameterError
        raise ParameterError("family 'weights_only' needs a BFNN-mode diagram (model='bfnn')", parameter="family")
    fs, d = model.fs, model.diagram
    rng = np.random.default_rng(seed)
    lay = layout_of(d)
    p = fs.p0.copy()
    params = {path: p[sl] for path, sl in fs.param_slices.items()}
    link = _link(params)
    mu = np.asarray(params["blf.mu"], dtype=float)
    x = np.tile(fs.x0, (n, 1))
    z = np.tile(fs.z0, (n, 1)) if fs.z.numel() else np.zeros((n, 0))
    q = q_around[rng.integers(0, len(q_around), n)] + rng.uniform(-0.05, 0.05, (n, 2))
    qd = rng.uniform(-2.0, 2.0, (n, 2))
    X = np.array([arm_model.forward_kinematics(NUMPY, qi, link) for qi in q])
    frac = 0.0 if family == "weights_only" else 0.9
    x_r = X - rng.uniform(-frac, frac, (n, 2)) * mu
    xdot_r = rng.uniform(-1.0, 1.0, (n, 2))
    sa, si = lay.x_slots["arm"], lay.x_slots["imp"]
    x[:, si.start:si.stop] = np.hstack([x_r, xdot_r])
    x[:, sa.start:sa.stop] = np.hstack([q, qd])
    t = rng.uniform(0.0, 10.0, (n, 1))
    out = {"t": t, "u": fs.u0, "p": p}
    wst = {}
    for k, (N, m) in model.network_sizes().items():
        est = d.flat.leaves[f"est_{k}"]
        L = est.layout
        sx, sz = lay.x_slots[f"est_{k}"], lay.z_slots[f"est_{k}"]
        xi = q if est.layout.n == 2 else np.hstack([q, qd])
        zz = np.zeros((n, L.z_size))
        cen = np.repeat(xi[:, None, :], L.N, axis=1) + rng.uniform(-0.5, 0.5, (n, L.N, L.n))
        zz[:, 0:L.N * L.n] = cen.reshape(n, -1)
        mask = np.zeros((n, L.N))
        mask[:, :nodes] = 1.0
        zz[:, L.N * L.n:L.N * (L.n + 1)] = mask
        off = rng.uniform(-1, 1, (n, L.N, L.m)) * mask[:, :, None] * weight_scale
        zz[:, L.N * (L.n + 1):L.N * (L.n + 1 + L.m)] = off.reshape(n, -1)
        zz[:, L.N * (L.n + L.m + 1)] = nodes
        z[:, sz.start:sz.stop] = zz
        W = rng.uniform(-1, 1, (n, L.N, L.m)) * mask[:, :, None] * weight_scale
        x[:, sx.start:sx.stop] = W.reshape(n, -1)
        if w_star is not None:
            wst[k] = np.tile(np.asarray(w_star[k], dtype=float).ravel(), (n, 1))

    def ideal_near_truth(k: str) -> np.ndarray:
        L = d.flat.leaves[f"est_{k}"].layout
        tr = evaluate_at(model.fs.args, [t, x, z, fs.u0, p], {"v": model.exprs[f"true_{k}"]})["v"]
        tr = tr.reshape(n, 1, L.m) * (1.0 + 1e-3 * rng.uniform(-1, 1, (n, L.N, L.m)))
        mask = z[:, lay.z_slots[f"est_{k}"].start + L.N * L.n:][:, :L.N]
        return (tr * mask[:, :, None]).reshape(n, -1)

    if family in ("z2_zero", "weights_only"):
        # qdot = J^-1 alpha1 (alpha1 does not depend on qdot: z2 = J qdot - alpha1 = 0)
        a1 = evaluate_at(model.fs.args, [t, x, z, fs.u0, p], {"a": model.exprs["alpha1"]})["a"]
        for i in range(n):
            qd[i] = np.linalg.solve(arm_model.jacobian(NUMPY, q[i], link), a1[i])
        x[:, sa.start:sa.stop] = np.hstack([q, qd])
    if w_star is None:
        for k in model.network_sizes():
            wst[k] = ideal_near_truth(k)
    if family == "weights_only":
        # W = f W*: f = 0 (the untrained network) makes the Young step of (28) tight; f > 1 and f < 0 overshoot
        factor = rng.uniform(-1.0, 4.0, (n, 1))
        factor[0:max(1, n // 10)] = 0.0
        for k in wst:
            sx = lay.x_slots[f"est_{k}"]
            sz = lay.z_slots[f"est_{k}"]
            L = d.flat.leaves[f"est_{k}"].layout
            a = L.N * (L.n + 1)
            offs = z[:, sz.start + a:sz.start + a + L.N * L.m]
            x[:, sx.start:sx.stop] = wst[k] * factor - offs
    out.update(x=x, z=z)
    for k in wst:
        out[f"Wstar_{k}"] = wst[k]
    return out
