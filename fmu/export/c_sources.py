"""C sources of an exported FMU: CasADi-generated model functions and ``model_data.h``.

The FMI wrappers (``fmu/c/fmi2.c``, ``fmi3.c``) and the core (``fmu/c/core.c``,
``step.c``, ``state.c``) are fixed sources of this project; only these two files are
generated per model.
"""

from __future__ import annotations

import hashlib
import math
import uuid
from pathlib import Path

import casadi

from .layout import CHECKS, KINDS, Layout

__all__ = ["C_DIR", "casadi_source", "model_data_header", "model_token"]

#: Directory of the project's C wrapper sources and the FMI headers.
C_DIR = Path(__file__).parents[1] / "c"


def _wrap(fun: casadi.Function, name: str, nx: int, nu: int, np_: int, nd: int = 0,
          nflags: int | None = None) -> casadi.Function:
    """Same function under a model-specific C name, with a dense output (C code writes every element).

    Every model function takes (t, x, u, p, z) in C (z: the discrete states, read by a function of
    four arguments not at all); the update function also takes the timer flags.
    """
    sym = casadi.SX if fun.is_a("SXFunction") else casadi.MX
    t, x, u, p, z = sym.sym("t"), sym.sym("x", nx), sym.sym("u", nu), sym.sym("p", np_), sym.sym("z", nd)
    params = [t, x, u, p, z] + ([sym.sym("flags", nflags)] if nflags is not None else [])
    args = list(params[:fun.n_in()])
    for i, a in enumerate(args):  # match an input declared as 0x0 instead of 0x1
        if fun.sparsity_in(i).numel() == 0:
            args[i] = sym(fun.sparsity_in(i).size1(), fun.sparsity_in(i).size2())
    out = casadi.densify(fun(*args))
    return casadi.Function(name, params, [out], ["t", "x", "u", "p", "z", "flags"][:len(params)], ["out"])


def casadi_source(layout: Layout, directory: Path) -> tuple[str, dict[str, int]]:
    """Write ``model_functions.c`` with the CasADi code of f and g (and e for model exchange).

    Returns
    -------
    filename : str
    work : dict
        Work sizes (``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w``): maxima over f and g.
    """
    m = layout.model
    f = _wrap(m.f, f"{m.name}_ode", m.nx, m.nu, m.np, m.nd)
    g = _wrap(m.g, f"{m.name}_out", m.nx, m.nu, m.np, m.nd)
    filename = "model_functions.c"
    gen = casadi.CodeGenerator(filename, {"with_header": False, "with_export": False, "casadi_real": "double",
                                          "casadi_int": "long long int", "prefix": f"{m.name}_casadi_"})
    funs = [f, g]
    if layout.interface == "me" and m.event_indicators is not None:
        funs.append(_wrap(m.event_indicators, f"{m.name}_events", m.nx, m.nu, m.np, m.nd))
    if m.update is not None:
        funs.append(_wrap(m.update, f"{m.name}_update", m.nx, m.nu, m.np, m.nd, len(m.timers)))
    for fun in funs:
        gen.add(fun)
    gen.generate(str(directory) + "/")
    work = {"sz_arg": max(6, *(fun.sz_arg() for fun in funs)), "sz_res": max(1, *(fun.sz_res() for fun in funs)),
            "sz_iw": max(1, *(fun.sz_iw() for fun in funs)), "sz_w": max(1, *(fun.sz_w() for fun in funs))}
    return filename, work


def _c_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _c_double(value: float | None) -> str:
    if value is None:
        return "0.0"
    if not math.isfinite(value):
        raise ValueError(value)
    return repr(float(value))


def model_token(layout: Layout, casadi_code: str) -> tuple[str, int]:
    """GUID / instantiation token and a 32-bit layout hash, both from the model content."""
    h = hashlib.sha256()
    for v in layout.variables:
        h.update(f"{v.vr}|{v.name}|{v.kind}|{v.start!r}|{v.unit}\n".encode())
    h.update(layout.method.encode())
    h.update(repr(list(layout.model.timers)).encode())
    h.update(layout.interface.encode())
    h.update(repr([(v.vr, v.check) for v in layout.variables if v.check]).encode())
    h.update(repr(layout.groups).encode())
    h.update(casadi_code.encode())
    digest = h.digest()
    return "{" + str(uuid.UUID(bytes=digest[:16])) + "}", int.from_bytes(digest[16:20], "little")


