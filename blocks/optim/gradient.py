"""The gradient of a cost of a fused run's samples: the fused run itself, then a compiled adjoint sweep.

The forward pass is ``simulate(..., fused=True)``'s compiled loop (:func:`blocks.compiled.kernel_runs.run_context`
with the states kept); the backward pass is a C loop over the columns from the last to the first,
calling the vector-Jacobian product of the same fused step (:func:`blocks.optim.adjoint.adjoint_step`,
CasADi's exact derivative of it, generated as C): it carries the state's adjoint and sums the per-run
constants' adjoint, which the constants' own vector-Jacobian product maps to the parameters. Its
cost is about that of the run, whatever the number of parameters; the samples are the fused run's.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ..compiled.abi import Arg, Entry

__all__ = ["ADJOINT", "FusedGradient", "fused_gradient"]

ADJOINT = Entry("bfnn_adjoint", tuple(Arg(n, "count") for n in ("n_cols", "nx", "nz", "ne", "nup", "nrow")) + (
    Arg("times", "in"), Arg("hs", "in"), Arg("flags", "in"), Arg("e", "in"), Arg("X", "in"), Arg("Z", "in"),
    Arg("Sb", "in"), Arg("xb", "out"), Arg("zb", "out"), Arg("eb", "out")), {1: "out of memory for the work buffers"})
"""The backward sweep: ``X``, ``Z`` the state entering each column (column-major by column), ``Sb`` the
cost's derivative by each column's samples; out: the adjoints of the initial state, the initial discrete
state and the per-run constants."""

_DRIVER = "\n#include <stdlib.h>\n#include <string.h>\n\n" + ADJOINT.prototype() + r""" {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  adjoint_step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 10 ? sz_arg : 10));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 4 ? sz_res : 4));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 1 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 1 ? sz_w : 1));
  double* buf = calloc(2 * (nx + nz + ne) + 3, sizeof(double));
  if (!arg || !res || !iw || !w || !buf) { free(arg); free(res); free(iw); free(w); free(buf); return 1; }
  double *a = buf, *b = a + nx + nz + ne + 1, *tmp;
  for (long long k = n_cols - 1; k >= 0; --k) {
    arg[0] = a; arg[1] = a + nx; arg[2] = a + nx + nz; arg[3] = e;
    arg[4] = X + k * nx; arg[5] = Z + k * nz; arg[6] = times + k; arg[7] = hs + k; arg[8] = flags + k * nup;
    arg[9] = Sb + k * nrow;
    res[0] = b; res[1] = b + nx; res[2] = b + nx + nz; res[3] = 0;
    adjoint_step(arg, res, iw, w, 0);
    tmp = a; a = b; b = tmp;
  }
  memcpy(xb, a, sizeof(double) * nx);
  memcpy(zb, a + nx, sizeof(double) * nz);
  memcpy(eb, a + nx + nz, sizeof(double) * ne);
  free(arg); free(res); free(iw); free(w); free(buf);
  return 0;
}
"""


class FusedGradient:
    """``J`` and ``dJ/dtheta`` of a cost of the fused run's samples (see :func:`fused_gradient`).

    Parameters
    ----------
    diagram : Diagram
        The diagram.
    params : list of str
        The free parameters (as :func:`blocks.differentiable`).
    t_final : float
        End of the run [s].
    record : list of str, optional
        The signals the cost reads.
    dt : float, optional
        Step [s].
    solver : str
        A fixed-step scheme.
    context : Context, optional
        Values of everything else.
    """

    def __init__(self, diagram: Any, params: Sequence[str], t_final: float, record: Sequence[str] | None = None,
                 dt: float | None = None, solver: str = "rk4", context: Any = None) -> None:
        import casadi as ca

        from . import adjoint
        from .rollout import free_indices
        from ..compiled import abi
        from ..compiled.compile import compile_source, generate_c, optimisation_flags
        from ..compiled.kernel import batch_kernel, flat_step
        from ..context import Context
        from ..solver_config import SolverConfig
        from ..symbolic.fusion import fuse
        self.cfg = SolverConfig(solver=solver, dt=dt, fused=True)
        self.diagram, self.t_final = diagram, float(t_final)
        self.ctx = context.copy() if context is not None else Context.default(diagram)
        self.kernel = batch_kernel(diagram, self.cfg.solver, record, simd=False)
        fs = fuse(diagram, self.ctx)
        self.names, self.index = free_indices(fs, list(params))
        rows: list[int] = []
        for name, (leaf, port) in self.kernel_signals().items():
            sl = fs.signal_slices[f"{leaf}.{port}"]
            rows += list(range(sl.start, sl.stop))
        n_sig = sum(e.numel() for e in fs.signals.values())
        rows += [n_sig + g for g in range(len(fs.guards))]
        step, self.constants = flat_step(fs, self.cfg.solver, rows)
        adj = adjoint.adjoint_step(step)
        src = generate_c(adj) + _DRIVER
        lib, self.compile_s, _ = compile_source(src, optimisation_flags(adj.n_instructions()), stem="adjoint",
                                                what=f"the adjoint step of diagram '{diagram.name}'")
        self.fn = abi.load(lib, ADJOINT)
        p, u, eb = ca.SX.sym("p", fs.p.numel()), ca.SX.sym("u", fs.u.numel()), ca.SX.sym("eb", step.size1_in(5))
        e = self.constants(u, p)
        self.back_p = ca.Function("constants_vjp", [u, p, eb], [ca.jtimes(e, p, eb, True)])
        self.nx, self.nz, self.ne = fs.x.numel(), fs.z.numel(), step.size1_in(5)

    def kernel_signals(self) -> dict[str, tuple[str, str]]:
        """The recorded signals, as ``(leaf, port)`` by name (the kernel's order)."""
        from ..sim.recorder import resolve_signals
        return resolve_signals(self.diagram, list(self.kernel.signals))

    def __call__(self, theta: Any, cost: Callable[[dict[str, np.ndarray], np.ndarray], tuple[float, dict]]
                 ) -> tuple[float, np.ndarray, Any]:
        """``(J, dJ/dtheta, result)`` at ``theta``.

        Parameters
        ----------
        theta : array_like
            The free entries.
        cost : callable
            ``cost(signals, t) -> (J, dJ/dsignals)``: signals as ``simulate`` returns them, the
            derivative a dict of arrays of the same shapes.
        """
        from ..compiled import abi
        from ..compiled.kernel_runs import grid, run_context
        from ..symbolic.fusion import flat_inputs, flat_params
        ctx = self.ctx.copy()
        p = flat_params(self.diagram, ctx)
        p[self.index] = np.asarray(theta, dtype=float).ravel()
        ctx.params = _unflatten(self.diagram, ctx, p)
        res = run_context(self.kernel, self.diagram, ctx, self.t_final, self.cfg, record_states=True)
        if isinstance(res, BaseException):
            raise res
        J, dS = cost(res.signals, res.t)
        n = len(res.t)
        Sb = np.zeros((n, self.kernel.n_rows))
        for name, (sl, shape) in self.kernel.signals.items():
            if name in dS:
                Sb[:, sl] = np.asarray(dS[name], dtype=float).reshape(n, -1)
        times, hs, flags = grid(self.kernel.loop, self.t_final, self.cfg.dt, float(self.ctx.t))
        X = np.ascontiguousarray(res.x)
        Zin = np.vstack([np.asarray(self.ctx.z, float).reshape(1, -1), res.z[:-1]]) if self.nz else np.zeros((n, 0))
        u = flat_inputs(self.diagram, ctx)
        e = np.array(self.constants(u, p), dtype=float).ravel()
        xb, zb, eb = np.zeros(self.nx), np.zeros(self.nz), np.zeros(self.ne)
        fl = np.ascontiguousarray(flags.T) if len(self.kernel.loop.updates) else np.zeros((n, 1))
        abi.call(self.fn, ADJOINT, n_cols=n, nx=self.nx, nz=self.nz, ne=self.ne, nup=len(self.kernel.loop.updates),
                 nrow=self.kernel.n_rows, times=times, hs=hs, flags=fl, e=e, X=X,
                 Z=np.ascontiguousarray(Zin), Sb=Sb, xb=xb, zb=zb, eb=eb)
        g = np.array(self.back_p(u, p, eb), dtype=float).ravel()[self.index]
        return float(J), g, res


def _unflatten(diagram: Any, ctx: Any, p: np.ndarray) -> dict:
    from ..context import layout_of
    out = {b: dict(v) for b, v in ctx.params.items()}
    k = 0
    for b, specs in layout_of(diagram).param_specs.items():
        for name, spec in specs.items():
            n = int(np.prod(spec.shape)) if spec.shape else 1
            out[b][name] = p[k:k + n].reshape(spec.shape)
            k += n
    return out


def fused_gradient(diagram: Any, params: Sequence[str], *, t_final: float, record: Sequence[str] | None = None,
                   dt: float | None = None, solver: str = "rk4", context: Any = None) -> FusedGradient:
    """A compiled gradient of any cost of the fused run's samples, at about the cost of two runs.

    Parameters
    ----------
    diagram : Diagram
        A diagram whose blocks are all symbolic and whose step has no call nodes.
    params : list of str
        The free parameters (``"block.name"`` or ``"block.name[i,j]"``).
    t_final : float
        End of the run [s].
    record : list of str, optional
        The signals the cost reads.
    dt : float, optional
        Step [s].
    solver : str
        A fixed-step scheme.
    context : Context, optional
        Values of everything else.

    Returns
    -------
    FusedGradient
        ``grad(theta, cost) -> (J, dJ/dtheta, result)``.
    """
    return FusedGradient(diagram, params, t_final, record, dt, solver, context)
