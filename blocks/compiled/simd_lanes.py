"""CasADi's scalar step rewritten to evaluate W runs at once in GCC vector lanes (AVX2: 4, AVX-512: 8).

Every scalar of the generated step becomes a vector of W doubles; each lane does the scalar
code's IEEE operations, except that sin, cos, exp and log come from glibc's libmvec (within
4 ulp of libm). Used by :mod:`blocks.compiled.kernel`.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["simd_target", "lane_source"]

_VECTOR_FUNCS = ("sin", "cos", "exp", "log")
_RE_DECL = re.compile(r"^\s*casadi_real\s+(a\d+(?:\s*,\s*a\d+)*)\s*;\s*$")
_RE_IN = re.compile(r"^\s*(a\d+)=arg\[(\d+)\]\? arg\[\d+\]\[(\d+)\] : 0;\s*$")
_RE_OUT = re.compile(r"^\s*if \(res\[(\d+)\]!=0\) res\[\d+\]\[(\d+)\]=(a\d+);\s*$")
_RE_FUNC = re.compile(r"^\s*(a\d+)=(" + "|".join(_VECTOR_FUNCS) + r")\((a\d+)\);\s*$")
_RE_ASSIGN = re.compile(r"^\s*(a\d+)=([^;]*);\s*$")
_RE_VAR = re.compile(r"\ba\d+\b")
_RE_BAD = re.compile(r"\b(arg|res|iw|w|casadi_f\d+)\b")
_RE_SQ = re.compile(r"^\s*(a\d+)=casadi_sq\((a\d+)\);\s*$")
_NUM = r"-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RE_CONST = re.compile(r"^\s*(a\d+)=(" + _NUM + r");\s*$")
_RE_ARITH = re.compile(r"^(?:\s|a\d+|" + _NUM + r"|[-+*/()])*$")


def simd_target() -> tuple[int, str, str] | None:
    """Lanes, libmvec name prefix and gcc flag for this CPU: AVX-512 (8 lanes), AVX2 (4) or None."""
    try:
        flags = Path("/proc/cpuinfo").read_text().split("flags", 1)[1].split("\n", 1)[0].split()
    except (OSError, IndexError):
        return None
    if "avx512f" in flags:
        return 8, "_ZGVeN8v_", "-mavx512f"
    if "avx2" in flags:
        return 4, "_ZGVdN4v_", "-mavx2"
    return None


_RE_IFZ = re.compile(r"^\((a\d+)\?(a\d+):0\)$")
_RE_NOT = re.compile(r"^\(!(a\d+)\)$")
_RE_CMP = re.compile(r"^\((a\d+)(==|!=|<=|<)(a\d+)\)$")
_RE_MINMAX = re.compile(r"^casadi_(fmax|fmin)\((a\d+),(a\d+)\)$")
_RE_FABS = re.compile(r"^casadi_fabs\((a\d+)\)$")


def _vector_op(rhs: str) -> str | None:
    """Vector form, with the scalar C semantics lane by lane, of CasADi's selection and comparison statements.

    ``c?x:0`` keeps x where c != 0 (NaN counts as true, as in C) and +0 elsewhere; comparisons give 1.0/0.0;
    fmax/fmin are those of the generated scalar code (:func:`blocks.compiled.compile.generate_c`): NaN if either operand
    is NaN (as numpy's maximum/minimum), else the larger/smaller operand.
    """
    if m := _RE_IFZ.match(rhs):
        return f"BFNN_SEL({m[1]} != 0.0, {m[2]}, (bfnn_vd){{0}})"
    if m := _RE_NOT.match(rhs):
        return f"BFNN_BOOL({m[1]} == 0.0)"
    if m := _RE_CMP.match(rhs):
        return f"BFNN_BOOL({m[1]} {m[2]} {m[3]})"
    if m := _RE_MINMAX.match(rhs):
        op = ">" if m[1] == "fmax" else "<"
        a, b = m[2], m[3]
        return (f"BFNN_SEL(({a} != {a}) | ({b} != {b}), {a} + {b}, "
                f"BFNN_SEL(({a} {op} {b}) | ({b} != {b}), {a}, {b}))")
    if m := _RE_FABS.match(rhs):
        return f"((bfnn_vd)((bfnn_vi){m[1]} & 0x7fffffffffffffffLL))"
    return None


def lane_source(c_src: str, target: tuple[int, str, str]) -> str | None:
    """Rewrite CasADi's scalar ``casadi_f0`` of the step as ``bfnn_lanes`` on W runs at once.

    Every scalar ``aN`` becomes a GCC vector of W doubles. Statements of plain arithmetic (+ - * / on
    variables and constants) stay as they are, now on vectors; sin, cos, exp and log call glibc's vector
    versions (libmvec, within 4 ulp of the scalar ones); any other statement (fmax, comparisons,
    if_else, other functions) runs lane by lane with the scalar expression. Each lane thus does the
    scalar kernel's IEEE operations. Returns None for a body with a statement of another form (the
    caller then keeps the scalar kernel).
    """
    lanes, prefix, _ = target
    start = c_src.find("static int casadi_f0(")
    if start < 0 or c_src.find("static int casadi_f1(") >= 0:
        return None
    end = c_src.find("\n}\n", start)
    body = c_src[c_src.find("{", start) + 1:end].splitlines()
    vec = "__m512d" if lanes == 8 else "__m256d"
    out = ["static void bfnn_lanes(const double* const* arg, double* const* res) {", "  int l;"]
    for line in body:
        if not line.strip() or line.strip().startswith("/*") or line.strip() == "return 0;":
            continue
        if m := _RE_DECL.match(line):
            out.append("  bfnn_vd " + ", ".join(v.strip() for v in m.group(1).split(",")) + ";")
        elif m := _RE_IN.match(line):
            out.append(f"  memcpy(&{m[1]}, arg[{m[2]}] + {m[3]} * BFNN_W, sizeof(bfnn_vd));")
        elif m := _RE_OUT.match(line):
            out.append(f"  memcpy(res[{m[1]}] + {m[2]} * BFNN_W, &{m[3]}, sizeof(bfnn_vd));")
        elif m := _RE_FUNC.match(line):
            out.append(f"  {m[1]}=(bfnn_vd){prefix}{m[2]}(({vec}){m[3]});")
        elif (m := _RE_SQ.match(line)):
            out.append(f"  {m[1]}=({m[2]}*{m[2]});")
        elif (m := _RE_CONST.match(line)):
            out.append(f"  {m[1]}=(bfnn_vd){{" + ", ".join([m[2]] * lanes) + "};")
        elif (m := _RE_ASSIGN.match(line)) and _RE_ARITH.match(m[2]) and _RE_VAR.search(m[2]):
            out.append(f"  {m[1]}={m[2]};")
        elif (m := _RE_ASSIGN.match(line)) and (v := _vector_op(m[2])) is not None:
            out.append(f"  {m[1]}={v};")
        elif (m := _RE_ASSIGN.match(line)) and not _RE_BAD.search(m[2]):
            rhs = _RE_VAR.sub(lambda v: f"{v.group(0)}[l]", m[2])
            out.append(f"  for (l=0; l<BFNN_W; ++l) {m[1]}[l]={rhs};")
        else:
            return None
    out.append("}")
    head = [f"#define BFNN_W {lanes}", "#include <immintrin.h>", "#include <string.h>",
            f"typedef double bfnn_vd __attribute__((vector_size({8 * lanes})));",
            f"typedef long long bfnn_vi __attribute__((vector_size({8 * lanes})));",
            "#define BFNN_SEL(m, x, y) ((bfnn_vd)((((bfnn_vi)(x)) & (m)) | (((bfnn_vi)(y)) & ~(m))))",
            "#define BFNN_BOOL(m) (__builtin_convertvector(-(m), bfnn_vd))"]
    head += [f"{vec} {prefix}{f}({vec});" for f in _VECTOR_FUNCS]
    return "\n".join(head + out) + "\n"