def model_data_header(layout: Layout, work: dict[str, int], token: str, layout_hash: int) -> str:
    """Text of ``model_data.h``: sizes, value references, defaults, names, dependencies."""
    m = layout.model
    nr = len(layout.variables)
    starts = ", ".join(_c_double(v.start) for v in layout.variables)
    kinds = ", ".join(str(KINDS[v.kind]) for v in layout.variables)
    checks = ", ".join(str(CHECKS[v.check]) for v in layout.variables)
    group_of = [0] * nr
    for g, (first, n, _) in enumerate(layout.groups):
        for vr in range(first, first + n * n):
            group_of[vr] = g + 1
    groups = layout.groups or [(0, 0, "")]
    ni = m.ni if layout.interface == "me" else 0
    names = ",\n    ".join(_c_string(v.name) for v in layout.variables)
    def csr(table: dict[int, list[int]]) -> tuple[str, str]:
        offsets, deps = [0], []
        for v in layout.variables:
            deps.extend(table.get(v.vr, []))
            offsets.append(len(deps))
        return ", ".join(map(str, offsets)), ", ".join(map(str, deps)) or "0"

    step_offsets, step_deps = csr(layout.step_dependencies)
    init_offsets, init_deps = csr(layout.initial_dependencies)
    method = {"rk4": 0, "rk45": 1, "none": 2}[layout.method]
    lines = [
        "/* Generated by bfnn-cosim fmu.export_fmu for model '" + m.name + "'. Do not edit. */",
        "#ifndef MODEL_DATA_H",
        "#define MODEL_DATA_H",
        "",
        f"#define MODEL_IDENTIFIER_STR {_c_string(m.name)}",
        f"#define MODEL_TOKEN {_c_string(token)}",
        f"#define MODEL_LAYOUT_HASH {layout_hash}u",
        f"#define MODEL_METHOD {method} /* 0: RK4 fixed step, 1: Dormand-Prince 5(4), 2: none (model exchange) */",
        f"#define MODEL_HAS_CS {int(layout.interface == 'cs')}",
        f"#define MODEL_HAS_ME {int(layout.interface == 'me')}",
        f"#define MODEL_NI {ni}",
        f"#define MODEL_ND {m.nd}",
        f"#define MODEL_VR_D {layout.vr_d if m.nd else 0}",
        f"#define MODEL_NT {len(m.timers)}",
        f"#define MODEL_UPDATE {m.name}_update",
        f"#define MODEL_VR_Z {layout.vr_z}",
        f"#define MODEL_NGROUP {len(layout.groups)}",
        f"#define MODEL_CHECK_SCRATCH {max([1] + [n * n for _, n, _ in layout.groups])}",
        f"#define MODEL_NX {m.nx}",
        f"#define MODEL_NU {m.nu}",
        f"#define MODEL_NY {m.ny}",
        f"#define MODEL_NP {m.np}",
        f"#define MODEL_NR {nr}",
        f"#define MODEL_VR_X {layout.vr_x}",
        f"#define MODEL_VR_DX {layout.vr_dx}",
        f"#define MODEL_VR_U {layout.vr_u}",
        f"#define MODEL_VR_Y {layout.vr_y}",
        f"#define MODEL_VR_P {layout.vr_p}",
        f"#define MODEL_VR_H {layout.vr_h}",
        f"#define MODEL_VR_RTOL {layout.vr_rtol}",
        f"#define MODEL_VR_ATOL {layout.vr_atol}",
        f"#define MODEL_SZ_ARG {work['sz_arg']}",
        f"#define MODEL_SZ_RES {work['sz_res']}",
        f"#define MODEL_SZ_IW {work['sz_iw']}",
        f"#define MODEL_SZ_W {work['sz_w']}",
        f"#define MODEL_F {m.name}_ode",
        f"#define MODEL_G {m.name}_out",
        f"#define MODEL_E {m.name}_events",
        "",
        "int MODEL_F(const double **arg, double **res, long long int *iw, double *w, int mem);",
        "int MODEL_G(const double **arg, double **res, long long int *iw, double *w, int mem);",
        *(["int MODEL_E(const double **arg, double **res, long long int *iw, double *w, int mem);"] if ni else []),
        *(["int MODEL_UPDATE(const double **arg, double **res, long long int *iw, double *w, int mem);"]
          if m.timers else []),
        "",
        "#ifdef BFNN_MODEL_DATA_TABLES",
        "/* Start values by value reference (0.0 where the variable is calculated). */",
        f"static const double bfnn_start[MODEL_NR] = {{{starts}}};",
        f"static const unsigned char bfnn_kind[MODEL_NR] = {{{kinds}}};",
        "/* Declared parameter checks: element-wise (BFNN_CHECK_*), and positive-definite matrices",
        "   (group index + 1 by value reference; first value reference, dimension and name per group). */",
        f"static const unsigned char bfnn_check[MODEL_NR] = {{{checks}}};",
        f"static const unsigned short bfnn_group[MODEL_NR] = {{{', '.join(map(str, group_of))}}};",
        f"static const unsigned int bfnn_group_first[] = {{{', '.join(str(g[0]) for g in groups)}}};",
        f"static const unsigned int bfnn_group_dim[] = {{{', '.join(str(g[1]) for g in groups)}}};",
        f"static const char *const bfnn_group_names[] = {{{', '.join(_c_string(g[2]) for g in groups)}}};",
        f"static const char *const bfnn_names[MODEL_NR] = {{\n    {names}}};",
        *(["/* The hits offset + k period (k = 0, 1, ...) [s] of each flag of MODEL_UPDATE. */",
           f"static const double bfnn_timer_period[MODEL_NT] = {{{', '.join(_c_double(a) for a, _ in m.timers)}}};",
           f"static const double bfnn_timer_offset[MODEL_NT] = {{{', '.join(_c_double(b) for _, b in m.timers)}}};"]
          if m.timers else []),
        "/* Dependencies of outputs and derivatives, CSR by value reference: in Step Mode (inputs,",
        "   states, time) and in Initialization Mode (also the parameters). */",
        f"static const unsigned int bfnn_dep_offset[MODEL_NR + 1] = {{{step_offsets}}};",
        f"static const unsigned int bfnn_dep_vr[] = {{{step_deps}}};",
        f"static const unsigned int bfnn_init_dep_offset[MODEL_NR + 1] = {{{init_offsets}}};",
        f"static const unsigned int bfnn_init_dep_vr[] = {{{init_deps}}};",
        "#endif",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)
