"""The step of a loop whose right-hand side has call nodes, as C around CasADi's generated functions.

For such a loop (the paper's: its networks are switches on their node counts) the kernel's step is
not one CasADi function: :func:`blocks.symbolic.step.structured_parts` gives the right-hand side and
the discrete work apart, CasADi generates each once, and :func:`step_source` writes the step around
them in C, with the ``bstep`` / ``bstep_work`` entry points the drivers of :mod:`.batch_driver`
call. Its structure, in order (the statements of one instant; a block-level change of the step
belongs here, the arithmetic of the scheme in :mod:`blocks.schemes`):

1. the discrete work due at the step's start: with discrete rates one generated function of the
   flags; else each due update on its block's slot of the new discrete state (the others copied);
2. the first stage: the right-hand side at ``(t, x)`` after the updates, which also writes the
   selected signals and guards (``res[2]``);
3. the remaining stages and the new state, as :func:`blocks.schemes.c_step_lines` writes them from
   the scheme's tableau: one loop over the state per stage point, one right-hand-side call per
   stage, one loop for the new state.

A CasADi MX function doing the same (the earlier form of this step) combined the stages in a dozen
loops per step, each writing a temporary, and copied the discrete state three times.

The arithmetic is the flat step's (:func:`blocks.symbolic.step.step_function`), operation for
operation (for RK4 ``x + (h/2) k1``, ``t + h/2``, ``x + (h/6) (((k1 + 2 k2) + 2 k3) + k4)``), so
the results equal the flat step's bit for bit (contraction to fused multiply-adds is off:
``-ffp-contract=off`` is among the kernel's flags).
"""

from __future__ import annotations

from ..schemes import c_step_lines, scheme
from ..symbolic.step import StructuredParts

__all__ = ["step_source", "functions_of"]


def _live_segments(live: tuple, nx: int) -> list[str]:
    """C of the state's segments the stages combine (``seg_a[g] <= i < seg_b[g]``, ``n_seg`` of them).

    A slot declaring its live length (:attr:`StructuredParts.live`, read from the discrete state after
    the updates) is combined over that many leading entries; its other entries have zero derivative,
    so their stage points and new values are the start's values, copied (``x + h * 0`` is ``x``). A
    length that is not a number in ``0..size`` combines the whole slot.
    """
    if not live:
        return []
    lines = [f"  long long seg_a[{2 * len(live) + 1}], seg_b[{2 * len(live) + 1}], n_seg = 0, n_live, g;",
             "  casadi_real len_live;"]
    cur = 0
    for fn, start, stop in live:
        if start > cur:
            lines.append(f"  seg_a[n_seg] = {cur}; seg_b[n_seg] = {start}; ++n_seg;")
        lines += [f"  a[0] = zn; r[0] = &len_live;",
                  f"  if ({fn.name()}(a, r, iw, w, 0)) return 1;",
                  f"  n_live = (len_live >= 0. && len_live <= {stop - start}.) ? (long long)ceil(len_live) : {stop - start};",
                  f"  if (n_live > 0) {{ seg_a[n_seg] = {start}; seg_b[n_seg] = {start} + n_live; ++n_seg; }}",
                  f"  for (i = {start} + n_live; i < {stop}; ++i) {{ xs[i] = x[i]; xn[i] = x[i]; }}"]
        cur = stop
    if cur < nx:
        lines.append(f"  seg_a[n_seg] = {cur}; seg_b[n_seg] = {nx}; ++n_seg;")
    return lines


def functions_of(parts: StructuredParts) -> list:
    """The CasADi functions the step calls, in the order their C is generated."""
    return ([parts.rhs] + ([parts.disc] if parts.disc is not None else [f for f, _, _ in parts.updates])
            + [f for f, _, _ in parts.live])


