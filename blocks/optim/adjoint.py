"""The gradient of a cost of the rollout's samples by a discrete adjoint over the fused step.

Reverse mode through ``mapaccum`` hands every step its own copy of the per-run constants' adjoint
(a matrix of one column per step, summed afterwards) and differentiates the chained function as a
whole; here the adjoint is written out instead. The forward pass keeps each step's state; the
backward pass runs the step's vector-Jacobian product from the last column to the first, carrying
the state's adjoint and summing the constants' adjoint in an accumulator, then maps that through
the per-run constants to the parameters. The arithmetic is CasADi's exact derivative of each
step, so the gradient equals reverse mode through the chain (to rounding), at a few times the cost
of one run whatever the number of parameters.
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["carried_step", "adjoint_step", "cost_gradient"]


def carried_step(step: Any) -> Any:
    """``step(x, z, t, h, flags, e) -> (xn, zn, sel)`` as ``(x, z, e, t, h, flags) -> (xn, zn, e, sel)``.

    The per-run constants ``e`` ride along as an accumulator returned unchanged, so a chain of
    steps needs no copy of them per step.
    """
    import casadi as ca
    ins = [ca.SX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(step.n_in())]
    x, z, t, h, fl, e = ins
    xn, zn, sel = step(*ins)
    return ca.Function("carried_step", [x, z, e, t, h, fl], [xn, zn, e, sel])


def adjoint_step(step: Any) -> Any:
    """``(xb, zb, eb, e, x, z, t, h, flags, selb) -> (xb', zb', eb + e-adjoint, e)``: one step backwards.

    ``xb, zb`` are the adjoints of the step's next state, ``selb`` of its samples; the result is the
    adjoint of its state and the summed adjoint of the per-run constants.
    """
    import casadi as ca
    ins = [ca.SX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(step.n_in())]
    x, z, t, h, fl, e = ins
    xn, zn, sel = step(*ins)
    xb, zb, sb = ca.SX.sym("xb", xn.sparsity()), ca.SX.sym("zb", zn.sparsity()), ca.SX.sym("selb", sel.sparsity())
    eb = ca.SX.sym("eb", e.sparsity())
    outs = ca.vertcat(ca.vec(xn), ca.vec(zn), ca.vec(sel))
    seeds = ca.vertcat(ca.vec(xb), ca.vec(zb), ca.vec(sb))
    wrt = ca.vertcat(ca.vec(x), ca.vec(z), ca.vec(e))
    back = ca.jtimes(outs, wrt, seeds, True) if wrt.numel() else ca.SX(0, 1)
    nx, nz = x.numel(), z.numel()
    return ca.Function("adjoint_step", [xb, zb, eb, e, x, z, t, h, fl, sb],
                       ca.cse([back[:nx], back[nx:nx + nz], eb + back[nx + nz:], e]))


def cost_gradient(step: Any, constants: Any, times: Any, hs: Any, flags: Any, theta: Any, xs0: Any, z0: Any,
                  pf: Any, u: Any, x0_free: Any, x0_index: list[int],
                  cost: Callable[[Any], Any]) -> tuple[Any, Any, Any, Any]:
    """The cost of the samples and its gradients w.r.t. ``theta`` and ``x0_free`` (MX expressions).

    Parameters
    ----------
    step, constants : casadi.Function
        The fused step and its per-run constants (:func:`blocks.compiled.kernel.flat_step`).
    times, hs, flags : ndarray
        The grid (:func:`blocks.compiled.kernel_runs.grid`).
    theta, xs0, z0, pf, u, x0_free : casadi.MX
        The free parameters, the initial state (with ``x0_free`` in place), the discrete state, the
        parameter vector (with ``theta`` in place), the inputs and the free initial states.
    x0_index : list of int
        Where ``x0_free`` sits in the state.
    cost : callable
        ``cost(samples) -> scalar``, samples (len(times), n_rows) as CasADi MX.

    Returns
    -------
    (J, dJ/dtheta, dJ/dx0_free, samples)
    """
    import casadi as ca
    n = len(times)
    e = constants(u, pf)
    fwd = carried_step(step).mapaccum("forward_steps", n, [0, 1, 2], [0, 1, 2])
    T, H = ca.DM(times).T, ca.DM(hs).T
    Fl = ca.DM(flags) if flags.size else ca.DM(0, n)
    X, Z, _, S = fwd(xs0, z0, e, T, H, Fl)
    # the state at the start of each column: x0, then the state after each step but the last
    Xin = ca.horzcat(xs0, X[:, :n - 1]) if n > 1 else xs0
    Zin = ca.horzcat(z0, Z[:, :n - 1]) if n > 1 else z0
    samples = S.T
    Ssym = ca.MX.sym("samples", samples.sparsity())
    Jsym = cost(Ssym)
    cost_fn = ca.Function("cost", [Ssym], [Jsym, ca.gradient(Jsym, Ssym)])
    J, Sb = cost_fn(samples)
    back = adjoint_step(step).mapaccum("backward_steps", n, [0, 1, 2, 3], [0, 1, 2, 3])
    rev = list(range(n - 1, -1, -1))
    xb0 = ca.DM.zeros(step.size1_out(0), 1)
    zb0 = ca.DM.zeros(step.size1_out(1), 1)
    eb0 = ca.DM.zeros(e.numel(), 1)
    xb, _, eb, _ = back(xb0, zb0, eb0, e, Xin[:, rev], Zin[:, rev], T[:, rev], H[:, rev], Fl[:, rev] if flags.size
                        else Fl, Sb.T[:, rev])
    # an accumulator's output is its value after every step: the last column is the sum
    eb, xb = eb[:, n - 1], xb[:, n - 1]
    g_theta = ca.jtimes(e, theta, eb, True) if theta.numel() else ca.MX(0, 1)
    g_x0 = xb[x0_index] if x0_index else ca.MX(0, 1)
    return J, g_theta, g_x0, samples
