"""The step of a loop whose right-hand side has call nodes, as C around CasADi's generated functions.

For such a loop (the paper's: its networks are switches on their node counts) the kernel's step is
not one CasADi function: :func:`blocks.symbolic.step.structured_parts` gives the right-hand side and
the discrete work apart, CasADi generates each once, and :func:`step_source` writes the step around
them in C, with the ``bstep`` / ``bstep_work`` entry points the drivers of :mod:`.batch_driver`
call. An update due at the step's start runs on its block's slot of the new discrete state (the
others are copied); the right-hand side is called at each RK4 stage and the stages are combined in
one loop per stage over the state. A CasADi MX function doing the same (the earlier form of this
step) combined the stages in a dozen loops per step, each writing a temporary, and copied the
discrete state three times.

The arithmetic is the flat step's (:func:`blocks.symbolic.step.step_function`), operation for
operation: ``x + (h/2) k1``, ``t + h/2``, ``((k1 + 2 k2) + 2 k3) + k4`` and ``x + (h/6) acc``, so
the results equal the flat step's and the earlier MX step's bit for bit (contraction to fused
multiply-adds is off: ``-ffp-contract=off`` is among the kernel's flags).
"""

from __future__ import annotations

from ..symbolic.step import StructuredParts

__all__ = ["step_source", "functions_of"]


def functions_of(parts: StructuredParts) -> list:
    """The CasADi functions the step calls, in the order their C is generated."""
    return [parts.rhs] + ([parts.disc] if parts.disc is not None else [f for f, _, _ in parts.updates])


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
    method : {"rk4", "euler"}
        The integration method.
    nx, nz : int
        Sizes of the continuous and discrete state.
    """
    fns = functions_of(parts)
    sz_arg, sz_res = max(f.sz_arg() for f in fns), max(f.sz_res() for f in fns)
    sz_iw, sz_w = max(f.sz_iw() for f in fns), max(f.sz_w() for f in fns)
    rhs = parts.rhs.name()
    lines = [
        "",
        "/* the step around the generated functions: blocks/compiled/stages.py */",
        "CASADI_SYMBOL_EXPORT int bstep_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,"
        " casadi_int* sz_w) {",
        f"  *sz_arg = 6 + {sz_arg}; *sz_res = 3 + {sz_res}; *sz_iw = {sz_iw}; *sz_w = {sz_w} + 4 * {nx};",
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
        f"  casadi_real *k1 = w + {sz_w}, *k2 = k1 + {nx}, *xs = k2 + {nx}, *acc = xs + {nx};",
        "  casadi_int i;",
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
    call = "  a[0] = &{t}; a[1] = {x}; a[2] = zn; a[3] = e; r[0] = {out}; r[1] = {sel};\n" \
           f"  if ({rhs}(a, r, iw, w, 0)) return 1;"
    lines.append(call.format(t="t", x="x", out="k1", sel="res[2]"))
    if method == "euler":
        lines.append(f"  for (i = 0; i < {nx}; ++i) xn[i] = x[i] + h * k1[i];")
    else:
        lines += [
            "  casadi_real h2 = h / 2., t2 = t + h2, t4 = t + h, h6 = h / 6.;",
            f"  for (i = 0; i < {nx}; ++i) xs[i] = x[i] + h2 * k1[i];",
            call.format(t="t2", x="xs", out="k2", sel="0"),
            f"  for (i = 0; i < {nx}; ++i) {{ acc[i] = k1[i] + 2. * k2[i]; xs[i] = x[i] + h2 * k2[i]; }}",
            call.format(t="t2", x="xs", out="k1", sel="0"),  # k3, in k1's buffer
            f"  for (i = 0; i < {nx}; ++i) {{ acc[i] += 2. * k1[i]; xs[i] = x[i] + h * k1[i]; }}",
            call.format(t="t4", x="xs", out="k2", sel="0"),  # k4, in k2's buffer
            f"  for (i = 0; i < {nx}; ++i) xn[i] = x[i] + h6 * (acc[i] + k2[i]);",
        ]
    lines += ["  return 0;", "}", ""]
    return "\n".join(lines)