def step_source(parts: StructuredParts, method: str, nx: int, nz: int) -> str:
    """C of ``bstep(arg, res, iw, w, mem)`` and ``bstep_work``, to follow the C of :func:`functions_of`.

    ``bstep`` has the argument layout of the flat step: ``arg = (x, z, t, h, flags, e)``,
    ``res = (x_next, z_after, sel)``; it calls the generated functions with ``arg + 6`` and
    ``res + 3`` as their argument arrays and the start of ``w`` as their work vector, and keeps
    its stage buffers after that.

    Parameters
    ----------
    parts : StructuredParts
        The functions, named as their C symbols.
    method : str
        A fixed-step scheme of :mod:`blocks.schemes` (``"rk4"``, ``"euler"``, ...).
    nx, nz : int
        Sizes of the continuous and discrete state.
    """
    fns = functions_of(parts)
    sz_arg, sz_res = max(f.sz_arg() for f in fns), max(f.sz_res() for f in fns)
    sz_iw, sz_w = max(f.sz_iw() for f in fns), max(f.sz_w() for f in fns)
    rhs = parts.rhs.name()
    s = scheme(method)
    n_k = s.stages
    lines = [
        "",
        "/* the step around the generated functions: blocks/compiled/stages.py */",
        "CASADI_SYMBOL_EXPORT int bstep_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,"
        " casadi_int* sz_w) {",
        f"  *sz_arg = 6 + {sz_arg}; *sz_res = 3 + {sz_res}; *sz_iw = {sz_iw}; *sz_w = {sz_w} + {n_k + 1} * {nx};",
        "  return 0;",
        "}",
        "",
        "CASADI_SYMBOL_EXPORT int bstep(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,"
        " int mem) {",
        "  const casadi_real *x = arg[0], *z = arg[1], *fl = arg[4], *e = arg[5];",
        "  casadi_real t = arg[2][0], h = arg[3][0];",
        "  casadi_real *xn = res[0], *zn = res[1];",
        "  const casadi_real** a = arg + 6;",
        "  casadi_real** r = res + 3;",
        f"  casadi_real *k[{n_k}], *xs = w + {sz_w} + {n_k} * {nx};",
        "  casadi_int i;",
        f"  for (i = 0; i < {n_k}; ++i) k[i] = w + {sz_w} + i * {nx};",
        "  (void)fl; (void)mem;",
    ]
    if parts.disc is not None:
        lines += ["  a[0] = &t; a[1] = x; a[2] = z; a[3] = fl; a[4] = e; r[0] = zn;",
                  f"  if ({parts.disc.name()}(a, r, iw, w, 0)) return 1;"]
    else:
        lines += [f"  for (i = 0; i < {nz}; ++i) zn[i] = z[i];"]
        for k, (fn, start, _) in enumerate(parts.updates):
            # every update reads the state before the instant's updates; a later one of a block wins
            lines += [f"  if (fl[{k}] > 0.5) {{",
                      f"    a[0] = &t; a[1] = x; a[2] = z; a[3] = e; r[0] = zn + {start};",
                      f"    if ({fn.name()}(a, r, iw, w, 0)) return 1;",
                      "  }"]

    def stage(j: int, t: str, point: str, out: str) -> list[str]:
        # the first stage also gives the selected signals (res[2]), at the step's start after the updates
        sel = "res[2]" if j == 0 else "0"
        return [f"a[0] = &{t}; a[1] = {point}; a[2] = zn; a[3] = e; r[0] = {out}; r[1] = {sel};",
                f"if ({rhs}(a, r, iw, w, 0)) return 1;"]

    lines += ["  " + ln for ln in stage(0, "t", "x", "k[0]")]
    lines += _live_segments(parts.live, nx)
    lines += c_step_lines(s, n=str(nx), x="x", xn="xn", xs="xs", k=lambda j: f"k[{j}]", stage=stage,
                          real="casadi_real",
                          loop="for (g = 0; g < n_seg; ++g) for (i = seg_a[g]; i < seg_b[g]; ++i)"
                          if parts.live else None)
    lines += ["  return 0;", "}", ""]
    return "\n".join(lines)
